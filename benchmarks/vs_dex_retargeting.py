"""h2r's per-frame retargeter (Panda arm + Allegro hand together) vs dex-retargeting (Allegro hand alone).

Both get the same hand-only targets: wrist → fingertip vectors of the same noisy human-like clip
(81 frames at 16 fps, made from a smooth Panda + Allegro motion, 5 mm keypoint noise, Allegro scale
1.6), expressed in the Allegro palm frame. dex-retargeting runs its ``VectorOptimizer`` (nlopt SLSQP)
warm-started from the previous frame on the Allegro URDF of example-robot-data; h2r runs its
per-frame step on ``panda_allegro``, tracking the wrist pose with the arm at the same time. Printed:
median CPU time per frame and the mean fingertip residual (robot tip minus target, palm frame), with
the ratios h2r / dex. dex-retargeting lives in its own environment (it imports torch), which sees this
repository's venv (torch, pin) and source through a .pth file:

    python3 -m venv benchmarks/.venv-dex
    echo "$PWD/.venv/lib/python3.11/site-packages" > benchmarks/.venv-dex/lib/python3.11/site-packages/main.pth
    echo "import cmeel_pth" >> benchmarks/.venv-dex/lib/python3.11/site-packages/main.pth
    echo "$PWD" >> benchmarks/.venv-dex/lib/python3.11/site-packages/main.pth
    benchmarks/.venv-dex/bin/pip install dex-retargeting
    OMP_NUM_THREADS=1 benchmarks/.venv-dex/bin/python benchmarks/vs_dex_retargeting.py
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import torch  # noqa: E402
from dex_retargeting.optimizer import VectorOptimizer  # noqa: E402
from dex_retargeting.robot_wrapper import RobotWrapper  # noqa: E402

from h2r.robots import load_robot  # noqa: E402
from h2r.robots.erd import erd_path  # noqa: E402
from h2r.stages.retargeting import default_config, retarget_spec  # noqa: E402
from retarget.hand_frame import palm_poses  # noqa: E402
from retarget.placement import pose_from_xyz_rpy  # noqa: E402
from retarget.retargeter import Retargeter  # noqa: E402
from retarget.synthetic import keypoints_from_robot, smooth_joint_motion  # noqa: E402
from retarget.targets import hand_targets  # noqa: E402

torch.set_num_threads(1)
SPEED_FRACTION = 0.4  # of the velocity limits
FPS, FRAMES, NOISE_M, SEEDS = 16.0, 81, 0.005, (0, 1, 2)
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])
ALLEGRO_URDF = "allegro_hand_description/urdf/allegro_right_hand.urdf"
RESULTS = Path(__file__).parent / "results" / "vs_dex_retargeting.json"


def tips_in_root(model: pin.Model, q: np.ndarray, root: str, tips: tuple[str, ...]) -> np.ndarray:
    """(F, 3) fingertip positions in the ``root`` frame."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    T_root = data.oMf[model.getFrameId(root)]
    return np.array([T_root.actInv(data.oMf[model.getFrameId(f)]).translation for f in tips])


def main() -> None:
    robot = load_robot("panda_allegro")
    spec = retarget_spec(robot)
    ours = Retargeter(robot.model, spec, default_config(robot))
    hand = robot.hand_joints
    tips = spec.fingertip_frames
    nf = len(tips)
    T_root_palm = np.linalg.inv(robot.frame_pose(np.zeros(robot.nq), "palm_link")) @ robot.frame_pose(
        np.zeros(robot.nq), robot.ee_frame)
    dex_robot = RobotWrapper(str(erd_path(ALLEGRO_URDF)))
    dex = VectorOptimizer(dex_robot, list(dex_robot.dof_joint_names), ["palm_link"] * nf, list(tips),
                          np.array([[0] * nf, list(range(nf))]), scaling=1.0)
    dex_index = [dex_robot.dof_joint_names.index(n) for n in hand]  # h2r hand order -> dex order
    rows = []
    for seed in SEEDS:
        q_true = smooth_joint_motion(spec, FRAMES, FPS, seed, SPEED_FRACTION)
        keypoints = keypoints_from_robot(ours.kin, spec, q_true, T_CAM_BASE, "right", scale=spec.hand_scale)
        keypoints += np.random.default_rng(100 + seed).normal(0, NOISE_M, keypoints.shape)
        T_cam_palm, valid = palm_poses(keypoints, "right")
        targets = hand_targets(keypoints, T_cam_palm, valid, T_CAM_BASE, spec, ours.config, spec.hand_scale)
        # Targets in the Allegro root frame: the same scaled vectors, moved to dex's origin link.
        target_root = targets.vectors_palm[:, :nf] @ T_root_palm[:3, :3].T + T_root_palm[:3, 3]  # (T, F, 3)
        params = ours.objective.params(targets)
        q = q_true[0].copy()
        last_dex = q_true[0, len(spec.arm_joints):][np.argsort(dex_index)]
        ours_s, dex_s, ours_err, dex_err = [], [], [], []
        for t in range(1, FRAMES):
            start = time.process_time()
            q = ours.per_frame.step(q, params[:, t], spec.v_max / FPS, ours.config.previous,
                                    ours.config.max_iterations, ours.config.tolerance)
            ours_s.append(time.process_time() - start)
            start = time.process_time()
            last_dex = dex.retarget(target_root[t].astype(np.float32), fixed_qpos=np.array([]), last_qpos=last_dex)
            dex_s.append(time.process_time() - start)
            ours_tips = tips_in_root(robot.model, q, "palm_link", tips)
            dex_tips = tips_in_root(dex_robot.model, last_dex, "palm_link", tips)
            ours_err.append(np.linalg.norm(ours_tips - target_root[t], axis=1).mean())
            dex_err.append(np.linalg.norm(dex_tips - target_root[t], axis=1).mean())
        rows.append({"seed": seed, "h2r_ms": 1e3 * float(np.median(ours_s)), "dex_ms": 1e3 * float(np.median(dex_s)),
                     "h2r_fingertip_mm": 1e3 * float(np.mean(ours_err)),
                     "dex_fingertip_mm": 1e3 * float(np.mean(dex_err))})
    summary = {key: float(np.mean([r[key] for r in rows])) for key in rows[0] if key != "seed"}
    summary.update(speed_ratio_h2r_over_dex=summary["h2r_ms"] / summary["dex_ms"],
                   residual_ratio_h2r_over_dex=summary["h2r_fingertip_mm"] / summary["dex_fingertip_mm"],
                   h2r_solves="Panda arm (wrist pose) + Allegro hand", dex_solves="Allegro hand only",
                   frames=FRAMES, noise_m=NOISE_M, rows=rows)
    print(f"{'':28s} {'h2r (arm+hand)':>15s} {'dex (hand)':>12s} {'h2r/dex':>8s}")
    print(f"{'per-frame CPU ms (median)':28s} {summary['h2r_ms']:15.3f} {summary['dex_ms']:12.3f} "
          f"{summary['speed_ratio_h2r_over_dex']:8.2f}")
    print(f"{'fingertip residual mm':28s} {summary['h2r_fingertip_mm']:15.2f} {summary['dex_fingertip_mm']:12.2f} "
          f"{summary['residual_ratio_h2r_over_dex']:8.2f}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(summary, indent=2) + "\n")


if __name__ == "__main__":
    main()
