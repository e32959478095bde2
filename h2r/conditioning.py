"""World-model inputs from rendered streams: the ONE construction used for training clips and inference.

Robot streams are rendered at the model's size (not resized), the static RGB is area-resized, scene
depth is nearest-resized, both depths go through ``render.depth.encode_depth``, and the per-frame
state vector (for the AdaLN baseline) comes from the robot's forward kinematics. Scene depth is left
out when it is unknown (training clips without it; a streams bundle whose scene depth is all 0).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from h2r.errors import H2RError
from h2r.formats.streams import StreamsBundle
from h2r.formats.trajectory import Trajectory
from h2r.images import resize_frames
from h2r.render_bundle import check_joint_names
from h2r.robots import Robot, load_robot
from h2r.stages.robot_rendering import render_robot_streams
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
    streams = render_robot_streams(robot, q, T_cam_base, camera.resized(height, width), T_world_cam)
    conditions = {**_static_conditions(static_rgb, scene_depth_m, len(q), height, width),
                  "robot_rgb": streams.rgb, "eef_depth": encode_depth(streams.eef_depth_m)}
    return conditions, state_vector(robot, q)


def bundle_conditions(bundle: StreamsBundle, height: int, width: int, trajectory: Trajectory | None = None,
                      T_world_cam: np.ndarray | None = None) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """The conditions (and state) of a streams bundle at the model's ``height`` x ``width``, as training builds them.

    With the bundle's ``trajectory`` the robot is rendered at that size in the bundle's camera (`model_conditions`;
    a moving camera also needs its ``T_world_cam (T, 4, 4)``). Without it the bundle's robot streams are resized
    (what training saw only when the bundle is at the model's size) and there is no state.
    """
    scene_depth_m = bundle.scene_depth if (bundle.scene_depth > 0).any() else None
    if trajectory is None:
        conditions = {**_static_conditions(bundle.static_rgb, scene_depth_m, bundle.num_frames, height, width),
                      "robot_rgb": resize_frames(bundle.robot_rgb, height, width),
                      "eef_depth": encode_depth(resize_frames(bundle.eef_depth, height, width, mode="nearest"))}
        return conditions, None
    robot = load_robot(trajectory.robot)
    check_joint_names(trajectory, robot)
    if len(trajectory.q) != bundle.num_frames:
        raise H2RError(f"the trajectory has {len(trajectory.q)} frames but the streams {bundle.num_frames}; "
                       "give the trajectory the streams were rendered from")
    if bundle.meta.get("camera") == "moving" and T_world_cam is None:
        raise H2RError("the streams are of a moving camera: its path (the hand clip's T_world_cam) is needed to "
                       "render the robot at the model's size; give the clip")
    camera = Camera(np.asarray(bundle.meta["K"]), *bundle.robot_rgb.shape[1:3])
    return model_conditions(robot, trajectory.q, trajectory.T_cam_base, camera, bundle.static_rgb, scene_depth_m,
                            height, width, T_world_cam)


def _static_conditions(static_rgb: np.ndarray, scene_depth_m: np.ndarray | None, T: int, height: int,
                       width: int) -> dict[str, np.ndarray]:
    """``static_rgb`` and (when known) ``scene_depth`` at the model's size, T or 1 frames repeated to T."""
    static = resize_frames(np.asarray(static_rgb), height, width)
    conditions = {"static_rgb": np.repeat(static, T, axis=0) if len(static) == 1 else static}
    if scene_depth_m is not None:
        depth = resize_frames(np.asarray(scene_depth_m, dtype=np.float32), height, width, mode="nearest")
        conditions["scene_depth"] = encode_depth(np.repeat(depth, T, axis=0) if len(depth) == 1 else depth)
    return conditions
