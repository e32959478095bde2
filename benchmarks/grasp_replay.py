"""Grasp replay alone (no rendering, no world model): do retargeted grasps hold in physics, with and without
the grasp terms (issue 22)?

Each held-out simulated human clip is retargeted as ``h2r score`` retargets it
(``h2r.stages.retargeting.retarget_clip``) once without its object geometry (``off``, what ``h2r convert`` does) and once with it (``on``: the scene truth's
objects, ``retarget.grasp``), and replayed in physics by ``h2r.sim.grasp_replay.replay_grasp``, the function
``h2r score`` uses. Rates: over the grasp-lift and pick-and-place clips (the issue's target) and, as ``h2r score``
counts, over every clip in which the hand moves an object (pushes too).

    OMP_NUM_THREADS=1 python benchmarks/grasp_replay.py [--robots panda_inspire ...] [--grasp off on] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from h2r.io import save_json
from h2r.provenance import provenance
from h2r.score import clip_paths

ROOT = Path(__file__).resolve().parents[1]
CLIPS = [ROOT / "data/h2r/heldout_s9101", ROOT / "data/h2r/heldout_s9102"]
ROBOTS = ("panda_inspire", "panda_allegro", "panda_gripper")
GRASP_TASKS = ("grasp_lift", "pick_place")
RESULTS = Path(__file__).parent / "results" / "grasp_replay.json"


def replay_clip(path: Path, robot: str, grasp: bool) -> dict:
    """One clip: retarget (with or without its objects) and replay; its record."""
    from h2r.formats.scene_truth import load_scene_truth
    from h2r.pipeline import load_input
    from h2r.sim.grasp_replay import replay_grasp
    from h2r.stages.retargeting import retarget_clip

    _, clip = load_input(path)
    truth = load_scene_truth(path, clip)
    start = time.process_time()
    trajectory, result = retarget_clip(clip, robot, truth=truth if grasp else None)
    retarget_cpu_s = time.process_time() - start
    replay = replay_grasp(clip, truth, trajectory)
    report = result.report
    return {"clip": str(path.relative_to(ROOT)), "task": truth.task, "side": clip.side, **replay.to_json(),
            "retarget_cpu_s": retarget_cpu_s, "wrist_pos_err_mm": report["wrist_pos_err_mm"]["mean"],
            "fingertip_err_mm": report["fingertip_err_mm"]["mean"],
            "joint_limit_violations": report["joint_limit_violations"],
            "velocity_limit_violations": report["velocity_limit_violations"], "grasp": report["grasp"]}


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def rates(records: list[dict]) -> dict:
    """Success rates over the grasp tasks and over every clip with a moved object, and retargeting figures."""
    def rate(rows: list[dict]) -> dict:
        return {"success_rate": float(np.mean([r["success"] for r in rows])) if rows else None, "clips": len(rows)}

    judged = [r for r in records if r["success"] is not None]
    return {"grasp_tasks": rate([r for r in judged if r["task"] in GRASP_TASKS]),
            "all_moved (as h2r score)": rate(judged),
            "per_task": {t: rate([r for r in judged if r["task"] == t]) for t in sorted({r["task"] for r in judged})},
            "wrist_pos_err_mm_mean": float(np.mean([r["wrist_pos_err_mm"] for r in records])),
            # where the human's wrist is followed (away from holds and their lead-ins); None with the terms off
            "wrist_followed_pos_err_mm_mean": _mean([r["grasp"]["wrist_followed_pos_err_mm"]["mean"] for r in records
                                                     if r["grasp"].get("wrist_followed_frames")]),
            "fingertip_err_mm_mean": float(np.mean([r["fingertip_err_mm"] for r in records])),
            "limit_violations": int(sum(r["joint_limit_violations"] + r["velocity_limit_violations"]
                                        for r in records)),
            "retarget_cpu_s_mean": float(np.mean([r["retarget_cpu_s"] for r in records]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS))
    parser.add_argument("--grasp", nargs="+", choices=("off", "on"), default=["off", "on"])
    parser.add_argument("--limit", type=int, help="first N clips only (a quick look)")
    parser.add_argument("--clips", nargs="+", metavar="NAME",
                        help="only the clips whose path contains one of these, e.g. s9101/clip_00004")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("-o", "--output", type=Path, help=f"results file (default {RESULTS.relative_to(ROOT)}, "
                        "not written with --limit or --clips unless given)")
    args = parser.parse_args()
    paths = [p for p in clip_paths(CLIPS, args.limit) if not args.clips or any(c in str(p) for c in args.clips)]
    jobs = [(p, robot, mode == "on") for robot in args.robots for mode in args.grasp for p in paths]
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        records = list(pool.map(replay_clip, *zip(*jobs)))
    results: dict = {}
    for robot in args.robots:
        for mode in args.grasp:
            rows = [r for r, (_, rb, g) in zip(records, jobs) if rb == robot and g == (mode == "on")]
            results.setdefault(robot, {})[f"grasp_{mode}"] = {**rates(rows), "clips": rows}
            summary = results[robot][f"grasp_{mode}"]
            print(f"{robot:14s} grasp {mode:3s}: grasp tasks {summary['grasp_tasks']['success_rate']:.3f} "
                  f"({summary['grasp_tasks']['clips']} clips), all moved "
                  f"{summary['all_moved (as h2r score)']['success_rate']:.3f}, wrist "
                  f"{summary['wrist_pos_err_mm_mean']:.2f} mm, violations {summary['limit_violations']}")
    output = args.output or (RESULTS if args.limit is None and not args.clips else None)
    if output is not None:
        out = {"clips": [str(c.relative_to(ROOT)) for c in CLIPS], "results": results, "provenance": provenance(),
               "command": "OMP_NUM_THREADS=1 python benchmarks/grasp_replay.py " + " ".join(
                   f"--{k} {' '.join(v) if isinstance(v, list) else v}" for k, v in
                   (("robots", args.robots), ("grasp", args.grasp), ("clips", args.clips or [])) if v)}
        existing = json.loads(output.read_text()) if output.exists() else {}
        for robot, modes in existing.get("results", {}).items():
            for mode, value in modes.items():
                out["results"].setdefault(robot, {}).setdefault(mode, value)
        save_json(output, out)


if __name__ == "__main__":
    main()
