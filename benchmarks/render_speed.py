"""Robot-stream rendering speed: ours (one-pass EGL rasteriser) vs MuJoCo's renderer, side by side.

An 81-frame synthetic trajectory of a robot (default ``panda_inspire``) at 480x832. Ours renders all
streams (RGB, depth, end-effector depth, segmentation) per frame in one pass; the baseline is
``mujoco.Renderer`` at default settings with separate RGB, depth and segmentation passes. Runs
alternate, so both see the same load on a shared machine; best and median wall-clock fps of the
repeats are reported, and CPU time per frame (all threads of this process, llvmpipe's included), which
a busy machine disturbs less. Writes ``benchmarks/results/render_speed.json`` (another robot:
``render_speed_<robot>.json``).

A two-arm robot (``--robot bimanual_panda_inspire``) stands its arms 0.7 m apart, facing the same way, each sweeping
its own joints; ours renders both in one pass, MuJoCo one model holding both.

    python benchmarks/render_speed.py [--robot panda_inspire] [--frames 81] [--size 480x832] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from h2r.cli._common import parse_size
from h2r.robots import load_robot
from h2r.robots.bimanual import is_bimanual, load_bimanual
from h2r.stages.robot_rendering import render_arms_streams, robot_parts
from render import Camera, look_at

RESULTS = Path(__file__).parent / "results"
DEFAULT_ROBOT = "panda_inspire"
ARM_SEPARATION_M = 0.7  # a two-arm robot's bases apart, along world y


def synthetic_q(robot, frames: int) -> np.ndarray:
    """A smooth trajectory sweeping every joint within its limits."""
    t = np.linspace(0.0, 2 * np.pi, frames)[:, None]
    mid, half = (robot.q_lower + robot.q_upper) / 2, (robot.q_upper - robot.q_lower) / 2
    return mid + 0.6 * half * np.sin(t + np.arange(robot.nq)[None])


def _quat(R: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).reshape(-1))
    return quat


class MujocoBaseline:
    """``mujoco.Renderer`` with a camera at ``T_world_cam``: RGB, depth and segmentation passes per frame, for
    arms ``(robot, T_world_base)`` in one model."""

    def __init__(self, arms: list, T_base_cam: np.ndarray, camera: Camera) -> None:
        spec = mujoco.MjSpec()
        for k, (robot, T_world_base) in enumerate(arms):
            frame = spec.worldbody.add_frame(pos=T_world_base[:3, 3], quat=_quat(T_world_base[:3, :3]))
            arm_spec = robot.mujoco_spec(collisions=False)
            spec.option.integrator = arm_spec.option.integrator  # the same option both sides: no attach conflict
            spec.attach(arm_spec, prefix=f"arm{k}/", frame=frame)
        spec.visual.global_.offwidth, spec.visual.global_.offheight = camera.width, camera.height
        R_mj = T_base_cam[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # OpenCV (z forward, y down) → MuJoCo (−z, y up)
        fovy = np.degrees(2 * np.arctan(camera.height / (2 * camera.K[1, 1])))
        spec.worldbody.add_camera(name="bench", pos=T_base_cam[:3, 3], quat=_quat(R_mj), fovy=fovy)
        self.robots, self.model = [robot for robot, _ in arms], spec.compile()
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, camera.height, camera.width)
        self.addresses = [self.model.joint(f"arm{k}/{name}").qposadr[0] for k, robot in enumerate(self.robots)
                          for name in robot.full_joint_names]

    def render(self, qs: list[np.ndarray]) -> None:
        """One frame per row of each arm's ``q (T, nq)``."""
        expanded = np.concatenate([robot.expand(q) for robot, q in zip(self.robots, qs)], axis=1)
        for q_t in expanded:  # every joint, mimic ones included
            self.data.qpos[self.addresses] = q_t
            mujoco.mj_kinematics(self.model, self.data)
            for mode in ("rgb", "depth", "seg"):
                if mode == "depth":
                    self.renderer.enable_depth_rendering()
                elif mode == "seg":
                    self.renderer.enable_segmentation_rendering()
                self.renderer.update_scene(self.data, camera="bench")
                self.renderer.render()
                self.renderer.disable_depth_rendering()
                self.renderer.disable_segmentation_rendering()

    def close(self) -> None:
        self.renderer.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="a one-arm or a two-arm robot")
    parser.add_argument("--frames", type=int, default=81)
    parser.add_argument("--size", type=parse_size, default=(480, 832), metavar="HxW")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--output", type=Path, help="results .json (default: benchmarks/results/render_speed.json, "
                                                    "render_speed_<robot>.json for another robot)")
    args = parser.parse_args()
    H, W = args.size
    camera = Camera(np.array([[0.72 * W, 0, (W - 1) / 2], [0, 0.72 * W, (H - 1) / 2], [0, 0, 1]]), H, W)
    if is_bimanual(args.robot):  # the world: midway between the bases; the camera further back to see both
        robots = list(load_bimanual(args.robot).arms.values())
        bases = [np.eye(4), np.eye(4)]
        bases[0][1, 3], bases[1][1, 3] = -ARM_SEPARATION_M / 2, ARM_SEPARATION_M / 2  # right arm on the right
        T_world_cam = look_at(np.array([1.9, 0.0, 1.1]), np.array([0.35, 0.0, 0.35]), np.array([0.0, 0.0, 1.0]))
    else:
        robots, bases = [load_robot(args.robot)], [np.eye(4)]
        T_world_cam = look_at(np.array([1.5, 0.6, 0.9]), np.array([0.35, 0.0, 0.4]), np.array([0.0, 0.0, 1.0]))
    qs = [synthetic_q(robot, args.frames) for robot in robots]
    arms = [(robot, q, np.linalg.inv(T_world_cam) @ T_world_base) for robot, q, T_world_base in zip(robots, qs, bases)]
    parts = [part for robot in robots for part in robot_parts(robot)]  # simplified once, cached on disk
    baseline = MujocoBaseline(list(zip(robots, bases)), T_world_cam, camera)
    coverage = render_arms_streams(arms, camera).mask.mean()  # warm-up (uploads)
    baseline.render([q[:2] for q in qs])
    times: dict[str, list[float]] = {"ours": [], "mujoco": []}
    cpu: dict[str, list[float]] = {"ours": [], "mujoco": []}
    for _ in range(args.repeats):
        for name, fn in (("ours", lambda: render_arms_streams(arms, camera)),
                         ("mujoco", lambda: baseline.render(qs))):
            start, start_cpu = time.perf_counter(), time.process_time()
            fn()
            times[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
    baseline.close()
    fps = {name: {"best": args.frames / min(v), "median": args.frames / statistics.median(v)}
           for name, v in times.items()}
    cpu_ms = {name: 1000 * min(v) / args.frames for name, v in cpu.items()}
    ratio = {k: fps["ours"][k] / fps["mujoco"][k] for k in ("best", "median")}
    ratio["cpu"] = cpu_ms["mujoco"] / cpu_ms["ours"]
    print(f"{args.robot}, {args.frames} frames at {H}x{W}, {args.repeats} alternating repeats, "
          f"robot covers {100 * coverage:.1f}% of pixels, {sum(p.num_faces for p in parts)} triangles (simplified)")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(f"{'renderer':<34} {'best fps':>9} {'median fps':>11} {'wall ms/frame':>14} {'CPU ms/frame':>13}")
    for name, label in (("ours", "ours: one pass, 4 streams"), ("mujoco", "MuJoCo: rgb + depth + seg passes")):
        print(f"{label:<34} {fps[name]['best']:>9.1f} {fps[name]['median']:>11.1f} "
              f"{1000 / fps[name]['best']:>14.1f} {cpu_ms[name]:>13.1f}")
    print(f"{'ratio ours / MuJoCo':<34} {ratio['best']:>8.1f}x {ratio['median']:>10.1f}x {'':>14} {ratio['cpu']:>12.1f}x")
    name = "render_speed.json" if args.robot == DEFAULT_ROBOT else f"render_speed_{Path(args.robot).stem}.json"
    output = args.output or RESULTS / name
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps({
        "robot": args.robot, "frames": args.frames, "size": [H, W], "repeats": args.repeats,
        "cpu_count": os.cpu_count(), "load_average": os.getloadavg(), "triangles": sum(p.num_faces for p in parts),
        "robot_pixel_fraction": float(coverage), "seconds": times, "cpu_seconds": cpu, "fps": fps,
        "cpu_ms_per_frame": cpu_ms, "ratio": ratio}, indent=2) + "\n")


if __name__ == "__main__":
    main()
