"""How far a decided (not learned) carry of the grasped object lifts the composite's moving-object PSNR.

Issue #21's models hedge: where an object may go with the hand they paint half of it in each place. This measures,
model-free, what committing would give on simulated human clips (`h2r humansim`), each converted as `h2r score`
does (`h2r.score`: retarget, render, ground truth). The `carry` video is the composite with the object moved by a
rule on the rendered streams and the camera (for the end effector's height):

- contact: static-scene pixels whose depth lies within ``CONTACT_M`` of the end-effector depth drawn within
  ``CONTACT_PX`` (the end effector touches the scene there);
- grasp: from the first frame with contact, the object is the static frame's flood fill from the contact pixels
  (colour within ``COLOUR_TOL`` of each seed; a seed's fill is dropped when it covers over ``MAX_REGION`` of the
  image: a seed on the table);
- carry: the object moves with the centroid of the end-effector depth. Let go (no contact for ``RELEASE_FRAMES``
  frames) before the end effector has risen ``LIFT_M`` above its height at the grasp, it was no grasp (a brush or a
  push): it stays put. Once lifted, it is carried until the end effector comes back within ``PLACE_M`` of that
  height (put down), and stays where it was left. Its place shows the static frame inpainted.

With ``--model`` the world model also samples each clip as ``h2r convert`` does, once from the clip's streams
(``model``) and once with the carried frames as its static context (``model_carry``): does it refine the carry?
Object PSNR is `h2r.score`'s (the moved objects' ground-truth pixels, the robot left out). Writes JSON:

    python benchmarks/decided_carry.py CLIPS_DIR [CLIPS_DIR ...] --robot panda_inspire -o results.json [--workers 2]
        [--model checkpoints/default]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from h2r.score import bootstrap_ci, load_scene_truth, object_pixels, video_scores

CONTACT_M = 0.04
CONTACT_PX = 3
COLOUR_TOL = 40
MAX_REGION = 0.15
RELEASE_FRAMES = 3
LIFT_M = 0.03
PLACE_M = 0.015
SEEDS = 20


def contact_pixels(eef_depth_m: np.ndarray, scene_depth_m: np.ndarray) -> np.ndarray:
    """(H, W) bool: scene pixels within ``CONTACT_M`` of an end-effector depth drawn within ``CONTACT_PX``."""
    drawn = eef_depth_m > 0
    kernel = np.ones((2 * CONTACT_PX + 1,) * 2, np.uint8)
    nearest = cv2.erode(np.where(drawn, eef_depth_m, np.inf).astype(np.float32), kernel)
    farthest = cv2.dilate(np.where(drawn, eef_depth_m, -np.inf).astype(np.float32), kernel)
    known = scene_depth_m > 0
    return known & np.isfinite(nearest) & (scene_depth_m >= nearest - CONTACT_M) & \
        (scene_depth_m <= farthest + CONTACT_M)


def object_region(static_rgb: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """(H, W) bool: the union of the flood fills of ``static_rgb`` from up to ``SEEDS`` of the ``seeds (N, 2)``
    (row, column), each left out when it covers over ``MAX_REGION`` of the image (a seed on the table)."""
    H, W = static_rgb.shape[:2]
    image = np.array(static_rgb)  # floodFill wants a writable image, even when it fills only the mask
    flags = 4 | cv2.FLOODFILL_MASK_ONLY | cv2.FLOODFILL_FIXED_RANGE | (255 << 8)
    region = np.zeros((H, W), bool)
    for y, x in seeds[:: max(1, len(seeds) // SEEDS)]:
        if region[y, x]:
            continue
        fill = np.zeros((H + 2, W + 2), np.uint8)
        cv2.floodFill(image, fill, (int(x), int(y)), (0, 0, 0), (COLOUR_TOL,) * 3, (COLOUR_TOL,) * 3, flags)
        if (fill > 0).mean() <= MAX_REGION:
            region |= fill[1:-1, 1:-1] > 0
    return region


def centroid(eef_depth_m: np.ndarray) -> np.ndarray | None:
    ys, xs = np.nonzero(eef_depth_m > 0)
    return np.array([xs.mean(), ys.mean()]) if len(xs) else None


def eef_height_m(eef_depth_m: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """(T,) world height (z) of the mean point of each frame's end-effector depth (NaN where none is drawn);
    ``T_world_cam`` (T, 4, 4) or one (4, 4)."""
    poses = np.broadcast_to(T_world_cam, (len(eef_depth_m), 4, 4))
    heights = np.full(len(eef_depth_m), np.nan)
    for t, (depth, pose) in enumerate(zip(eef_depth_m, poses)):
        v, u = np.nonzero(depth > 0)
        if len(u):
            z = depth[v, u]
            p_cam = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1).mean(axis=0)
            heights[t] = (pose[:3, :3] @ p_cam + pose[:3, 3])[2]
    return heights


def carry_video(static_rgb: np.ndarray, scene_depth_m: np.ndarray, eef_depth_m: np.ndarray,
                eef_height: np.ndarray) -> np.ndarray:
    """(T, H, W, 3) uint8: the static frames with the grasped object carried by the rule of the module docstring
    (``static_rgb`` and ``scene_depth_m`` T or 1 frames, ``eef_depth_m`` (T, H, W), ``eef_height`` (T,) m)."""
    T, H, W = eef_depth_m.shape
    static = np.broadcast_to(static_rgb, (T, H, W, 3))
    scene = np.broadcast_to(scene_depth_m, (T, H, W))
    out = static.copy()
    region, grasped_at, lifted, placed, offset, missed = None, 0, False, False, np.zeros(2), 0
    for t in range(T):
        touching = contact_pixels(eef_depth_m[t], scene[t]).any()
        if region is None and touching and not placed:
            region = object_region(static[t], np.argwhere(contact_pixels(eef_depth_m[t], scene[t])))
            start = centroid(eef_depth_m[t])
            if not region.any() or start is None:
                region = None
                continue
            image, grasped_at, lifted, missed, offset = np.array(static[t]), t, False, 0, np.zeros(2)
            hole = cv2.inpaint(image, region.astype(np.uint8) * 255, 5, cv2.INPAINT_TELEA)
            height0 = eef_height[t]
        if region is None:
            continue
        rise = eef_height[t] - height0
        missed = 0 if touching or lifted else missed + 1
        if not lifted and missed > RELEASE_FRAMES:  # let go before lifting: not a grasp, the object stays put
            out[grasped_at:t] = static[grasped_at:t]
            region = None
            continue
        lifted = lifted or rise > LIFT_M
        placed = placed or (lifted and rise < PLACE_M)
        now = centroid(eef_depth_m[t])
        if not placed and now is not None:
            offset = now - start
        shift = np.float32([[1, 0, offset[0]], [0, 1, offset[1]]])
        moved = cv2.warpAffine(image, shift, (W, H), flags=cv2.INTER_LINEAR)
        moved_region = cv2.warpAffine(region.astype(np.uint8), shift, (W, H), flags=cv2.INTER_NEAREST) > 0
        out[t] = np.where(moved_region[..., None], moved, np.where(region[..., None], hole, static[t]))
    return out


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
    carried = carry_video(bundle.static_rgb, bundle.scene_depth, bundle.eef_depth,
                          eef_height_m(bundle.eef_depth, clip.K, clip.T_world_cam))
    carried_bundle = dataclasses.replace(bundle, static_rgb=carried)
    gt = render_ground_truth(clip, truth, trajectory)
    object_px = object_pixels(gt, truth.moved)
    videos = {"static": bundle.static_rgb, "composite": composite_video(bundle), "carry": composite_video(carried_bundle)}
    if model is not None:
        videos["model"] = generate_stage(bundle, trajectory, clip, model)[0]
        videos["model_carry"] = generate_stage(carried_bundle, trajectory, clip, model)[0]
    return {"clip": path, "task": truth.task, "object_px": int(object_px.sum()),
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
              "rule": {"contact_m": CONTACT_M, "contact_px": CONTACT_PX, "colour_tol": COLOUR_TOL,
                       "max_region": MAX_REGION, "release_frames": RELEASE_FRAMES,
                       "lift_m": LIFT_M, "place_m": PLACE_M},
              "summary": summary, "per_clip": rows}
    out = Path(args.output)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(out)


if __name__ == "__main__":
    main()
