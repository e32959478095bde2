"""Round trip: keypoints made from a robot's own frames retarget back to that motion (issue 3)."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.placement import pose_from_xyz_rpy
from retarget.retargeter import Retargeter
from retarget.spec import RetargetConfig
from retarget.synthetic import keypoints_from_robot

FPS = 16.0
FRAMES = 12
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])  # base below, in front of the camera


def registered_robot_names() -> list[str]:
    try:
        from h2r.robots import robot_names
    except ImportError:
        return []
    return robot_names()


def check_round_trip(model, spec, smooth_trajectory, mode: str, seed: int = 0) -> None:
    retargeter = Retargeter(model, spec, RetargetConfig(hand_scale=1.0))
    q_true = smooth_trajectory(spec, FRAMES, FPS, seed)
    side = spec.side or "right"
    keypoints = keypoints_from_robot(retargeter.kin, spec, q_true, T_CAM_BASE, side)
    result = retargeter.retarget(keypoints, FPS, side, T_cam_base=T_CAM_BASE, mode=mode)
    report = result.report
    assert report["fingertip_err_mm"]["max"] <= 1.0, report["fingertip_err_mm"]
    assert report["wrist_pos_err_mm"]["max"] <= 1.0, report["wrist_pos_err_mm"]
    assert report["wrist_rot_err_deg"]["max"] <= 0.5, report["wrist_rot_err_deg"]
    assert (result.q >= spec.q_lower).all() and (result.q <= spec.q_upper).all()
    assert report["joint_limit_violations"] == 0 and report["velocity_limit_violations"] == 0
    # Independent check of the report's fingertip numbers with Pinocchio.
    import pinocchio as pin

    data = model.createData()
    tips = [model.getFrameId(f) for f in spec.fingertip_frames]
    for t in range(FRAMES):
        pin.framesForwardKinematics(model, data, result.q[t])
        for f, k in zip(tips, spec.fingertip_keypoints):
            tip_cam = T_CAM_BASE[:3, :3] @ data.oMf[f].translation + T_CAM_BASE[:3, 3]
            assert np.linalg.norm(tip_cam - keypoints[t, k]) < 1e-3


@pytest.mark.parametrize("mode", ["trajectory", "per-frame"])
def test_round_trip_panda_allegro_from_urdfs(mode, panda_allegro_model, smooth_qs):
    check_round_trip(*panda_allegro_model, smooth_qs, mode)


@pytest.mark.parametrize("name", registered_robot_names())
def test_round_trip_every_registered_robot(name, smooth_qs):
    from h2r.robots import load_robot
    from h2r.stages.retargeting import retarget_spec

    robot = load_robot(name)
    check_round_trip(robot.model, retarget_spec(robot), smooth_qs, "trajectory", seed=1)
