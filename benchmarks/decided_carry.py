"""How far a decided (not learned) carry of the grasped object lifts the composite's moving-object PSNR.

Issue #21's models hedge: where an object may go with the hand they paint half of it in each place. This measures,
model-free, what committing would give on simulated human clips (`h2r humansim`), each converted as `h2r score`
does (`h2r.score`: retarget, render, ground truth). The `carry` video is the composite with the object moved by the
rule of `h2r.stages.carry` (contact, what stands on the table there, the end effector's centroid, put down at the grasp height).

With ``--model`` the world model also samples each clip as ``h2r convert`` does, once from the clip's streams
(``model``) and once with the carried frames as its static context (``model_carry``): does it refine the carry?
Object PSNR is `h2r.score`'s (the moved objects' ground-truth pixels, the robot left out). Writes JSON:

    python benchmarks/decided_carry.py CLIPS_DIR [CLIPS_DIR ...] --robot panda_inspire -o results.json [--workers 2]
        [--model checkpoints/default]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from h2r.score import bootstrap_ci, load_scene_truth, object_pixels, video_scores
from h2r.stages import carry as rule


def score_clip(path: str, robot: str, model: str | None = None) -> dict:
    """Scores of the static frame, the composite and the carried composite on one clip (and, with ``model``, of
    the world model sampled from the clip's streams and from the carried ones)."""
    from h2r.pipeline import ConvertConfig, load_input, retarget_stage
    from h2r.sim.ground_truth import render_ground_truth
    from h2r.stages.conditions import composite_video, render_stage
    from h2r.stages.generation import generate_stage

    _, clip = load_input(path)
    truth = load_scene_truth(path, clip)
    trajectory, _ = retarget_stage(clip, ConvertConfig(robot=robot, model=None), source=path)
    bundle = render_stage(trajectory, clip)
    carried_bundle, carry = rule.carry_bundle(bundle, trajectory, clip)
    gt = render_ground_truth(clip, truth, trajectory)
    object_px = object_pixels(gt, truth.moved)
    videos = {"static": bundle.static_rgb, "composite": composite_video(bundle), "carry": composite_video(carried_bundle)}
    if model is not None:
        videos["model"] = generate_stage(bundle, trajectory, clip, model, carry=False)[0]
        videos["model_carry"] = generate_stage(bundle, trajectory, clip, model, carry=True)[0]
    return {"clip": path, "task": truth.task, "object_px": int(object_px.sum()), "decided": carry.report(),
            **{name: video_scores(video, gt, object_px) for name, video in videos.items()}}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", help="folders of simulated human clips (h2r humansim)")
    p.add_argument("--robot", default="panda_inspire")
    p.add_argument("-o", "--output", required=True, help="results JSON")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--model", help="also score this world-model checkpoint, without and with the carry")
    args = p.parse_args()
    paths = [str(f) for d in args.folders for f in sorted(Path(d).glob("clip_*.npz"))]
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        rows = list(pool.map(score_clip, paths, [args.robot] * len(paths), [args.model] * len(paths)))
    moved = [r for r in rows if r["object_px"] > 0]
    names = ["static", "composite", "carry"] + (["model", "model_carry"] if args.model else [])
    pairs = [("carry", "composite")] + ([("model", "composite"), ("model_carry", "composite"),
                                          ("model_carry", "model")] if args.model else [])
    summary = {}
    for metric in ("psnr", "object_psnr", "robot_psnr"):
        clips = moved if metric == "object_psnr" else [r for r in rows if r["composite"][metric] is not None]
        for name in names:
            summary[f"{name}: {metric}"] = float(np.mean([r[name][metric] for r in clips]))
        for a, b in pairs:
            diff = np.array([r[a][metric] - r[b][metric] for r in clips])
            summary[f"{a} - {b}: {metric}"] = {"mean": float(diff.mean()), "ci95": bootstrap_ci(diff)}
    for key, value in summary.items():
        print(f"{key:32s} {value if isinstance(value, float) else value['mean']:+.2f}"
              + ("" if isinstance(value, float) else f" [{value['ci95'][0]:+.2f}, {value['ci95'][1]:+.2f}]"))
    result = {"robot": args.robot, "model": args.model, "folders": args.folders, "clips": len(rows), "clips_with_moved_objects": len(moved),
              "rule": {"contact_m": rule.CONTACT_M, "contact_px": rule.CONTACT_PX, "table_gap_m": rule.TABLE_GAP_M, "object_radius_m": rule.OBJECT_RADIUS_M,
                       "max_region": rule.MAX_REGION, "release_frames": rule.RELEASE_FRAMES,
                       "lift_m": rule.LIFT_M, "place_m": rule.PLACE_M, "push_speed_m": rule.PUSH_SPEED_M,
                       "push_level_m": rule.PUSH_LEVEL_M, "pushed_m": rule.PUSHED_M},
              "summary": summary, "per_clip": rows}
    out = Path(args.output)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(out)


if __name__ == "__main__":
    main()
