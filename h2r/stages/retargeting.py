"""Glue between the robot registry and the ``retarget`` library: specs, per-robot configs, clips.

A clip is retargeted in its first frame's camera: ``T_cam_base`` is the base in that camera, and with
a moving camera (``clip.T_world_cam``) the base stays fixed in the world
(``h2r.stages.robot_rendering.camera_poses_of_base`` gives it per frame).

Per-robot weight defaults live in :data:`CONFIG_OVERRIDES` (keyed by the robot's hand name).

A simulated human clip's scene truth (``h2r humansim``) gives the objects' geometry (`clip_objects`): each
object's MuJoCo primitive and its pose per frame, handed to the library as plain arrays so that the robot's
fingers close on the objects the hand holds (``retarget.grasp``). `grasp_truth` decides, for every command that
retargets a clip file (``retarget``, ``convert``, ``score``), whether they do; the report's ``grasp.why`` says why.
"""

from __future__ import annotations

import dataclasses
import os
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

from h2r.errors import H2RError
from h2r.formats.bimanual_trajectory import BimanualTrajectory
from h2r.formats.hand_clip import HandClip, check_hand_geometry
from h2r.formats.scene_truth import SCENE_KEYS, SceneTruth, load_scene_truth
from h2r.formats.trajectory import Trajectory
from h2r.robots import Robot, load_robot
from h2r.robots.bimanual import SIDES, BimanualRobot
from retarget.bimanual import BimanualRetargeter
from retarget.errors import RetargetError
from retarget.grasp import ObjectGeometry
from retarget.placement import UP_CAM, table_plane
from retarget.retargeter import Retargeter, RetargetResult
from retarget.spec import RetargetConfig, RetargetSpec

GRASP_OFF = "off: not asked for (--grasp turns the grasp terms on; they still cost the wrist, issue #22)"
GRASP_UNKNOWN = "off: no object geometry known (only a simulated human clip, `h2r humansim`, carries it)"
APPROACH_AXES = {"panda_hand": (0.0, 0.0, 1.0)}  # a gripper grasps along its fingers (default: the palm normal)
CONFIG_OVERRIDES: dict[str, dict] = {
    # A parallel gripper has two "fingertips" and no intermediates: its pinch is its whole motion.
    "panda_hand": {"wrist_rotation": 3e2, "pinch": 1e4, "grasp_pad_m": 0.0, "grasp_squeeze_m": 0.01},
    # The fingertip frames sit at the centres of the 12 mm tip spheres. On human motion (issue #22) weaker
    # intermediate targets and the thumb–finger distances held in every frame (pinch weight 3e3, the ramp of
    # pinch_start_m / pinch_full_m above any human thumb–finger distance) follow the human's pinch and aperture
    # better than dex-retargeting's optimizers and reach the fingertips closer (docs/retargeting_human_motion.md).
    "allegro_right": {"grasp_pad_m": 0.012, "intermediate": 6e2, "pinch": 3e3, "pinch_start_m": 0.3,
                      "pinch_full_m": 0.25},
    # The Inspire hand's coupled fingers, closed from above, lie on a low object's top unless aimed below its centre.
    **{f"inspire_{side}": {"grasp_low_m": 0.01} for side in ("right", "left")},
}


def hand_spheres(robot: Robot) -> dict[str, tuple[tuple[str, tuple[float, float, float], float], ...]]:
    """Spheres covering the hand's collision geoms, in the frames of their MuJoCo bodies, along each geom's longest
    box axis, of its middle half-extent's radius: ``palm`` (rigid with the ee frame: the palm, a gripper's
    housing) and ``fingers`` (bodies moved by the hand's joints)."""
    import mujoco

    model, pin_model = robot.mujoco_spec().compile(), robot.model
    ee_joint = pin_model.frames[pin_model.getFrameId(robot.ee_frame)].parentJoint

    def below_ee(joint: int) -> bool:
        while joint > 0 and joint != ee_joint:
            joint = pin_model.parents[joint]
        return joint == ee_joint

    spheres: dict[str, list] = {"palm": [], "fingers": []}
    for g in range(model.ngeom):
        body = model.body(model.geom_bodyid[g]).name
        if (model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0) or not pin_model.existFrame(body):
            continue
        joint = pin_model.frames[pin_model.getFrameId(body)].parentJoint
        if not below_ee(joint):
            continue
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, model.geom_quat[g])
        axis, radius = int(np.argmax(half)), float(np.sort(half)[1])
        count = max(1, int(np.ceil(half[axis] / radius)))
        for s in np.linspace(-1, 1, count) * max(half[axis] - radius, 0.0):
            local = model.geom_pos[g] + R.reshape(3, 3) @ (centre + s * np.eye(3)[axis])
            spheres["palm" if joint == ee_joint else "fingers"].append((body, tuple(map(float, local)), radius))
    return {k: tuple(v) for k, v in spheres.items()}


def retarget_spec(robot: Robot) -> RetargetSpec:
    """The ``retarget`` library's view of a registered robot."""
    spheres = hand_spheres(robot)
    return RetargetSpec(
        ee_frame=robot.ee_frame, joint_names=robot.joint_names, arm_joints=robot.arm_joints,
        hand_joints=robot.hand_joints, q_lower=robot.q_lower, q_upper=robot.q_upper, v_max=robot.v_max,
        fingertip_frames=robot.fingertip_frames, fingertip_keypoints=robot.fingertip_keypoints,
        intermediate_frames=robot.intermediate_frames, intermediate_keypoints=robot.intermediate_keypoints,
        hand_scale=robot.hand_scale, side=robot.side, palm_spheres=spheres["palm"], finger_spheres=spheres["fingers"],
        approach_axis=APPROACH_AXES.get(robot.hand, (1.0, 0.0, 0.0)))


def default_config(robot: Robot, **overrides) -> RetargetConfig:
    """The retargeting weights for ``robot``: library defaults, this robot's overrides, then ``overrides``."""
    return dataclasses.replace(RetargetConfig(), **{**CONFIG_OVERRIDES.get(robot.hand, {}), **overrides})


@lru_cache(maxsize=8)
def _cached_retargeter(robot: Robot, config: RetargetConfig) -> Retargeter:
    return Retargeter(robot.model, retarget_spec(robot), config)


def retargeter_for(robot: str | Robot, config: RetargetConfig | None = None) -> Retargeter:
    """A (cached) retargeter for a robot (or a registered robot's name or robot YAML file), by default with its
    default config."""
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    return _cached_retargeter(robot, config or default_config(robot))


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


def clip_objects(clip: HandClip, truth: SceneTruth) -> list[ObjectGeometry]:
    """The scene truth's objects as primitives posed in the clip's first camera (one-line error if unsupported)."""
    import mujoco

    from h2r.sim.scene import SCENE_PREFIX

    kinds = {mujoco.mjtGeom.mjGEOM_BOX: "box", mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
             mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder", mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
             mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid"}
    try:
        model = mujoco.MjModel.from_xml_string(truth.scene_xml)
    except ValueError as exc:
        raise H2RError(f"the clip's scene_xml does not parse ({exc}); regenerate it with `h2r humansim`") from None
    T_cam0_world = np.linalg.inv(clip.T_world_cam[0])
    objects = []
    for k, name in enumerate(truth.object_names):
        body = model.body(SCENE_PREFIX + name).id
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
        if len(geoms) != 1 or mujoco.mjtGeom(model.geom_type[geoms[0]]) not in kinds:
            raise H2RError(f"object {name!r} of the clip's scene is not one box, sphere, cylinder, capsule or "
                           "ellipsoid geom; grasp-aware retargeting knows only those")
        g = geoms[0]
        T_body_geom, R = np.eye(4), np.empty(9)
        mujoco.mju_quat2Mat(R, model.geom_quat[g])
        T_body_geom[:3, :3], T_body_geom[:3, 3] = R.reshape(3, 3), model.geom_pos[g]
        objects.append(ObjectGeometry(name, kinds[mujoco.mjtGeom(model.geom_type[g])], model.geom_size[g].copy(),
                                      T_cam0_world @ truth.T_world_object[:, k] @ T_body_geom))
    return objects


def grasp_truth(path: str | os.PathLike | None, clip: HandClip, grasp: bool = False) -> tuple[SceneTruth | None, str]:
    """``(truth, why_off)``: the scene truth whose objects the fingers close on, for ``clip`` loaded from ``path``
    (None: the grasp terms stay off, for ``why_off``): the file's when it is a simulated human clip and ``grasp``."""
    if not grasp:
        return None, GRASP_OFF
    if path is None or Path(path).suffix.lower() != ".npz" or not Path(path).is_file():
        return None, GRASP_UNKNOWN
    with np.load(path, allow_pickle=False) as data:
        if not set(SCENE_KEYS) <= set(data.files):
            return None, GRASP_UNKNOWN
    return load_scene_truth(path, clip), GRASP_UNKNOWN


def retarget_clip(clip: HandClip, robot_name: str, mode: str = "trajectory", T_cam_base: np.ndarray | None = None,
                  config: RetargetConfig | None = None, truth: SceneTruth | None = None, robot: Robot | None = None,
                  why_off: str = GRASP_UNKNOWN) -> tuple[Trajectory, RetargetResult]:
    """Retarget a hand clip onto a registered robot (or a robot YAML file); a degenerate hand is refused first.

    With the clip's scene ``truth`` the fingers close on the objects the hand holds (``retarget.grasp``); without
    it the report's ``grasp.why`` is ``why_off`` (`grasp_truth` gives both). ``robot_name`` is what the trajectory
    records; ``robot`` is that robot when the caller has it (default: looked up).
    """
    check_hand_geometry(clip)
    robot = robot or load_robot(robot_name)
    retargeter = _cached_retargeter(robot, config or default_config(robot))
    up_cam, table_height_m, placement = clip_table(clip)
    objects = [] if truth is None else clip_objects(clip, truth)
    result = retargeter.retarget(keypoints_in_first_camera(clip), clip.fps, clip.side, T_cam_base=T_cam_base,
                                 mode=mode, up_cam=up_cam, table_height_m=table_height_m, objects=objects)
    trajectory = Trajectory(q=result.q, joint_names=robot.joint_names, fps=clip.fps, robot=robot_name,
                            T_cam_base=result.T_cam_base)
    grasp = result.report["grasp"]
    why = f"on: {len(objects)} objects of the clip's scene" if grasp["enabled"] else \
        why_off if truth is None else "off: the clip's scene has no objects"
    report = {"robot": robot_name, "clip_side": clip.side,
              "placement": "given" if T_cam_base is not None else placement, **result.report,
              "grasp": {"why": why, **grasp}}
    return trajectory, dataclasses.replace(result, report=report)


@lru_cache(maxsize=4)
def _cached_bimanual(pair: BimanualRobot, configs: tuple[RetargetConfig, RetargetConfig]) -> BimanualRetargeter:
    return BimanualRetargeter(*(_cached_retargeter(arm, config) for arm, config in zip((pair.right, pair.left),
                                                                                     configs)))


def retarget_bimanual_clip(clip: HandClip, pair: BimanualRobot, mode: str = "trajectory",
                           T_cam_base: dict[str, np.ndarray] | None = None, hand_scale: float | None = None,
                           robot_name: str | None = None) -> tuple[BimanualTrajectory, dict]:
    """Retarget a two-hand clip onto a two-arm robot in one whole-clip problem that keeps the arms apart
    (``retarget.bimanual``); each arm follows the hand of its side. ``T_cam_base`` ``{"right": (4, 4), "left":
    (4, 4)}`` places the bases (None: both on the clip's table plane). ``robot_name`` is what the trajectory records
    (default the pair's name; a robot YAML's path, as for one arm, lets `h2r render` find the pair again). The report
    holds each arm's figures under ``right`` and ``left`` and the arms' gap."""
    if not clip.is_bimanual:
        raise H2RError(f"a one-hand clip ({clip.side}), but {pair.name} has two arms; use --robot "
                       f"{pair.arms[clip.side].name} for one hand, or a two-hand clip")
    for side in SIDES:
        check_hand_geometry(clip.one_hand(side), f"the {side} hand")
    configs = tuple(default_config(arm) if hand_scale is None else default_config(arm, hand_scale=hand_scale)
                    for arm in (pair.right, pair.left))
    retargeter = _cached_bimanual(pair, configs)
    up_cam, table_height_m, placement = clip_table(clip)
    start_cpu_s = time.process_time()
    result = retargeter.retarget({side: keypoints_in_first_camera(clip.one_hand(side)) for side in SIDES}, clip.fps,
                                 T_cam_base=T_cam_base, mode=mode, up_cam=up_cam, table_height_m=table_height_m)
    solve_cpu_s = time.process_time() - start_cpu_s
    arms = {side: Trajectory(q=result.q[side], joint_names=arm.joint_names, fps=clip.fps, robot=arm.name,
                             T_cam_base=result.T_cam_base[side]) for side, arm in pair.arms.items()}
    trajectory = BimanualTrajectory(robot_name or pair.name, arms["right"], arms["left"])
    report = {"robot": trajectory.robot, "arms": {side: arm.name for side, arm in pair.arms.items()},
              "clip_side": "both",
              "placement": "given" if T_cam_base is not None else placement, **result.report,
              "solve_cpu_s": float(solve_cpu_s),
              "grasp": {"why": "off: two-arm retargeting has no grasp terms yet", "enabled": False}}
    return trajectory, report
