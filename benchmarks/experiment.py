"""The simulated benchmark behind the paper's tables: data, equal-budget training of the variants,
held-out evaluation, and a markdown report with frame strips.

    python benchmarks/experiment.py [--quick] [--scale full|v2] [--work DIR] [--out DIR] [--steps N]
                                    [--seeds 0 1 2] [--only VARIANT ...] [--verify VARIANT ...]

Stages, each an `h2r` command (printed, recorded in the report, skipped when its output exists):
`h2r simdata` -> `h2r prepare` once per robot signal (nominal, raw, logged) -> `h2r train` per
(train signal, layout, seed) -> `h2r eval` on the held-out clips of each variant's test signal.
A second, all-held-out set of episodes (`h2r simdata` with another seed) tests the moving-object claims
of `mesh_depth` and `default` again on more clips with motion (TEST_VARIANTS).

Variants (paper Table 1, Table 2 and the oracle-state diagnostic; same steps, batch and seeds):

    state           nominal -> nominal, numeric state through AdaLN
    mesh_raw        raw     -> raw,     robot mesh rendered from the raw actions
    mesh_nominal    nominal -> nominal, robot mesh rendered from the nominal trajectory
    mesh_depth      nominal -> nominal, mesh + end-effector and scene depth (the default model)
    logged_logged   logged  -> logged,  mesh_depth on logged states (oracle)
    logged_nominal  logged  -> nominal, the logged-state model tested on nominal renders
    default         nominal -> nominal, mesh_depth trained the scale's default_factor times longer: the model
                    `h2r convert` ships with (`--ship-default`)
    default_mean    the default model's run sampled with one Euler step (`h2r eval --steps 1`): its estimate
                    of the conditional mean video, the prediction that minimises expected squared error
    mesh_depth_moving  nominal -> nominal, mesh_depth with moving-object pixels weighted MOVING_WEIGHT times
                    in the loss (`h2r train --moving-weight`): a method change, not in the paper
    mesh_depth_moving_mean  that run's one-step mean
    regression      nominal -> nominal, mesh_depth trained only at noise level sigmoid(REGRESSION_LOGIT) ~ 1
                    (`h2r train --logit-mean --logit-std 0`), i.e. a regression to the mean video, scored by its
                    one-step prediction: not in the paper

The model-free baselines (static frame, composite) come with every evaluation, on its test clips. A
control for the moving-object metric, the static frame under Gaussian blurs of BLUR_PX, is scored on both
held-out sets (in process, `worldmodel.evaluate.evaluate(blur_px=...)`, kept in WORK/controls). The
moving-object mask of every evaluation excludes the robot rendered from the logged states (where the
robot really is), so all variants are scored on the same pixels.
`--only` trains and evaluates a subset and writes no report, so several processes can share the
variants; a last run without it finds their outputs and writes the report. `logged_logged` and
`logged_nominal` share one training run: give them to one process (`h2r train` refuses a run folder
that another process is training).
Full run (`--scale full`, docs/results.md): the data and model of examples/train_default_model.sh, 64 episodes of
four embodiments at 128x224, 17-frame clips with the robot-free static context, the U-Net of
examples/default_model.yaml at 400 steps per variant and its own 2000 for `default`, without the method changes
tried at the v2 scale (`mesh_depth_moving`, `regression`; hours on 2 CPU cores). `--scale v2` (docs/results_v2): 48 `panda_inspire` episodes at 64x112
and the `tiny` DiT, the experiment as it was before the shared scene module.
`--verify` retrains variants from scratch into WORK/verify and reports whether the weights came out the same.
`--quick`: 3 episodes at 32x48, 9-frame clips, a 1-block model and 10 steps (minutes; a smoke test).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from h2r.io import save_json
from h2r.prepare import SUMMARY_FILE, episode_of
from h2r.sim.dataset import INDEX_FILE
from worldmodel.checkpoint import read_weights
from worldmodel.evaluate import BASELINES, evaluate

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / "benchmarks" / "results" / "experiment.json"
RESULTS_V2 = REPO / "benchmarks" / "results" / "experiment_v2.json"  # the results of docs/results_v2
DEFAULT_MODEL = REPO / "checkpoints" / "default"
SIGNALS = ("nominal", "raw", "logged")
MOVING_WEIGHT = 100.0  # loss weight of moving-object pixels in the `mesh_depth_moving` variant (not tuned)
REGRESSION_LOGIT = 8.0  # the `regression` variant's one training noise level, as a logit: sigma = 0.99966
# evaluated on the extra held-out episodes too
TEST_VARIANTS = ("mesh_depth", "default", "default_mean", "mesh_depth_moving", "mesh_depth_moving_mean",
                 "regression")
BLUR_PX = (0.5, 1.0, 2.0)  # standard deviations of the blurred-static controls
BLUR_CLAIM_PX = 1.0  # the control the models are tested against
# the models set against the controls
CHECKED = ("default", "default_mean", "mesh_depth_moving", "mesh_depth_moving_mean", "regression")
METRICS = (("psnr", "PSNR dB"), ("ssim", "SSIM"), ("psnr_moving", "moving-object PSNR dB"), ("lpips", "LPIPS"))


@dataclass(frozen=True)
class Variant:
    name: str
    train_signal: str
    layout: str
    test_signal: str
    label: str
    steps_factor: int | None = 1  # training steps, as a multiple of the shared budget; None: the scale's default_factor
    moving_weight: float = 1.0  # `h2r train --moving-weight`
    sample_steps: int | None = None  # `h2r eval --steps`; None: the model's default
    noise_logit: float | None = None  # train at the one noise level sigmoid(noise_logit); None: logit-normal

    def factor(self, scale: Scale) -> int:
        return scale.default_factor if self.steps_factor is None else self.steps_factor

    def total_steps(self, scale: Scale) -> int:
        return scale.steps * self.factor(scale)

    def run_name(self, seed: int, scale: Scale) -> str:
        suffix = f"_{self.total_steps(scale)}steps" if self.factor(scale) > 1 else ""
        suffix += f"_moving{self.moving_weight:g}" if self.moving_weight != 1 else ""
        suffix += f"_logit{self.noise_logit:g}" if self.noise_logit is not None else ""
        return f"{self.train_signal}_{self.layout}_s{seed}{suffix}"

    def title(self, scale: Scale) -> str:
        title = f"{self.label}, {self.total_steps(scale)} steps" if self.factor(scale) > 1 else self.label
        return title + (f", {self.sample_steps}-step sampling" if self.sample_steps else "")

    def eval_options(self) -> list[str]:
        return ["--steps", str(self.sample_steps)] if self.sample_steps else []

    def train_options(self) -> list[str]:
        options = ["--moving-weight", f"{self.moving_weight:g}"] if self.moving_weight != 1 else []
        return options + (["--logit-mean", f"{self.noise_logit:g}", "--logit-std", "0"]
                          if self.noise_logit is not None else [])


DEFAULT_VARIANT = Variant("default", "nominal", "mesh_depth", "nominal", "mesh + depth, nominal (default model)",
                          steps_factor=None)
MOVING_VARIANT = Variant("mesh_depth_moving", "nominal", "mesh_depth", "nominal",
                         f"mesh + depth, nominal, moving-object pixels x{MOVING_WEIGHT:g} in the loss",
                         moving_weight=MOVING_WEIGHT)
VARIANTS = (
    Variant("state", "nominal", "state", "nominal", "state (AdaLN), nominal"),
    Variant("mesh_raw", "raw", "mesh", "raw", "mesh, raw actions"),
    Variant("mesh_nominal", "nominal", "mesh", "nominal", "mesh, nominal"),
    Variant("mesh_depth", "nominal", "mesh_depth", "nominal", "mesh + depth, nominal"),
    Variant("logged_logged", "logged", "mesh_depth", "logged", "train logged / test logged (oracle)"),
    Variant("logged_nominal", "logged", "mesh_depth", "nominal", "train logged / test nominal"),
    DEFAULT_VARIANT,
    replace(DEFAULT_VARIANT, name="default_mean", sample_steps=1),  # the same run, one-step sampled
    MOVING_VARIANT,
    replace(MOVING_VARIANT, name="mesh_depth_moving_mean", sample_steps=1),
    Variant("regression", "nominal", "mesh_depth", "nominal", "mesh + depth, nominal, trained at noise level 1 only",
            sample_steps=1, noise_logit=REGRESSION_LOGIT),
)
BY_NAME = {v.name: v for v in VARIANTS}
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


@dataclass(frozen=True)
class Scale:
    episodes: int
    episode_frames: int
    size: str
    clip_frames: int
    heldout: float
    config: str        # preset name, or "quick" for the small config written into the work folder
    steps: int
    workers: int       # simdata processes
    test_episodes: int  # extra episodes, all held out, for the moving-object claims
    robot: str = "panda_inspire"  # `h2r simdata --robot`: one robot, or several separated by commas
    data_seeds: tuple[int, int] = (1, 2)  # simdata seeds of the training episodes and of the extra held-out ones
    default_factor: int = 3  # the `default` variant trains this many times the shared budget
    static: str = "first_frame"  # `h2r prepare --static`: the static context of the clips
    skipped: tuple[str, ...] = ()  # variants not run at this scale (nor their tables and claims)


# the scale of docs/results_v2 (before the shared scene module): one robot, 64x112, the tiny DiT
V2 = Scale(episodes=48, episode_frames=96, size="64x112", clip_frames=17, heldout=0.1, config="tiny", steps=1000,
           workers=2, test_episodes=48)
# the scale of docs/results.md: the data and model of examples/train_default_model.sh (four embodiments at
# 128x224, the U-Net trained on crops), every variant at a quarter of that model's steps
FULL = Scale(episodes=64, episode_frames=96, size="128x224", clip_frames=17, heldout=0.1,
             config="examples/default_model.yaml", steps=400, workers=2, test_episodes=16,
             robot="panda_inspire,panda_allegro,panda_gripper,xarm7_inspire", data_seeds=(11, 12), default_factor=5,
             static="robot_free", skipped=("mesh_depth_moving", "mesh_depth_moving_mean", "regression"))
QUICK = Scale(episodes=3, episode_frames=20, size="32x48", clip_frames=9, heldout=0.5, config="quick", steps=10,
              workers=1, test_episodes=1)
SCALES = {"full": FULL, "v2": V2}
BACKBONES = {"tiny": "Tiny pixel-space video DiT", "unet": "Convolutional video U-Net (`worldmodel/unet.py`)"}
QUICK_CONFIG = {"preset": "tiny",
                "model": {"frames": 9, "height": 32, "width": 48, "dim": 32, "depth": 1, "heads": 2},
                "train": {"batch_size": 2, "warmup_steps": 2, "eval_every": 1000, "sample_every": 1000}}


class Runner:
    """Runs `h2r` commands, skipping those whose output exists, and records them for the report."""

    def __init__(self, threads: int | None, dry: bool = False):
        self.commands: list[str] = []
        self.threads = threads
        self.dry = dry  # record commands whose output is missing, without running them

    def h2r(self, args: list[str], output: Path | bool, extra: tuple[str, ...] = ()) -> None:
        """Run ``h2r args + extra`` unless ``output`` (a path, or whether it is done) exists; records ``args``."""
        command = ("h2r " + shlex.join(args)).replace(f"{REPO}/", "")  # paths relative to the repository
        if command not in self.commands:
            self.commands.append(command)
        if output is True or (isinstance(output, Path) and output.exists()):
            print(f"done, skipped: {command}", flush=True)
            return
        if self.dry:
            print(f"not run (--report-only): {command}", flush=True)
            return
        print(command, flush=True)
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        if self.threads:
            env["OMP_NUM_THREADS"] = str(self.threads)
        subprocess.run([sys.executable, "-m", "h2r", *args, *extra], check=True, env=env, cwd=REPO)


def run_experiment(work: Path, scale: Scale, seeds: list[int], runner: Runner,
                   only: tuple[str, ...] = (), verify: tuple[str, ...] = ()) -> dict:
    """All stages; returns {variant: {seed: eval results}}, the same for the extra held-out episodes
    (``test_results``, TEST_VARIANTS only), training wall times, and the retraining checks (``reproduced``)
    of the ``verify`` variants and of any earlier ones found in ``work/verify``."""
    config = scale.config
    if config == "quick":
        config = str(work / "quick_config.json")
        work.mkdir(parents=True, exist_ok=True)
        Path(config).write_text(json.dumps(QUICK_CONFIG, indent=2) + "\n")
    train_seed, test_seed = scale.data_seeds
    datasets = (("", scale.episodes, train_seed, scale.heldout, SIGNALS),  # (prefix, episodes, seed, held-out, signals)
                ("test_", scale.test_episodes, test_seed, 1, ("nominal", "logged")))
    for prefix, n_episodes, seed, heldout, signals in datasets:
        episodes = work / f"{prefix}episodes"
        runner.h2r(["simdata", "-o", str(episodes), "--episodes", str(n_episodes), "--robot", scale.robot,
                    "--size", scale.size, "--frames", str(scale.episode_frames), "--seed", str(seed), "--workers",
                    str(scale.workers)], episodes / INDEX_FILE)  # the index is written last
        for signal in signals:
            clips = work / f"{prefix}clips_{signal}"
            runner.h2r(["prepare", str(episodes), "-o", str(clips), "--frames", str(scale.clip_frames),
                        "--size", scale.size, "--signal", signal, "--heldout", str(heldout), "--static", scale.static],
                       clips / SUMMARY_FILE)
    train_s: dict[str, float | None] = {}  # per finished run, from its checkpoint
    results: dict[str, dict[int, dict]] = {}
    test_results: dict[str, dict[int, dict]] = {}
    reproduced: dict[str, dict] = {}
    for v in VARIANTS:
        results[v.name] = {}
        if (only and v.name not in only) or v.name in scale.skipped:
            continue
        for seed in seeds:
            run = work / "runs" / v.run_name(seed, scale)
            steps = v.total_steps(scale)
            _train(runner, v, work, config, seed, steps, run)
            meta = _checkpoint_meta(run)
            trained = meta.get("step") == steps
            if trained:  # the run's own training time, over all its resumed segments
                train_s[run.name] = meta.get("train_s")
            again = work / "verify" / run.name
            if run.name not in reproduced and (v.name in verify or _trained(again, steps)):
                _train(runner, v, work, config, seed, steps, again)
                if trained and _trained(again, steps):
                    reproduced[run.name] = _compare_weights(run, again)
            out = work / "eval" / f"{v.name}_s{seed}.json"
            options = ["--strip", str(out.with_suffix(".png")), *v.eval_options()]
            if (evaluation := _evaluate(runner, run, work, f"clips_{v.test_signal}", "clips_logged", seed, out,
                                        options)) is not None:
                results[v.name][seed] = evaluation
            if v.name in TEST_VARIANTS and (evaluation := _evaluate(
                    runner, run, work, "test_clips_nominal", "test_clips_logged", seed,
                    work / "eval_test" / f"{v.name}_s{seed}.json", v.eval_options())) is not None:
                test_results.setdefault(v.name, {})[seed] = evaluation
    frames = next((r["frames"] for seeds in results.values() for r in seeds.values()), None)  # the models' own
    controls = {} if only else {prefix: controls_of(work, prefix, frames) for prefix in ("", "test_")}
    return {"results": results, "test_results": test_results, "train_s": train_s, "reproduced": reproduced,
            "controls": controls, "data_provenance": data_provenance(work)}


def data_provenance(work: Path) -> dict:
    """What made the episodes of each data set in ``work`` (``provenance`` of its index; None when it predates it),
    keyed by the set's prefix ("" or "test_")."""
    indexes = {prefix: work / f"{prefix}episodes" / INDEX_FILE for prefix in ("", "test_")}
    return {prefix: json.loads(f.read_text()).get("provenance") for prefix, f in indexes.items() if f.is_file()}


def controls_of(work: Path, prefix: str, frames: int | None) -> dict:
    """The baselines and blurred-static controls on the held-out clips of ``work/{prefix}clips_nominal``, over
    their first ``frames`` frames (the models' own; None: all), computed once and kept in ``work/controls`` (they
    need no model and are deterministic)."""
    out = work / "controls" / f"{prefix}blur_{'_'.join(f'{sigma:g}' for sigma in BLUR_PX)}_{frames or 'all'}f.json"
    if not out.is_file():
        save_json(out, evaluate(work / f"{prefix}clips_nominal", "heldout", mask_dir=work / f"{prefix}clips_logged",
                                blur_px=BLUR_PX, frames=frames))
    return json.loads(out.read_text())


def _train(runner: Runner, v: Variant, work: Path, config: str, seed: int, steps: int, run: Path) -> None:
    """`h2r train` of variant ``v`` into ``run``, resumed when a killed run left its state."""
    options = (["--threads", str(runner.threads)] if runner.threads else []) + v.train_options()
    runner.h2r(["train", "--data", str(work / f"clips_{v.train_signal}"), "--config", config, "--layout", v.layout,
                "--steps", str(steps), "--seed", str(seed), *options, "-o", str(run)], _trained(run, steps),
               ("--resume",) if (run / "checkpoint" / "train_state.safetensors").is_file() else ())


def _compare_weights(run: Path, again: Path) -> dict:
    """How far the weights of a retrained run are from the original's (None: different tensors)."""
    a, b = (read_weights(r / "checkpoint" / "model.safetensors") for r in (run, again))
    diff = max(float((a[k].double() - b[k].double()).abs().max()) for k in a) if a.keys() == b.keys() else None
    return {"identical": diff == 0.0, "max_abs_weight_diff": diff,
            "code_versions": [_checkpoint_meta(r).get("code_version", "") for r in (run, again)]}


def _evaluate(runner: Runner, run: Path, work: Path, clips: str, mask_clips: str, seed: int, out: Path,
              extra: tuple[str, ...] | list[str] = ()) -> dict | None:
    """`h2r eval` of ``run`` on the held-out clips of ``work/clips`` (robot mask from ``work/mask_clips``)
    into ``out``; its results, or None when it has not run (--report-only)."""
    runner.h2r(["eval", "--model", str(run), "--data", str(work / clips), "--mask-data", str(work / mask_clips),
                "--seed", str(seed), *extra, "-o", str(out)], out)
    return json.loads(out.read_text()) if out.is_file() else None


def _checkpoint_meta(run: Path) -> dict:
    """The run's checkpoint ``config.json`` (step, train_s, ...), empty when it has none."""
    config = run / "checkpoint" / "config.json"
    return json.loads(config.read_text()) if config.is_file() else {}


def _trained(run: Path, steps: int) -> bool:
    """Whether ``run`` holds a checkpoint of its last step (a killed run is resumed, not evaluated)."""
    return _checkpoint_meta(run).get("step") == steps


def stat(values: list[float | None]) -> str:
    """'mean ± sd' over seeds (sd only with several), '–' when missing."""
    vals = [v for v in values if v is not None]
    if not vals:
        return "–"
    return f"{np.mean(vals):.3f}" + (f" ± {np.std(vals, ddof=1):.3f}" if len(vals) > 1 else "")


def paired_difference(a: dict, b: dict, key: str, draws: int = 2000) -> dict:
    """Mean over clips of a[key] - b[key] (per-clip metrics of two methods on the same clips), with 95% bootstrap
    intervals (fixed resampling seed) that resample clips and, since clips of one episode share its motion,
    whole episodes; plus the numbers of clips and episodes with both values."""
    names = [n for n in a if n in b and a[n].get(key) is not None and b[n].get(key) is not None]
    diff = np.array([a[n][key] - b[n][key] for n in names])
    episodes, index = np.unique([episode_of(n) for n in names], return_inverse=True)
    out = {"mean": float("nan"), "clips_ci": (float("nan"),) * 2, "episodes_ci": (float("nan"),) * 2,
           "clips": len(diff), "episodes": len(episodes)}
    if not len(diff):
        return out
    rng = np.random.default_rng(0)
    clip_means = diff[rng.integers(0, len(diff), (draws, len(diff)))].mean(axis=1)
    sums, counts = np.bincount(index, diff), np.bincount(index)
    picks = rng.integers(0, len(episodes), (draws, len(episodes)))
    episode_means = sums[picks].sum(axis=1) / counts[picks].sum(axis=1)
    return out | {"mean": float(diff.mean()),
                  "clips_ci": tuple(float(q) for q in np.quantile(clip_means, (0.025, 0.975))),
                  "episodes_ci": tuple(float(q) for q in np.quantile(episode_means, (0.025, 0.975)))}


def _beats_baselines(who: str, variant: str) -> tuple:
    """The claims that ``variant``'s model beats each model-free baseline on moving-object pixels."""
    return tuple((f"{who} beats the {b} baseline on moving-object pixels", (variant, "model"), (variant, b),
                  "psnr_moving", 0.0) for b in BASELINES)


# (statement, (variant, method), (variant, method), metric, margin the claim needs in that metric)
CLAIMS = (
    ("mesh + depth beats the state (AdaLN) baseline by >= 2 dB PSNR", ("mesh_depth", "model"),
     ("state", "model"), "psnr", 2.0),
    *_beats_baselines("mesh + depth", "mesh_depth"),
    ("the default model beats the state (AdaLN) baseline by >= 2 dB PSNR", ("default", "model"),
     ("state", "model"), "psnr", 2.0),
    *_beats_baselines("the default model", "default"),
    *_beats_baselines("the default model's one-step mean", "default_mean"),
    ("training longer helps (default model vs mesh + depth, moving-object PSNR)", ("default", "model"),
     ("mesh_depth", "model"), "psnr_moving", 0.0),
    ("nominal mesh beats raw-action mesh (PSNR)", ("mesh_nominal", "model"), ("mesh_raw", "model"), "psnr", 0.0),
    ("adding depth helps (mesh + depth vs mesh, PSNR)", ("mesh_depth", "model"), ("mesh_nominal", "model"),
     "psnr", 0.0),
    ("logged/logged (oracle) beats logged/nominal (PSNR)", ("logged_logged", "model"), ("logged_nominal", "model"),
     "psnr", 0.0),
    ("nominal/nominal beats logged/nominal (PSNR)", ("mesh_depth", "model"), ("logged_nominal", "model"),
     "psnr", 0.0),
    ("weighting moving-object pixels helps there (weighted vs plain mesh + depth, moving-object PSNR)",
     ("mesh_depth_moving", "model"), ("mesh_depth", "model"), "psnr_moving", 0.0),
    *_beats_baselines("weighted mesh + depth", "mesh_depth_moving"),
    *_beats_baselines("weighted mesh + depth's one-step mean", "mesh_depth_moving_mean"),
    *_beats_baselines("the regression model", "regression"),
    ("weighting moving-object pixels keeps PSNR (weighted vs plain mesh + depth, PSNR)",
     ("mesh_depth_moving", "model"), ("mesh_depth", "model"), "psnr", 0.0),
)


# the claims the extra held-out episodes can check: moving-object PSNR among TEST_VARIANTS
EXTRA_SET_CLAIMS = tuple(c for c in CLAIMS if c[3] == "psnr_moving" and {c[1][0], c[2][0]} <= set(TEST_VARIANTS))


def judge(results: dict, seed: int, claim: tuple) -> dict | None:
    """A claim's paired difference (``paired_difference``) with its ``verdict``, judged on the interval over
    episodes: "yes", "no" or "not resolved"; None when one of its evaluations is missing."""
    _, (va, ma), (vb, mb), key, margin = claim
    if seed not in results.get(va, {}) or seed not in results.get(vb, {}):
        return None
    d = paired_difference(results[va][seed]["methods"][ma]["clips"], results[vb][seed]["methods"][mb]["clips"], key)
    low, high = d["episodes_ci"]
    return d | {"verdict": "yes" if low > margin else "no" if high < margin else "not resolved"}


def ran(claims: tuple, scale: Scale) -> tuple:
    """The claims whose variants both run at ``scale``."""
    return tuple(c for c in claims if not {c[1][0], c[2][0]} & set(scale.skipped))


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
    lines += [f"- {k}: {_wall(s)}" for k, s in run["train_s"].items()]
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


def blur_claims(scale: Scale) -> tuple:
    """The claims against the blurred-static control (its results go in as the variant "control")."""
    bar = f"static blurred {BLUR_CLAIM_PX:g} px"
    return ((f"blurring the static frame by {BLUR_CLAIM_PX:g} px beats it on moving-object pixels", ("control", bar),
             ("control", "static"), "psnr_moving", 0.0),
            *((f"{BY_NAME[n].title(scale)} beats the {bar} frame on moving-object pixels", (n, "model"),
               ("control", bar), "psnr_moving", 0.0) for n in CHECKED if n not in scale.skipped))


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


def _num(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}"


def _wall(seconds: float | None, unit: str = "s") -> str:
    if seconds is None:
        return "not recorded (resumed from a checkpoint that predates wall-time tracking)"
    return f"{seconds / 60:.0f} min" if unit == "min" else f"{seconds:.0f} s"


def ship_default(work: Path, run: dict, seed: int, runner: Runner, scale: Scale, target: Path = DEFAULT_MODEL
                 ) -> Path:
    """Copy the `default` variant's checkpoint of ``seed`` to ``target`` (checkpoints/default) with a model card."""
    variant = BY_NAME["default"]
    name = variant.run_name(seed, scale)
    source = work / "runs" / name / "checkpoint"
    meta = _checkpoint_meta(source.parent)
    evaluation = run["results"]["default"][seed]
    means = {m: evaluation["methods"][m]["mean"] for m in ("model", *BASELINES)}
    rows = [f"| {m} | " + " | ".join(_num(means[m].get(k)) for k in ("psnr", "ssim", "psnr_moving")) + " |"
            for m in means]
    commands = [c for c in runner.commands if any(k in c for k in ("h2r simdata", "--signal nominal", f"runs/{name}"))]
    extra = run.get("test_results", {}).get("default", {}).get(seed)
    extra_line = [] if extra is None else [
        f"On {scale.test_episodes} more held-out episodes (simdata seed {scale.data_seeds[1]}; {extra['clips']} clips, "
        f"{extra['clips_with_motion']} with motion), moving-object PSNR dB: "
        + ", ".join(f"{m} {_num(extra['methods'][m]['mean'].get('psnr_moving'))}" for m in ("model", *BASELINES))
        + ".", ""]
    params = sum(t.numel() for t in read_weights(source / "model.safetensors").values())
    card = "\n".join([
        "# Default world model (`h2r convert` without `--model`)", "",
        (f"{BACKBONES.get(meta['model']['backbone'], meta['model']['backbone'])}, layout `{meta['layout']}`, "
        f"{params / 1e6:.2f} M parameters, {meta['model']['frames']} frames at "
        f"{meta['model']['height']}x{meta['model']['width']}; longer videos are sampled in windows of that length. "
        "Trained from scratch on CPU by `benchmarks/experiment.py` (its `default` variant: the `mesh_depth` command "
        f"with {variant.factor(scale)}x the steps); `examples/train_default_model.sh` runs the same data and "
        "training commands."), "",
        (f"- **Data:** {scale.episodes} simulated `{scale.robot}` table-top episodes (`h2r simdata`, seed "
        f"{scale.data_seeds[0]}) of {scale.episode_frames} frames, cut into {scale.clip_frames}-frame clips at "
        f"{scale.size} rendered from the nominal trajectory (`h2r prepare --signal nominal`); "
        f"{int(scale.heldout * 100)}% of episodes held out."),
        (f"- **Training:** {meta['step']} steps of batch {meta['train']['batch_size']}, AdamW lr "
        f"{meta['train']['lr']}, EMA {meta['train']['ema_decay']}, seed {meta['train']['seed']}; "
        "on a 2-core CPU (machine and load: `docs/results.md`; torch threads as in the command below), training "
        f"wall time {_wall(run['train_s'].get(name), 'min')}."),
        (f"- **Held-out metrics** ({evaluation['clips']} clips, {evaluation['clips_with_motion']} with moving-object "
        f"pixels; sampling with {meta['model'].get('sample_steps', 20)} Euler steps, seed 0):"), "",
        "| method | PSNR dB | SSIM | moving-object PSNR dB |", "|---|---|---|---|", *rows, "", *extra_line,
        "Full comparison with the other variants: `docs/results.md`.", "", "## Commands", "", "```",
        *commands, "```", ""])
    if target.exists():
        shutil.rmtree(target)
    target.mkdir(parents=True)
    for file in ("config.json", "model.safetensors"):
        shutil.copy2(source / file, target / file)
    (target / "MODEL_CARD.md").write_text(card)
    return target


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="tiny data, a 1-block model and 10 steps per variant")
    p.add_argument("--work", type=Path, help="data and runs folder (default data/experiment, data/experiment_v2 "
                   "for --scale v2)")
    p.add_argument("--out", type=Path, help="report folder (default docs/, or WORK/report with --quick); the "
                   "JSON goes to OUT/results/, or to benchmarks/results/experiment.json for a full run into docs/")
    p.add_argument("--steps", type=int, help="training steps per variant (default 1000, 10 with --quick)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds (default 0)")
    p.add_argument("--scale", choices=SCALES, default="full",
                   help="full: the current data and model (default); v2: the data and tiny DiT of docs/results_v2")
    p.add_argument("--robot", help="simulated robot(s), comma-separated (default: the scale's)")
    p.add_argument("--threads", type=int, help="torch threads per training run")
    p.add_argument("--report-only", action="store_true",
                   help="write the report from the finished runs; list the missing ones as not run")
    p.add_argument("--ship-default", action="store_true",
                   help="copy the default variant's checkpoint (first seed) to checkpoints/default with a model card")
    p.add_argument("--only", nargs="+", choices=[v.name for v in VARIANTS], default=(),
                   help="run only these variants and write no report")
    p.add_argument("--verify", nargs="+", choices=[v.name for v in VARIANTS], default=(),
                   help="retrain these variants from scratch (each seed) and compare their weights with the runs'")
    args = p.parse_args()
    if args.ship_default and (args.quick or args.only or args.scale != "full"):
        p.error("--ship-default needs the full experiment (no --quick, no --only, --scale full)")
    scale = QUICK if args.quick else SCALES[args.scale]
    scale = replace(scale, **{k: v for k, v in (("steps", args.steps), ("robot", args.robot)) if v})
    args.work = args.work or REPO / "data" / ("experiment" if args.scale == "full" else f"experiment_{args.scale}")
    docs = REPO / "docs" / ("" if args.scale == "full" else f"results_{args.scale}")
    out = args.out or (args.work / "report" if args.quick else docs)
    runner = Runner(args.threads, dry=args.report_only)
    start = time.perf_counter()
    run = run_experiment(args.work, scale, args.seeds, runner, tuple(args.only), tuple(args.verify))
    if args.only:
        print(f"finished {', '.join(args.only)}; rerun without --only for the report")
        return
    text = report(run, args.seeds, scale, runner, out / "results", time.perf_counter() - start)
    (out / "results.md").write_text(text)
    json_path = (out / "results" / "experiment.json" if args.quick or args.out
                 else RESULTS if args.scale == "full" else RESULTS_V2)
    json_path.write_text(json.dumps({"scale": scale.__dict__, "seeds": args.seeds, **run}, indent=1) + "\n")
    print(text.split("## Frame strips")[0])
    print(f"wrote {out / 'results.md'} and {json_path}")
    if args.ship_default:
        print(f"default model: {ship_default(args.work, run, args.seeds[0], runner, scale)}")


if __name__ == "__main__":
    main()
