"""The retarget library on h2r's registered robots (``h2r.stages.retargeting.retarget_spec``): kinematics against
Pinocchio, the round trip, and left/right mirror symmetry (the library's own checks: ``tests/retarget``)."""

from __future__ import annotations

import numpy as np
import pytest
from retarget_checks import (
    FPS,
    T_CAM_BASE,
    assert_fk_matches_pinocchio,
    assert_jacobian_matches,
    check_round_trip,
    random_configurations,
)

from h2r.robots import load_robot, robot_names
from h2r.stages.retargeting import retarget_spec
from retarget.hand_frame import FLIP_Y, MIRROR, mirror_keypoints
from retarget.retargeter import Retargeter
from retarget.synthetic import keypoints_from_robot, smooth_joint_motion


def test_kinematics_of_every_registered_robot():
    for name in robot_names():
        robot = load_robot(name)
        assert_fk_matches_pinocchio(robot.model, random_configurations, n=100)
        for frame in (robot.ee_frame, robot.fingertip_frames[0]):
            assert_jacobian_matches(robot.model, frame, random_configurations)


@pytest.mark.parametrize("name", robot_names())
def test_round_trip_every_registered_robot(name):
    robot = load_robot(name)
    check_round_trip(robot.model, retarget_spec(robot), smooth_joint_motion, "trajectory", seed=1)


def test_mirrored_clip_gives_mirrored_wrist_motion():
    right, left = load_robot("panda_inspire"), load_robot("panda_inspire_left")
    rt_right, rt_left = Retargeter(right.model, retarget_spec(right)), Retargeter(left.model, retarget_spec(left))
    q = smooth_joint_motion(rt_right.spec, 12, FPS, 4)
    clip = keypoints_from_robot(rt_right.kin, rt_right.spec, q, T_CAM_BASE, "right", scale=1.15)
    T_cam_base_left = T_CAM_BASE.copy()  # the right base mirrored across the camera's y-z plane
    T_cam_base_left[:3, :3] = MIRROR @ T_CAM_BASE[:3, :3] @ FLIP_Y
    T_cam_base_left[:3, 3] = MIRROR @ T_CAM_BASE[:3, 3]
    wrists = {}
    for side, rt, keypoints, T_cam_base in (("right", rt_right, clip, T_CAM_BASE),
                                            ("left", rt_left, mirror_keypoints(clip), T_cam_base_left)):
        result = rt.retarget(keypoints, FPS, side, T_cam_base=T_cam_base)
        robot = right if side == "right" else left
        wrists[side] = np.array([result.T_cam_base @ robot.frame_pose(q, robot.ee_frame) for q in result.q])
    assert np.abs(wrists["left"][:, :3, 3] - wrists["right"][:, :3, 3] @ MIRROR).max() < 2e-3
    R_mirrored = MIRROR @ wrists["right"][:, :3, :3] @ FLIP_Y
    assert np.abs(wrists["left"][:, :3, :3] - R_mirrored).max() < 2e-2
