"""World-model inputs from rendered streams: the ONE construction used for training clips and inference.

Robot streams are rendered at the model's size (not resized), the static RGB is area-resized, scene
depth is nearest-resized, both depths go through ``render.depth.encode_depth``, and the per-frame
state vector (for the AdaLN baseline) comes from the robot's forward kinematics.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from h2r.images import resize_frames
from h2r.robot_streams import render_robot_streams
from h2r.robots import Robot
from render import Camera
from render.depth import encode_depth


def state_vector(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(T, 6 + n_hand) float32: ee position (m), extrinsic xyz roll-pitch-yaw (rad), hand joints."""
    poses = np.stack([robot.frame_pose(qt, robot.ee_frame) for qt in q])
    rpy = Rotation.from_matrix(poses[:, :3, :3]).as_euler("xyz")
    return np.concatenate([poses[:, :3, 3], rpy, q[:, len(robot.arm_joints):]], axis=1).astype(np.float32)


def model_conditions(robot: Robot, q: np.ndarray, T_cam_base: np.ndarray, camera: Camera,
                     static_rgb: np.ndarray, scene_depth_m: np.ndarray | None, height: int, width: int,
                     T_world_cam: np.ndarray | None = None) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Condition streams (name → (T, height, width, 3) uint8) and the state (T, D) for ``q (T, nq)``.

    ``camera`` is the camera of ``static_rgb``/``scene_depth_m`` (T or 1 frames, repeated to T);
    ``scene_depth`` is left out when no scene depth is known.
    """
    T = len(q)
    streams = render_robot_streams(robot, q, T_cam_base, camera.resized(height, width), T_world_cam)
    static = resize_frames(np.asarray(static_rgb), height, width)
    conditions = {"static_rgb": np.repeat(static, T, axis=0) if len(static) == 1 else static,
                  "robot_rgb": streams.rgb, "eef_depth": encode_depth(streams.eef_depth_m)}
    if scene_depth_m is not None:
        depth = resize_frames(np.asarray(scene_depth_m, dtype=np.float32), height, width, mode="nearest")
        conditions["scene_depth"] = encode_depth(np.repeat(depth, T, axis=0) if len(depth) == 1 else depth)
    return conditions, state_vector(robot, q)
