"""Glue between the robot registry and the ``retarget`` library: specs, per-robot configs, clips.

A clip is retargeted in its first frame's camera: ``T_cam_base`` is the base in that camera, and with
a moving camera (``clip.T_world_cam``) the base stays fixed in the world
(``h2r.robot_streams.camera_poses_of_base`` gives it per frame).

Per-robot weight defaults live in :data:`CONFIG_OVERRIDES` (keyed by the robot's hand name).
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np

from h2r.formats.hand_clip import HandClip, check_hand_geometry
from h2r.formats.trajectory import Trajectory
from h2r.robots import Robot, load_robot
from retarget.errors import RetargetError
from retarget.placement import UP_CAM, table_plane
from retarget.retargeter import Retargeter, RetargetResult
from retarget.spec import RetargetConfig, RetargetSpec

CONFIG_OVERRIDES: dict[str, dict] = {
    # A parallel gripper has two "fingertips" and no intermediates: its pinch is its whole motion.
    "panda_hand": {"wrist_rotation": 3e2, "pinch": 1e4},
}


def retarget_spec(robot: Robot) -> RetargetSpec:
    """The ``retarget`` library's view of a registered robot."""
    return RetargetSpec(
        ee_frame=robot.ee_frame, joint_names=robot.joint_names, arm_joints=robot.arm_joints,
        hand_joints=robot.hand_joints, q_lower=robot.q_lower, q_upper=robot.q_upper, v_max=robot.v_max,
        fingertip_frames=robot.fingertip_frames, fingertip_keypoints=robot.fingertip_keypoints,
        intermediate_frames=robot.intermediate_frames, intermediate_keypoints=robot.intermediate_keypoints,
        hand_scale=robot.hand_scale, side=robot.side)


def default_config(robot: Robot, **overrides) -> RetargetConfig:
    """The retargeting weights for ``robot``: library defaults, this robot's overrides, then ``overrides``."""
    return dataclasses.replace(RetargetConfig(), **{**CONFIG_OVERRIDES.get(robot.hand, {}), **overrides})


@lru_cache(maxsize=8)
def _cached_retargeter(robot_name: str, config: RetargetConfig) -> Retargeter:
    robot = load_robot(robot_name)
    return Retargeter(robot.model, retarget_spec(robot), config)


def retargeter_for(robot_name: str, config: RetargetConfig | None = None) -> Retargeter:
    """A (cached) retargeter for a registered robot or robot YAML file, with its default config."""
    return _cached_retargeter(robot_name, config or default_config(load_robot(robot_name)))


def keypoints_in_first_camera(clip: HandClip) -> np.ndarray:
    """Keypoints ``(T, 21, 3)`` in the first frame's camera, where a moving camera's robot base stays put."""
    T_c0_ct = np.linalg.inv(clip.T_world_cam[0]) @ clip.T_world_cam  # (T, 4, 4)
    return np.einsum("tij,tkj->tki", T_c0_ct[:, :3, :3], clip.keypoints) + T_c0_ct[:, None, :3, 3]


def clip_table(clip: HandClip) -> tuple[np.ndarray, float | None, str]:
    """``(up_cam, table_height_m, how)``: the table plane of the first depth frame, if the clip has depth."""
    if clip.depth is None:
        return UP_CAM, None, "automatic (up = camera -y)"
    mask = None if clip.hand_mask is None else ~clip.hand_mask[0]
    try:
        up, height = table_plane(clip.depth[0], clip.K, mask)
    except RetargetError:
        return UP_CAM, None, "automatic (up = camera -y; no table plane in the depth)"
    return up, height, "automatic (on the table plane found in the depth)"


def retarget_clip(clip: HandClip, robot_name: str, mode: str = "trajectory", T_cam_base: np.ndarray | None = None,
                  config: RetargetConfig | None = None) -> tuple[Trajectory, RetargetResult]:
    """Retarget a hand clip onto a registered robot (or a robot YAML file); a degenerate hand is refused first."""
    check_hand_geometry(clip)
    robot = load_robot(robot_name)
    retargeter = retargeter_for(robot_name, config)
    up_cam, table_height_m, placement = clip_table(clip)
    result = retargeter.retarget(keypoints_in_first_camera(clip), clip.fps, clip.side, T_cam_base=T_cam_base,
                                 mode=mode, up_cam=up_cam, table_height_m=table_height_m)
    trajectory = Trajectory(q=result.q, joint_names=robot.joint_names, fps=clip.fps, robot=robot_name,
                            T_cam_base=result.T_cam_base)
    report = {"robot": robot_name, "clip_side": clip.side,
              "placement": "given" if T_cam_base is not None else placement, **result.report}
    return trajectory, dataclasses.replace(result, report=report)
