"""Peak memory of `h2r convert --no-generate` on long clips, and windowed retargeting against the whole-clip solve.

The long clips are the shipped example (`examples/hand_clip.npz`, 81 frames of a simulated hand at 240x416, 16 fps)
played forwards and backwards until long enough (no jump at the turns), at its size or resized; each is
converted in a fresh process under ``/usr/bin/time -v`` (max RSS, wall time) and its wrist error is read from the
report. ``--seam`` also retargets a 600-frame clip whole and in windows and compares them.

    python benchmarks/long_clip_memory.py [--cases 5000x240x416 18000x60x80] [--seam]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from h2r.formats.hand_clip import depth_to_mm, load_hand_clip  # noqa: E402
from h2r.images import resize_frames  # noqa: E402
from h2r.io import NpzWriter, save_json  # noqa: E402
from render import Camera  # noqa: E402

EXAMPLE = ROOT / "examples" / "hand_clip.npz"
RESULTS = ROOT / "benchmarks" / "results" / "long_clip_memory.json"
CHUNK = 256


def ping_pong(num_frames: int, length: int) -> np.ndarray:
    """Frame indices 0, 1, ..., length-1, length-2, ..., 1, 0, 1, ... of a clip looped without jumps."""
    return np.resize(np.r_[np.arange(length), np.arange(length - 2, 0, -1)], num_frames)


def make_long_clip(path: Path, num_frames: int, size: tuple[int, int]) -> None:
    """Write the example played back and forth for ``num_frames`` at ``size`` (H, W), a chunk at a time."""
    clip = load_hand_clip(EXAMPLE)
    index = ping_pong(num_frames, clip.num_frames)
    H, W = size
    rgb = resize_frames(clip.rgb, H, W)
    depth_mm = depth_to_mm(resize_frames(clip.depth, H, W, mode="nearest"))
    mask = resize_frames(clip.hand_mask.astype(np.uint8), H, W, mode="nearest").astype(bool)
    with NpzWriter(path) as npz:
        npz.add("keypoints", clip.keypoints[index])
        npz.add("fps", np.float64(clip.fps))
        npz.add("K", Camera(clip.K, *clip.image_size).resized(H, W).K)
        npz.add("image_size", np.array([H, W]))
        npz.add("side", np.array(clip.side))
        npz.add("T_world_cam", clip.T_world_cam[index])
        npz.add("text", np.array(clip.text))
        for name, frames in (("rgb", rgb), ("depth_mm", depth_mm), ("hand_mask", mask)):
            npz.begin(name, (num_frames, H, W) + frames.shape[3:], frames.dtype)
            for start in range(0, num_frames, CHUNK):
                npz.append(frames[index[start:start + CHUNK]])


def measure_convert(clip: Path, out: Path) -> dict:
    """Convert ``clip`` with ``--no-generate`` in a fresh process under ``/usr/bin/time -v``."""
    command = ["/usr/bin/time", "-v", "nice", "-n", "5", str(ROOT / ".venv" / "bin" / "h2r"), "convert", str(clip),
               "-o", str(out), "--no-generate", "--overwrite", "--json"]
    start = time.perf_counter()
    run = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"})
    wall_s = time.perf_counter() - start
    if run.returncode != 0:
        raise SystemExit(f"convert failed ({run.returncode}): {run.stderr[-2000:]}")
    peak_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", run.stderr).group(1))
    report = json.loads(run.stdout)
    r = report["retarget"]
    return {"peak_rss_mb": round(peak_kb / 1024, 1), "wall_s": round(wall_s, 1), "timings_s": report["timings_s"],
            "wrist_pos_err_mm_mean": r["wrist_pos_err_mm"]["mean"], "fingertip_err_mm_mean": r["fingertip_err_mm"]["mean"],
            "ipopt": r["ipopt"], "warnings": report["warnings"]}


def seam_comparison(num_frames: int = 600, robot: str = "panda_inspire") -> dict:
    """Retarget the example looped to ``num_frames`` whole and in the default windows; how far apart they are."""
    from h2r.robots import load_robot
    from h2r.stages.retargeting import default_config, keypoints_in_first_camera, retarget_clip, retargeter_for
    from retarget.hand_frame import palm_poses
    from retarget.targets import hand_targets
    from retarget.trajectory import _second_difference, windows

    example = load_hand_clip(EXAMPLE)
    index = ping_pong(num_frames, example.num_frames)
    clip = dataclasses.replace(example, keypoints=example.keypoints[index], rgb=None, depth=None, hand_mask=None,
                               T_world_cam=example.T_world_cam[index])
    config = default_config(load_robot(robot))
    start = time.perf_counter()
    whole, whole_result = retarget_clip(clip, robot, config=dataclasses.replace(
        config, window_frames=num_frames, window_overlap=0))
    whole_s = time.perf_counter() - start
    windowed, windowed_result = retarget_clip(clip, robot, config=config, T_cam_base=whole.T_cam_base)
    windowed_s = time.perf_counter() - start - whole_s
    seams = [s + f for s, _, f in windows(num_frames, config.window_frames, config.window_overlap)[1:]]
    acc_whole, acc_windowed = (np.abs(np.diff(t.q, 2, axis=0)) for t in (whole, windowed))
    around = np.concatenate([np.arange(s - 2, s + 1) for s in seams])
    retargeter = retargeter_for(robot)
    keypoints = keypoints_in_first_camera(clip)
    T_cam_palm, valid = palm_poses(keypoints, clip.side)
    targets = hand_targets(keypoints, T_cam_palm, valid, whole.T_cam_base, retargeter.spec, retargeter.config,
                           retargeter.config.hand_scale or retargeter.spec.hand_scale)
    params, D = retargeter.objective.params(targets), _second_difference(num_frames)
    cost = [retargeter.trajectory._objective(t.q, params, D)[0] for t in (whole, windowed)]
    return {"frames": num_frames, "robot": robot, "window_frames": config.window_frames,
            "window_overlap": config.window_overlap, "seams": seams,
            "max_abs_q_diff_rad": float(np.abs(windowed.q - whole.q).max()),
            "mean_abs_q_diff_rad": float(np.abs(windowed.q - whole.q).mean()),
            "seam_accel_windowed_rad_per_frame2": float(acc_windowed[around].max()),
            "seam_accel_whole_same_frames": float(acc_whole[around].max()),
            "max_accel_whole_anywhere": float(acc_whole.max()),
            "objective_whole": cost[0], "objective_windowed": cost[1],
            "wrist_err_mm_whole": whole_result.report["wrist_pos_err_mm"]["mean"],
            "wrist_err_mm_windowed": windowed_result.report["wrist_pos_err_mm"]["mean"],
            "ipopt_whole": whole_result.report["ipopt"], "ipopt_windowed": windowed_result.report["ipopt"],
            "time_s_whole": round(whole_s, 1), "time_s_windowed": round(windowed_s, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["5000x240x416", "18000x60x80"], help="FRAMESxHxW")
    parser.add_argument("--seam", action="store_true", help="also compare windowed and whole-clip retargeting")
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = parser.parse_args()
    results = json.loads(args.output.read_text()) if args.output.is_file() else {}
    results.setdefault("cases", {})
    with tempfile.TemporaryDirectory(prefix="h2r-long-") as work:
        results["short_clip"] = {"clip": "examples/hand_clip.npz (81 frames, 240x416)",
                                 **measure_convert(EXAMPLE, Path(work) / "short")}
        print(f"short clip: {results['short_clip']['peak_rss_mb']:.0f} MB, "
              f"wrist {results['short_clip']['wrist_pos_err_mm_mean']:.4f} mm", flush=True)
        for case in args.cases:
            frames, H, W = map(int, case.split("x"))
            clip = Path(work) / f"clip_{case}.npz"
            make_long_clip(clip, frames, (H, W))
            result = {"frames": frames, "size": [H, W], "clip_mb": round(clip.stat().st_size / 2**20, 1),
                      **measure_convert(clip, Path(work) / f"out_{case}")}
            clip.unlink()
            results["cases"][case] = result
            print(f"{case}: peak {result['peak_rss_mb']:.0f} MB, {result['wall_s']:.0f} s, wrist "
                  f"{result['wrist_pos_err_mm_mean']:.4f} mm, ipopt {result['ipopt']}", flush=True)
            save_json(args.output, results)
    if args.seam:
        results["seam"] = seam_comparison()
        print(json.dumps(results["seam"], indent=1))
    results["machine"] = f"{os.cpu_count()} CPU cores (shared), {sys.platform}"
    save_json(args.output, results)


if __name__ == "__main__":
    main()
