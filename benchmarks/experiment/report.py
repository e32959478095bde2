"""The markdown report: the tables of the variants beside the model-free controls, the claims, the extra held-out
episodes, the blur controls, the baselines, the frame strips, reproducibility, wall times and the commands."""

from __future__ import annotations

import os
import platform
from pathlib import Path

import numpy as np
import torch

from worldmodel.evaluate import BASELINES

from .design import (
    BLUR_CLAIM_PX,
    BLUR_PX,
    BY_NAME,
    CHECKED,
    CLAIMS,
    DEFAULT_MODEL,
    EXTRA_SET_CLAIMS,
    METRICS,
    MOVING_WEIGHT,
    REGRESSION_LOGIT,
    TEST_VARIANTS,
    VARIANTS,
    Scale,
    blur_claims,
    ran,
)
from .run import Runner
from .statistics import judge, paired_difference, stat

MOVING_NOTE = (f"`mesh_depth_moving` is the `mesh_depth` command with `--moving-weight {MOVING_WEIGHT:g}`: the flow "
               "loss weighs the target's moving-object pixels (the metric's mask, taken with each clip's own robot "
               f"render) {MOVING_WEIGHT:g} times. In the full benchmark's training clips they are 0.05% of the pixels, "
               "so this makes them about 5% of the loss. The variant was added after both held-out sets left the "
               "moving-object claims unresolved; its one weight was set before its training and not tuned.")
MEAN_NOTE = ("`default_mean` is the default model sampled with one Euler step from pure noise (`h2r eval --steps 1`). "
             "That step returns the network's clean-video prediction at noise level 1, where the noise says nothing "
             "about the video: its estimate of the mean of the videos the conditions allow, the prediction with the "
             "least expected squared error, blurred wherever the model is unsure. This evaluation was added after the "
             "sampled default model left the moving-object claims unresolved on both held-out sets.")
REGRESSION_NOTE = ("`regression` is the `mesh_depth` command trained only at noise level "
                   f"sigmoid({REGRESSION_LOGIT:g}) = 0.9997 (`--logit-mean {REGRESSION_LOGIT:g} --logit-std 0`), "
                   "where the noisy input carries next to nothing of the video, so the network learns the mean "
                   "video given the conditions: a deterministic regression model with the same network, data and "
                   "budget, scored by its one-step prediction. It was added after the blur controls below showed "
                   "that the other models' one-step means fall short of them, to test whether a model trained for the "
                   "mean does better.")
CONTROLS_NOTE = ("The *control* rows under each table need no model: the static frame repeated, the rendered robot "
                 f"over it (composite) and the static frame blurred by {BLUR_CLAIM_PX:g} px, on the nominal held-out "
                 "clips (the same clips and pixels as the nominal variants). The overlay of the human-to-robot "
                 "benchmark (objects taken from the human video) has no counterpart here: robot clips have no human "
                 "video whose objects could be kept.")
TABLES = (  # (title, variants, note under the table)
    ("Conditioning interface (paper Table 1)", ("state", "mesh_depth"), ""),
    ("Robot signal and depth (paper Table 2)", ("mesh_raw", "mesh_nominal", "mesh_depth"), ""),
    ("Oracle-state diagnostic (paper appendix)", ("mesh_depth", "logged_logged", "logged_nominal"), ""),
    ("The default model: a longer run of the mesh + depth command", ("mesh_depth", "default", "default_mean"),
     MEAN_NOTE),
    ("Moving-object pixels weighted in the loss (a method change, not in the paper)",
     ("mesh_depth", "mesh_depth_moving", "mesh_depth_moving_mean"), MOVING_NOTE),
    ("A regression model: the same network trained only near pure noise (not in the paper)",
     ("mesh_depth", "default_mean", "regression"), REGRESSION_NOTE),
)


def claim_lines(results: dict, seed: int, claims: tuple = CLAIMS) -> list[str]:
    """A markdown table: each claim's paired per-clip difference, its 95% intervals over clips and over
    episodes, and whether it holds (judged on the interval over episodes)."""
    lines = ["| claim | difference | 95% CI over clips | 95% CI over episodes | clips (episodes) | holds |",
             "|---|---|---|---|---|---|"]
    for claim in claims:
        text, d = claim[0], judge(results, seed, claim)
        if d is None:
            lines.append(f"| {text} | not run yet | – | – | – | – |")
        elif not d["clips"]:
            lines.append(f"| {text} | no clip has both values | – | – | 0 | – |")
        else:
            intervals = " | ".join(f"{lo:+.2f} to {hi:+.2f}" for lo, hi in (d["clips_ci"], d["episodes_ci"]))
            lines.append(f"| {text} | {d['mean']:+.2f} | {intervals} | {d['clips']} ({d['episodes']}) | "
                         f"{d['verdict']} |")
    return lines


def metric_row(label: str, per_seed: list[dict], metrics: list[str]) -> str:
    if not per_seed:
        return "| " + label + " | " + " | ".join("not run yet" for _ in metrics) + " |"
    return "| " + label + " | " + " | ".join(stat([m["mean"].get(k) for m in per_seed]) for k in metrics) + " |"


def data_versions(record: dict | None) -> str:
    """The sentence saying which code and libraries made the benchmark's episodes."""
    if not record:
        return ("Library versions of the data: not recorded (the episodes predate `h2r simdata` recording them; "
                "a simulator or renderer of another version may make slightly different episodes).")
    packages = ", ".join(f"{k} {record['packages'][k]}" for k in ("mujoco", "moderngl", "numpy", "torch")
                         if k in record["packages"])
    return f"Episodes made by {record['code']} with {packages}, Python {record['python']} (`episodes.json`)."


def report(run: dict, seeds: list[int], scale: Scale, runner: Runner, out: Path, wall_s: float) -> str:
    """The markdown report; copies the first seed's frame strips into ``out``."""
    results = run["results"]
    first = results["mesh_depth"][seeds[0]]
    metrics = [k for k, _ in METRICS if k in first["methods"]["model"]["mean"]]
    header = "| variant | " + " | ".join(dict(METRICS)[k] for k in metrics) + " |\n" + "|---" * (len(metrics) + 1) + "|"
    machine = (f"Machine: {platform.node()}, {platform.processor() or platform.machine()}, {os.cpu_count()} CPU "
               f"cores, torch {torch.__version__}, Python {platform.python_version()}; load average at the end "
               f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}; "
               + ("assembled from finished runs (--report-only); training wall times below." if runner.dry
                  else f"total wall time {wall_s / 60:.1f} min."))
    setup = (f"Data: {scale.episodes} simulated `{scale.robot}` episodes of {scale.episode_frames} frames at {scale.size}, "
             f"{scale.clip_frames}-frame clips, held-out share {scale.heldout} by episode ({first['clips']} "
             f"held-out clips, {first['clips_with_motion']} with moving-object pixels, which are "
             f"{_moving_share(first):.3f}% of all held-out pixels). Training: config "
             f"`{scale.config}`, {scale.steps} steps, seeds {', '.join(map(str, seeds))} (mean ± sample sd over "
             "seeds); sampling with each model's default steps, noise seed = training seed. Metrics: held-out "
             "means (definitions in `worldmodel/metrics.py`): moving-object pixels differ from the static frame by "
             f"> {first['moving_threshold']} levels, outside the logged-state robot render dilated by "
             f"{first['robot_dilate_px']} px; PSNR capped at {first['psnr_cap_db']} dB. {first['lpips']}.")
    lines = ["# Simulated benchmark: world-model variants and model-free baselines", "", machine, "", setup, "",
             data_versions(run.get("data_provenance", {}).get("")), ""]
    for title, names, note in (t for t in TABLES if not set(t[1]) & set(scale.skipped)):
        lines += [f"## {title}", "", header]
        for name in names:
            v = BY_NAME[name]
            lines.append(metric_row(v.title(scale), [r["methods"]["model"] for r in results[name].values()],
                                    metrics))
        lines += control_rows(run["controls"][""], metrics)
        lines.append("")
        if note:
            lines += [note, ""]
    if not results["default"] and (DEFAULT_MODEL / "MODEL_CARD.md").is_file():  # the last table is the default's
        lines += [("The shipped `checkpoints/default` is not from this run (its `default` variant has not "
                   "finished); its `MODEL_CARD.md` says what it was trained on and how it scored."), ""]
    lines += [CONTROLS_NOTE, ""]
    if scale.skipped:
        lines += [(f"Not run at this scale: {', '.join(f'`{n}`' for n in scale.skipped)}, the method changes tried "
                   "at the previous scale (their tables in `docs/results_v2/results.md`)."), ""]
    lines += [f"## The paper's claims at this scale (seed {seeds[0]}; paired over held-out clips)", "",
              ("A claim holds when the whole 95% bootstrap interval of the paired difference clears its margin, "
               "fails when the whole interval is below it, and is not resolved otherwise. The verdict uses the "
               "interval that resamples whole held-out episodes, because the clips of one episode (two cameras, "
               "consecutive windows) share its motion; the interval over clips is shown beside it. With few "
               "episodes the episode interval is coarse. Both are for one trained model per variant: they do not "
               "include the spread between training seeds."),
              "", *claim_lines(results, seeds[0], ran(CLAIMS, scale)), ""]
    lines += extra_heldout_section(run.get("test_results", {}), seeds[0], scale, header, metrics)
    lines += metric_check_section(run, seeds[0], scale)
    lines += ["## Model-free baselines (on each test signal's held-out clips)", "", header]
    for signal, name in (("nominal", "mesh_depth"), ("raw", "mesh_raw"), ("logged", "logged_logged")):
        for method in BASELINES:
            evals = [r["methods"][method] for r in results[name].values()]
            if evals:
                lines.append(metric_row(f"{method} ({signal} clips)", evals, metrics))
    strips = (f"## Frame strips (held-out clip `{first['strip']['clip']}`, the one with the most moving-object "
              f"pixels, seed {seeds[0]}; rows: target, model, static, composite, moving-object mask)")
    lines += ["", "A model that does not beat the composite on moving-object PSNR has not learned scene response.", "",
              strips, ""]
    out.mkdir(parents=True, exist_ok=True)
    for v in (v for v in VARIANTS if seeds[0] in results[v.name]):
        png = Path(results[v.name][seeds[0]]["strip"]["png"])
        (out / f"strip_{v.name}.png").write_bytes(png.read_bytes())
        lines.append(f"**{v.title(scale)}**  \n![{v.name}](results/strip_{v.name}.png)\n")
    lines += reproduced_section(run["reproduced"])
    lines += ["## Training wall time", "", ("Runs may have shared the CPU with each other (`--only` in several "
              "processes), so these say what a run cost here, not how the variants compare in speed."), ""]
    lines += [f"- {k}: {wall(s)}" for k, s in run["train_s"].items()]
    lines += ["", "## Commands", "", "```"] + runner.commands + ["```", ""]
    return "\n".join(lines)


def control_rows(controls: dict, metrics: list[str]) -> list[str]:
    """A table's rows of the model-free controls on the nominal held-out clips (static, composite, 1 px blur)."""
    names = ("static", "composite", f"static blurred {BLUR_CLAIM_PX:g} px")
    return [metric_row(f"*control: {name}*", [controls["methods"][name]], metrics) for name in names]


def reproduced_section(reproduced: dict) -> list[str]:
    """The report's section on runs retrained from scratch (`--verify`) and compared with the originals."""
    if not reproduced:
        return []
    lines = ["## Reproducibility", "", ("Runs retrained from scratch by `--verify` with the same command (into "
             "`verify/` of the work folder; commands below), their weights compared with the original run's. "
             "Evaluation is deterministic (fixed sampling seed), so identical weights give identical numbers."), ""]
    for name, check in reproduced.items():
        diff = check["max_abs_weight_diff"]
        result = ("weights bit-identical" if check["identical"] else "different tensors" if diff is None
                  else f"weights differ, max |difference| {diff:.3g}: evaluate `verify/{name}` to compare")
        first, rerun = check["code_versions"]
        lines.append(f"- `{name}`: {result} (trained by {first}, retrained by {rerun})")
    return lines + [""]


def extra_heldout_section(test_results: dict, seed: int, scale: Scale, header: str, metrics: list[str]) -> list[str]:
    """The report's section on the extra held-out episodes: means and the moving-object claims there."""
    done = [v for v in VARIANTS if v.name in TEST_VARIANTS and seed in test_results.get(v.name, {})]
    intro = ("The held-out split above has few clips with motion, so the moving-object claims are tested again on "
             f"a second set: {scale.test_episodes} new episodes (`h2r simdata --seed {scale.data_seeds[1]}`), all held out, "
             "scored the same way. This set was added after the table above left those claims unresolved, and "
             "before its own results were known.")
    later = [f"`{v.name}`" for v in done if v.moving_weight != 1 or v.sample_steps]  # added after seeing this set
    if later:
        intro += f" {' and '.join(later)} came after those results (notes above)."
    lines = [f"## Moving-object pixels on {scale.test_episodes} more held-out episodes", "", intro, ""]
    if not done:
        return lines + ["Not run yet.", ""]
    first = test_results[done[0].name][seed]
    lines += [(f"{first['clips']} clips, {first['clips_with_motion']} with moving-object pixels "
               f"({_moving_share(first):.3f}% of "
               "all pixels)."), "", header]
    lines += [metric_row(v.title(scale), [r["methods"]["model"] for r in test_results[v.name].values()], metrics)
              for v in done]
    lines += [metric_row(f"{method} baseline", [first["methods"][method]], metrics) for method in BASELINES]
    return lines + ["", *claim_lines(test_results, seed, ran(EXTRA_SET_CLAIMS, scale)), ""]


def metric_check_section(run: dict, seed: int, scale: Scale) -> list[str]:
    """The report's section on the blurred-static controls: how far blur alone moves the moving-object PSNR
    above the static frame's, beside the CHECKED models' samples and one-step means, on both held-out sets."""
    sets = (("original split", run["results"], run["controls"][""]),
            (f"{scale.test_episodes} more episodes", run["test_results"], run["controls"]["test_"]))
    blurs = [f"static blurred {sigma:g} px" for sigma in BLUR_PX]
    rows = [*((b, ("control", b)) for b in blurs), ("composite baseline", ("control", "composite")),
            *((BY_NAME[n].title(scale), (n, "model")) for n in CHECKED if n not in scale.skipped)]
    lines = ["## What the moving-object metric rewards", "",
             ("On moving-object pixels the static frame is wrong by construction (they are where the target differs "
              "from it), so any prediction that hedges between an object's old place and its surroundings can beat it "
              "there without modelling the scene. The controls below are the static frame under Gaussian blurs (no "
              "model, no robot); a model that has learned scene response should beat them too. They were added after "
              "the default model's one-step mean was scored, together with the weighted model's one-step mean, which "
              "was scored after them. Each entry is the paired PSNR difference to the static frame, dB, on "
              "moving-object pixels and on all pixels (what the hedge costs elsewhere), with its 95% interval over "
              "episodes."), "",
             "| prediction | " + " | ".join(f"{name}: {pixels}" for name, _, _ in sets
                                           for pixels in ("moving-object pixels", "all pixels")) + " |",
             "|---" * (2 * len(sets) + 1) + "|"]
    for label, (variant, method) in rows:
        cells = []
        for _, results, control in sets:
            evals = {"control": control} | {n: r[seed] for n, r in results.items() if seed in r}
            for key in ("psnr_moving", "psnr"):
                if variant not in evals:
                    cells.append("not run yet")
                    continue
                d = paired_difference(evals[variant]["methods"][method]["clips"],
                                      control["methods"]["static"]["clips"], key)
                cells.append(f"{d['mean']:+.2f} ({d['episodes_ci'][0]:+.2f} to {d['episodes_ci'][1]:+.2f})"
                             if d["clips"] else "no clip has motion")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    claims = blur_claims(scale)
    for name, results, control in sets:
        lines += ["", f"Claims on the {name}:", "", *claim_lines(results | {"control": {seed: control}}, seed, claims)]
    return lines + [""]


def _moving_share(evaluation: dict) -> float:
    """Moving-object pixels as a percentage of an evaluation's pixels (its clips are equal-sized)."""
    return 100 * float(np.mean(list(evaluation["moving_fraction"].values())))


def num(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}"


def wall(seconds: float | None, unit: str = "s") -> str:
    if seconds is None:
        return "not recorded (resumed from a checkpoint that predates wall-time tracking)"
    return f"{seconds / 60:.0f} min" if unit == "min" else f"{seconds:.0f} s"


