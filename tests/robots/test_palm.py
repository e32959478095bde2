"""The palm convention of ee_frame (h2r.robots.spec) on every robot, at q within limits near zero."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from h2r.robots.assembly import MOUNT_JOINT, PALM_FRAME


def home(robot) -> np.ndarray:
    return np.clip(np.zeros(robot.nq), robot.q_lower, robot.q_upper)


def in_palm(robot, q, frame) -> np.ndarray:
    return (np.linalg.inv(robot.frame_pose(q, robot.ee_frame)) @ robot.frame_pose(q, frame))[:3, 3]


def tip(robot, keypoint: int) -> str:
    return robot.fingertip_frames[robot.fingertip_keypoints.index(keypoint)]


def test_ee_frame_origin_is_the_flange_the_hand_is_mounted_on(robot):
    assert robot.ee_frame == PALM_FRAME
    mount = robot.model.frames[robot.frame_id(MOUNT_JOINT)]
    flange = robot.model.frames[mount.parentFrame].name
    assert robot.model.frames[robot.frame_id(flange)].type == pin.BODY and flange not in robot.eef_links
    q = home(robot)
    np.testing.assert_allclose(robot.frame_pose(q, PALM_FRAME)[:3, 3], robot.frame_pose(q, flange)[:3, 3], atol=1e-12)


def test_fingers_point_along_plus_z(robot):
    q = home(robot)
    reach = np.mean([in_palm(robot, q, f) for f in robot.fingertip_frames], axis=0)
    assert reach[2] > 0.05 and np.linalg.norm(reach[:2]) < 0.6 * reach[2]
    if 12 in robot.fingertip_keypoints:
        middle = in_palm(robot, q, tip(robot, 12))
        assert np.degrees(np.arccos(middle[2] / np.linalg.norm(middle))) < 10


def test_thumb_side_is_plus_y_for_right_hands_and_grippers_minus_y_for_left(robot):
    q = home(robot)
    if robot.side is None:  # a gripper: open it, the thumb finger is on +y
        q = robot.q_upper.copy()
    sign = -1.0 if robot.side == "left" else 1.0
    thumb, index = in_palm(robot, q, tip(robot, 4)), in_palm(robot, q, tip(robot, 8))
    assert sign * (thumb[1] - index[1]) > 0.005


def test_flexing_moves_the_index_tip_toward_plus_x(robot):
    if robot.side is None:
        pytest.skip("a parallel gripper does not flex")
    q = home(robot)
    before = in_palm(robot, q, tip(robot, 8))
    moved = False
    for name in robot.hand_joints:
        i = robot.joint_names.index(name)
        q_flex = q.copy()
        q_flex[i] = min(q[i] + 0.5, robot.q_upper[i])
        delta = in_palm(robot, q_flex, tip(robot, 8)) - before
        if np.linalg.norm(delta) > 1e-4 and abs(delta[0]) > abs(delta[1]):  # a flexion joint, not abduction
            assert delta[0] > 0, name
            moved = True
    assert moved
