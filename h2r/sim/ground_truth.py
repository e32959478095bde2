"""Ground truth of a simulated human clip: its scene rendered by MuJoCo with the robot in the hand's place.

The clip's ``scene_xml`` gets the robot attached at ``T_world_base = clip.T_world_cam[0] @ T_cam_base`` (the
retargeted trajectory's base, which stays put in the world when the camera moves). Per frame the objects are
put at ``T_world_object[t]``, the robot at ``q[t]`` and the camera at ``clip.T_world_cam[t]`` with the clip's
intrinsics; the world is only posed (``mj_forward``), never stepped: the robot doing exactly what the hand did.

A two-arm trajectory (`h2r.formats.bimanual_trajectory`) attaches both arms, each at its own base (names prefixed
``robot/right/`` and ``robot/left/``); the robot mask covers both, the fingertips are the right arm's then the left's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from h2r.errors import H2RError
from h2r.formats.bimanual_trajectory import BimanualTrajectory
from h2r.formats.hand_clip import HandClip
from h2r.formats.scene_truth import SceneTruth
from h2r.formats.trajectory import Trajectory
from h2r.robots import Robot, load_robot
from h2r.robots.bimanual import BimanualRobot, load_bimanual
from h2r.sim.binding import RobotBinding
from h2r.sim.camera import SceneCameras
from h2r.sim.scene import ROBOT_PREFIX, SCENE_PREFIX, attach_robot, robot_geom_ids, set_object_poses

PRINCIPAL_TOLERANCE_PX = 0.01  # a MuJoCo camera's principal point is the image centre

ArmInScene = tuple[str, Robot, Trajectory]  # (MuJoCo name prefix, the arm, its trajectory)

@dataclass(frozen=True, eq=False)
class GroundTruth:
    """What the robot video of a clip should be, at the clip's size."""

    rgb: np.ndarray  # (T, H, W, 3) uint8
    robot_mask: np.ndarray  # (T, H, W) bool, robot geoms (MuJoCo segmentation)
    object_masks: np.ndarray  # (T, N, H, W) bool, object k's geoms, in SceneTruth.object_names order
    fingertips_world_m: np.ndarray  # (T, F, 3) the robot's fingertip sites (Robot.fingertip_frames order)


def base_in_world(clip: HandClip, trajectory: Trajectory) -> np.ndarray:
    """``T_world_base`` (4, 4): the trajectory's base (given in the first frame's camera) in the clip's world."""
    return clip.T_world_cam[0] @ np.asarray(trajectory.T_cam_base, dtype=np.float64)


def scene_arms(trajectory: Trajectory | BimanualTrajectory, robot: Robot | BimanualRobot | None = None
               ) -> list[ArmInScene]:
    """Each arm of ``trajectory`` as the ground-truth scene holds it: one arm under ``robot/``, two under
    ``robot/right/`` and ``robot/left/``; ``robot`` is the trajectory's robot when the caller has it."""
    if isinstance(trajectory, BimanualTrajectory):
        pair = robot or load_bimanual(trajectory.robot)
        return [(f"{ROBOT_PREFIX}{side}/", pair.arms[side], arm) for side, arm in trajectory.arms.items()]
    return [(ROBOT_PREFIX, robot or load_robot(trajectory.robot), trajectory)]


def scene_with_robot(scene_xml: str, robot: Robot, T_world_base: np.ndarray) -> mujoco.MjSpec:
    """The clip's scene (``scene_xml``) with ``robot`` attached at ``T_world_base`` (names prefixed ``robot/``)."""
    return scene_with_arms(scene_xml, [(ROBOT_PREFIX, robot, T_world_base)])


def scene_with_arms(scene_xml: str, arms: list[tuple[str, Robot, np.ndarray]]) -> mujoco.MjSpec:
    """The clip's scene with each ``(prefix, robot, T_world_base)`` of ``arms`` attached at its base, its names
    prefixed ``prefix`` (``robot/...``)."""
    try:
        spec = mujoco.MjSpec.from_string(scene_xml)
    except ValueError as exc:
        raise H2RError(f"the clip's scene_xml does not parse ({exc}); regenerate the clip with `h2r humansim`") \
            from None
    for prefix, robot, T_world_base in arms:
        attach_robot(spec, robot.mujoco_spec(), T_world_base, prefix)
    return spec


def object_qpos_adr(model: mujoco.MjModel, object_names: tuple[str, ...]) -> list[int]:
    """qpos address of each object's free joint (``scene/<name>``)."""
    try:
        return [int(model.joint(SCENE_PREFIX + name).qposadr[0]) for name in object_names]
    except KeyError as exc:
        raise H2RError(f"the clip's scene_xml lacks the free joint of an object ({exc}); its object_names must "
                       "name the scene's free bodies") from None


def _camera_fovy_deg(K: np.ndarray, height: int, width: int) -> float:
    """The vertical field of view of a MuJoCo camera with intrinsics ``K`` (square pixels, centred)."""
    centre = np.array([0.5 * (width - 1), 0.5 * (height - 1)])
    if abs(K[0, 0] - K[1, 1]) > 1e-6 * K[1, 1] or np.abs(K[:2, 2] - centre).max() > PRINCIPAL_TOLERANCE_PX:
        raise H2RError(f"ground truth needs a MuJoCo camera: square pixels and the principal point at the image "
                       f"centre {tuple(centre)}, got fx={K[0, 0]:g}, fy={K[1, 1]:g}, c={tuple(K[:2, 2])}")
    return math.degrees(2.0 * math.atan(0.5 * height / K[1, 1]))


def scene_camera(model: mujoco.MjModel) -> str:
    """The name of the scene's camera (the first camera named ``scene/...``)."""
    names = [model.camera(c).name for c in range(model.ncam)]
    scene = [n for n in names if n.startswith(SCENE_PREFIX)]
    if not scene:
        raise H2RError(f"the clip's scene_xml has no camera named {SCENE_PREFIX}...; regenerate it with "
                       "`h2r humansim`")
    return scene[0]


def render_ground_truth(clip: HandClip, truth: SceneTruth, trajectory: Trajectory | BimanualTrajectory,
                        robot: Robot | BimanualRobot | None = None) -> GroundTruth:
    """The clip's scene with the robot (one arm or two) at ``trajectory.q`` and the objects at their clip poses,
    per frame."""
    arms = scene_arms(trajectory, robot)
    if not (len(trajectory.q) == clip.num_frames == truth.num_frames):
        raise H2RError(f"trajectory ({len(trajectory.q)}), clip ({clip.num_frames}) and scene truth "
                       f"({truth.num_frames}) frame counts differ; retarget this clip")
    H, W = clip.image_size
    spec = scene_with_arms(truth.scene_xml, [(prefix, arm, base_in_world(clip, arm_trajectory))
                                             for prefix, arm, arm_trajectory in arms])
    spec.visual.global_.offheight, spec.visual.global_.offwidth = max(H, 64), max(W, 64)
    model = spec.compile()
    camera = scene_camera(model)
    model.cam_fovy[model.camera(camera).id] = _camera_fovy_deg(clip.K, H, W)
    data = mujoco.MjData(model)
    arm_io = [(RobotBinding(model, arm, prefix), arm_trajectory.q) for prefix, arm, arm_trajectory in arms]
    qpos_adr = object_qpos_adr(model, truth.object_names)
    robot_geoms = robot_geom_ids(model)
    object_bodies = np.array([model.body(SCENE_PREFIX + n).id for n in truth.object_names], dtype=int)
    geom_object = np.full(model.ngeom + 1, -1)  # geom id (-1: none, last entry) -> object index, -1 for others
    geom_object[:-1] = [int(np.flatnonzero(object_bodies == b)[0]) if b in object_bodies else -1
                        for b in model.geom_bodyid]
    tip_sites = [model.site(prefix + f).id for prefix, arm, _ in arms for f in arm.fingertip_frames]
    cams = SceneCameras(model, [camera], H, W)
    rgb, robot_mask, object_masks, tips = [], [], [], []
    try:
        for t in range(clip.num_frames):
            data.qpos[:] = model.qpos0
            set_object_poses(data, qpos_adr, truth.T_world_object[t])
            for robot_io, q in arm_io:
                robot_io.set_state(data, q[t])
            mujoco.mj_forward(model, data)
            T_world_cam = clip.T_world_cam[t]
            rgb.append(cams.rgb(data, 0, T_world_cam))
            labels = cams.geom_labels(data, 0, T_world_cam)
            robot_mask.append(np.isin(labels, robot_geoms))
            objects = geom_object[labels]  # (H, W) object index per pixel, -1 elsewhere
            object_masks.append(objects[None] == np.arange(len(object_bodies))[:, None, None])
            tips.append(data.site_xpos[tip_sites].copy())
    finally:
        cams.close()
    return GroundTruth(rgb=np.stack(rgb), robot_mask=np.stack(robot_mask),
                       object_masks=np.stack(object_masks),
                       fingertips_world_m=np.stack(tips))
