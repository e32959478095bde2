"""Retargeting speed and smoothness on panda_inspire (issue 3's performance targets).

An 81-frame, 16 fps clip is made from the robot's own smooth motion (keypoints at the robot's hand
scale) plus 5 mm Gaussian keypoint noise; the base pose is the one that made it. Measured on one core
(wall seconds, and CPU seconds of this single-threaded process, which is what counts on a shared machine):
trajectory mode (per-frame initialisation + IPOPT, solver already built) vs the 0.5 s target; the
per-frame streaming step (median after warm-up) vs the 2 ms target; mean joint jerk, trajectory vs
per-frame (target ratio <= 0.5). Also: first call (solver build included) and automatic placement.

    OMP_NUM_THREADS=1 python benchmarks/retarget_speed.py [--robot panda_inspire] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from h2r.robots import load_robot  # noqa: E402
from h2r.stages.retargeting import default_config, retarget_spec  # noqa: E402
from retarget.hand_frame import palm_poses  # noqa: E402
from retarget.placement import pose_from_xyz_rpy  # noqa: E402
from retarget.report import mean_abs_jerk  # noqa: E402
from retarget.retargeter import Retargeter  # noqa: E402
from retarget.synthetic import keypoints_from_robot, smooth_joint_motion  # noqa: E402
from retarget.targets import hand_targets  # noqa: E402

SPEED_FRACTION = 0.4  # of the velocity limits
FPS, FRAMES, NOISE_M = 16.0, 81, 0.005
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])
RESULTS = Path(__file__).parent / "results" / "retarget_speed.json"


def per_frame_step_times(retargeter: Retargeter, keypoints: np.ndarray, q_start: np.ndarray) -> np.ndarray:
    """Seconds of each streaming step (frames 1..T-1), warm-started from the previous frame."""
    spec, cfg = retargeter.spec, retargeter.config
    T_cam_palm, valid = palm_poses(keypoints, spec.side)
    targets = hand_targets(keypoints, T_cam_palm, valid, T_CAM_BASE, spec, cfg, spec.hand_scale)
    params = retargeter.objective.params(targets)
    q, times = q_start, []
    for t in range(1, len(keypoints)):
        start = time.process_time()
        q = retargeter.per_frame.step(q, params[:, t], spec.v_max / FPS, cfg.previous, cfg.max_iterations,
                                      cfg.tolerance)
        times.append(time.process_time() - start)
    return np.array(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="panda_inspire")
    parser.add_argument("--repeats", type=int, default=3, help="clips (seeds) to average over")
    args = parser.parse_args()
    robot = load_robot(args.robot)
    start = time.perf_counter()
    retargeter = Retargeter(robot.model, retarget_spec(robot), default_config(robot))
    build_s = time.perf_counter() - start
    rows = []
    for seed in range(args.repeats):
        q_true = smooth_joint_motion(retargeter.spec, FRAMES, FPS, seed, SPEED_FRACTION)
        clean = keypoints_from_robot(retargeter.kin, retargeter.spec, q_true, T_CAM_BASE, robot.side or "right",
                                     scale=robot.hand_scale)
        noisy = clean + np.random.default_rng(100 + seed).normal(0, NOISE_M, clean.shape)
        row = {"seed": seed}
        for mode in ("trajectory", "per-frame"):
            start, cpu_start = time.perf_counter(), time.process_time()
            result = retargeter.retarget(noisy, FPS, robot.side or "right", T_cam_base=T_CAM_BASE, mode=mode)
            elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu_start
            row[mode] = {"seconds": elapsed, "cpu_seconds": cpu, "jerk": mean_abs_jerk(result.q, FPS),
                         "wrist_pos_err_mm": result.report["wrist_pos_err_mm"]["mean"],
                         "fingertip_err_mm": result.report["fingertip_err_mm"]["mean"],
                         "ipopt": result.report["ipopt"]}
        steps = per_frame_step_times(retargeter, noisy, result.q[0])
        row["per_frame_step_ms"] = {"median": 1e3 * float(np.median(steps)),
                                    "p95": 1e3 * float(np.percentile(steps, 95))}
        row["auto_placement_s"] = _timed(lambda: retargeter.retarget(noisy, FPS, robot.side or "right",
                                                                     mode="per-frame"))
        rows.append(row)
    warm = rows[1:] or rows  # the first call builds the IPOPT solver
    traj_s = float(np.mean([r["trajectory"]["cpu_seconds"] for r in warm]))
    traj_wall_s = float(np.mean([r["trajectory"]["seconds"] for r in warm]))
    summary = {
        "robot": args.robot, "frames": FRAMES, "fps": FPS, "noise_m": NOISE_M, "threads": os.environ["OMP_NUM_THREADS"],
        "retargeter_build_s": build_s,
        "trajectory_first_call_s": rows[0]["trajectory"]["seconds"],
        "trajectory_cpu_s": traj_s, "trajectory_wall_s": traj_wall_s, "trajectory_target_s": 0.5,
        "load_average_1min": os.getloadavg()[0],
        "per_frame_step_cpu_median_ms": float(np.median([r["per_frame_step_ms"]["median"] for r in rows])),
        "per_frame_target_ms": 2.0,
        "jerk_ratio_trajectory_over_per_frame": float(np.mean([r["trajectory"]["jerk"] / r["per-frame"]["jerk"]
                                                               for r in rows])),
        "jerk_ratio_target": 0.5,
        "rows": rows,
    }
    print(f"{'measure':40s} {'value':>10s} {'target':>10s} {'ratio':>8s}")
    for name, value, target in (("trajectory mode, 81 frames (CPU s)", traj_s, 0.5),
                                ("per-frame step, median (CPU ms)", summary["per_frame_step_cpu_median_ms"], 2.0),
                                ("jerk trajectory / per-frame", summary["jerk_ratio_trajectory_over_per_frame"], 0.5)):
        print(f"{name:40s} {value:10.3f} {target:10.3f} {value / target:8.2f}")
    print(f"trajectory mode wall time {traj_wall_s:.2f} s at load average {os.getloadavg()[0]:.1f}; "
          f"first call incl. IPOPT build: {summary['trajectory_first_call_s']:.2f} s wall; "
          f"auto placement + per-frame: {np.mean([r['auto_placement_s'] for r in rows]):.2f} s wall")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(summary, indent=2) + "\n")


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
