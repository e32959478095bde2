"""Speed of ``Robot.link_poses`` (batched numpy FK) against a Pinocchio loop, for an 81-frame clip.

The Pinocchio loop is ``forwardKinematics`` + ``updateGeometryPlacements`` per frame, collecting the
4x4 poses. Writes ``benchmarks/results/robot_link_poses.json``.

    python benchmarks/robot_link_poses.py [--frames 81] [--repeats 20]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from h2r.io import save_json  # noqa: E402
from h2r.robots import load_robot, robot_names  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "robot_link_poses.json"


def pinocchio_loop(robot, q: np.ndarray) -> np.ndarray:
    data, gdata = robot.model.createData(), robot.visual_model.createData()
    out = []
    for q_t in q:
        pin.forwardKinematics(robot.model, data, q_t)
        pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
        out.append([m.homogeneous for m in gdata.oMg])
    return np.array(out)


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=81)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    rows = []
    print(f"{'robot':20s} {'geoms':>5s} {'link_poses ms':>14s} {'pinocchio ms':>13s} {'speed-up':>8s} "
          f"{'max |diff|':>10s}")
    for name in robot_names():
        robot = load_robot(name)
        q = np.random.default_rng(0).uniform(robot.q_lower, robot.q_upper, (args.frames, robot.nq))
        batched, reference = robot.link_poses(q), pinocchio_loop(robot, q)
        t_batched = best_of(lambda: robot.link_poses(q), args.repeats)
        t_loop = best_of(lambda: pinocchio_loop(robot, q), args.repeats)
        row = {"robot": name, "frames": args.frames, "geometries": batched.shape[1], "link_poses_ms": t_batched * 1e3,
               "pinocchio_loop_ms": t_loop * 1e3, "speedup": t_loop / t_batched,
               "max_abs_diff": float(np.abs(batched - reference).max())}
        rows.append(row)
        print(f"{name:20s} {row['geometries']:5d} {row['link_poses_ms']:14.2f} {row['pinocchio_loop_ms']:13.2f} "
              f"{row['speedup']:7.1f}x {row['max_abs_diff']:10.1e}")
    save_json(RESULTS, {"frames": args.frames, "repeats": args.repeats, "results": rows})
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
