"""Issue #21's measurable criteria for a world model, read from its `h2r eval` and `h2r score` results.

Each row is a margin (model minus a baseline, dB), its 95 % interval (``h2r score``'s, which resamples clips; for
``h2r eval`` robot episodes, one that resamples whole episodes), the target, and whether it holds: the margin at or
above the target and, where #21 asks for it, the interval clear of zero. Rows whose results are not given are left
out. ``examples/evaluate_default_model.sh`` makes every input; writes one JSON (default
``benchmarks/results/world_model_checklist.json``)::

    python benchmarks/world_model_checklist.py --human-score human.json --robot-eval test.json --ur5-eval ur5.json \\
        [--demo-score demo.json] [--fewstep-score fewstep_default.json fewstep_50steps.json] [--state-eval state.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from experiment.statistics import paired_difference

from h2r.io import load_json, save_json

RESULTS = Path(__file__).resolve().parent / "results" / "world_model_checklist.json"
FEWSTEP_TOLERANCE_DB = 0.3


def _row(criterion: str, mean: float, ci: tuple[float, float] | None, target: float, clear_of_zero: bool,
         n: int) -> dict:
    holds = bool(mean >= target and (not clear_of_zero or (ci is not None and ci[0] > 0)))
    return {"criterion": criterion, "mean": float(mean), "ci95": None if ci is None else [float(c) for c in ci],
            "target": target, "clear_of_zero": clear_of_zero, "n": int(n), "holds": holds}


def human_rows(score: dict, tag: str) -> list[dict]:
    """Margins of an `h2r score` result: object PSNR over static, composite and blur (+1, clear of zero), PSNR over
    composite (+1), robot PSNR at most 1 dB below composite."""
    diff = score["differences"]
    rows = [_row(f"{tag}: object PSNR - {b}", d["mean"], d["ci95"], 1.0, True, d["clips"])
            for b in ("static", "composite", "blur") for d in [diff[f"model - {b}: object_psnr"]]]
    d = diff["model - composite: psnr"]
    rows.append(_row(f"{tag}: PSNR - composite", d["mean"], d["ci95"], 1.0, False, d["clips"]))
    d = diff["model - composite: robot_psnr"]
    rows.append(_row(f"{tag}: robot PSNR - composite", d["mean"], d["ci95"], -1.0, False, d["clips"]))
    d = diff["model - overlay: object_psnr"]
    rows.append(_row(f"{tag}: object PSNR - overlay (reported, no target)", d["mean"], d["ci95"], -np.inf, False,
                     d["clips"]))
    return rows


def best_blur(methods: dict) -> str:
    """The blurred static baseline with the highest moving-object PSNR."""
    blurred = [name for name in methods if name.startswith("static blurred")]
    return max(blurred, key=lambda name: methods[name]["mean"]["psnr_moving"])


def eval_rows(evaluation: dict, tag: str, baselines: tuple[str, ...], target: float) -> list[dict]:
    """Moving-object PSNR margins of an `h2r eval` result over ``baselines`` ("blur" is the best blur radius),
    intervals over episodes."""
    methods = evaluation["methods"]
    rows = []
    for baseline in baselines:
        name = best_blur(methods) if baseline == "blur" else baseline
        d = paired_difference(methods["model"]["clips"], methods[name]["clips"], "psnr_moving")
        rows.append(_row(f"{tag}: moving-object PSNR - {name}", d["mean"], d["episodes_ci"], target, True,
                         d["clips"]))
    return rows


def state_row(evaluation: dict, state: dict) -> dict:
    """PSNR of mesh + depth over the `state` layout's model on the same clips (#21: at least 2 dB)."""
    d = paired_difference(evaluation["methods"]["model"]["clips"], state["methods"]["model"]["clips"], "psnr")
    return _row("robot episodes: PSNR - state model", d["mean"], d["episodes_ci"], 2.0, False, d["clips"])


def fewstep_row(default: dict, many: dict) -> dict:
    """Object PSNR of the default sampling minus many-step sampling on the same clips: at most the tolerance below."""
    a = {c["clip"]: c["methods"]["model"]["object_psnr"] for c in default["clips"]}
    b = {c["clip"]: c["methods"]["model"]["object_psnr"] for c in many["clips"]}
    diff = np.array([a[k] - b[k] for k in a if k in b and a[k] is not None and b[k] is not None])
    steps = default["steps"] or "the model's"
    return _row(f"{steps} minus {many['steps']} sampling steps: object PSNR", diff.mean(), None,
                -FEWSTEP_TOLERANCE_DB, False, len(diff))


def demo_row(score: dict) -> dict:
    d = score["differences"]["model - composite: object_psnr"]
    return _row("demo clip: object PSNR - composite", d["mean"], None, 0.0, False, d["clips"])


def _load(path: Path | None) -> dict | None:
    return None if path is None else load_json(path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--human-score", type=Path, help="h2r score on the 40 held-out human clips")
    p.add_argument("--robot-eval", type=Path, help="h2r eval on held-out robot episodes (nominal, --mask-data)")
    p.add_argument("--ur5-eval", type=Path, help="h2r eval on ur5_inspire episodes (never trained on)")
    p.add_argument("--state-eval", type=Path, help="h2r eval of a state-layout model on --robot-eval's clips")
    p.add_argument("--demo-score", type=Path, help="h2r score on examples/hand_clip.npz")
    p.add_argument("--fewstep-score", type=Path, nargs=2, metavar=("DEFAULT", "MANY"),
                   help="h2r score of the same clips with the model's steps and with many (e.g. 50)")
    p.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = p.parse_args()
    human, robot, ur5 = _load(args.human_score), _load(args.robot_eval), _load(args.ur5_eval)
    rows = []
    if human:
        rows += human_rows(human, "human clips")
    if robot:
        rows += eval_rows(robot, "robot episodes", ("static", "composite", "blur"), 1.0)
        if args.state_eval:
            rows.append(state_row(robot, _load(args.state_eval)))
    if ur5:
        rows += eval_rows(ur5, "ur5_inspire", ("composite",), 0.0)
    if args.demo_score:
        rows.append(demo_row(_load(args.demo_score)))
    if args.fewstep_score:
        rows.append(fewstep_row(*(_load(path) for path in args.fewstep_score)))
    if not rows:
        p.error("give at least one results file (--human-score, --robot-eval, ...)")
    for row in rows:
        ci = "" if row["ci95"] is None else f" [{row['ci95'][0]:+.2f}, {row['ci95'][1]:+.2f}]"
        target = "" if not np.isfinite(row["target"]) else f"target {row['target']:+.1f}" + (
            ", clear of 0" if row["clear_of_zero"] else "")
        verdict = "" if not target else ("holds" if row["holds"] else "MISSED")
        print(f"{row['criterion']:<58} {row['mean']:+6.2f}{ci:<18} {target:<24} {verdict}")
    inputs = {k: str(v) for k, v in vars(args).items() if k != "output" and v is not None}
    save_json(args.output, {"rows": [r | {"target": r["target"] if np.isfinite(r["target"]) else None}
                                     for r in rows], "inputs": inputs})
    print("wrote", args.output)


if __name__ == "__main__":
    main()
