"""One simulated robot episode: scripted task, physics, camera renders and the robot-free scene.

Arrays (the DESIGN.md robot-episode contract; T frames at ``fps``, N objects):
``actions (T, nq)`` joint targets (``actions[t]`` is held from frame t to t+1), ``grip (T,)`` the commanded hand
closure (0 open, 1 closed), ``q``/``qvel (T, nq)`` logged joint states at frame times, ``contact (T,)`` the robot
touched the scene since the previous frame, ``grasp_weld (T, N)`` the grasp weld (below) holds object k from
frame t to t+1, ``T_world_object (T, N, 4, 4)``, ``task_object`` the index of the object the task handles (-1 none),
``T_world_base (4, 4)``, and per camera ``c`` (names in
``cameras``): ``c.rgb (T, H, W, 3) uint8``, ``c.robot_mask (T, H, W) bool`` (MuJoCo segmentation of the robot
geoms), ``c.object_seg (T, H, W) uint8`` (``k + 1`` where object k is seen, 0 elsewhere), ``c.K (3, 3)``,
``c.T_world_cam (T, 4, 4)`` and ``c.T_cam_base (T, 4, 4)`` (OpenCV), ``c.static_rgb (S, H, W, 3)`` and
``c.scene_depth_m (S, H, W)`` rendered without the robot, objects at their start poses (S = 1 for a fixed
camera, T for a moving one), ``c.moving``, and ``scene_xml``: the robot-free world as MJCF, to render the
scene in any later state (``h2r.stages.static_context``).

Grasp weld (stated, and recorded in ``grasp_weld``): the world holds one inactive MuJoCo weld (``mjEQ_WELD``)
per object between the robot's ee body and the object. In a grasp task, while the hand is commanded closed
(``grip >= 0.5``), the task object's weld switches on once the thumb and at least one other finger touch it; it
keeps the relative pose of that moment and switches off when the command opens the hand. Fingers alone cannot hold
an object through the position-controlled, force-limited hand models, so the weld stands in for friction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from h2r.conventions import FPS
from h2r.sim.binding import RobotBinding, substeps
from h2r.sim.camera import SceneCameras, intrinsics
from h2r.sim.scene import (
    ROBOT_PREFIX,
    SCENE_PREFIX,
    SceneConfig,
    SceneLayout,
    SceneObject,
    attach_robot,
    build_world,
    exclude_base_from_table,
    robot_geom_ids,
    sample_layout,
)
from h2r.sim.tasks import GRIP_CLOSED, TASKS, TaskScripter, draw_task, script_task
from h2r.stages.static_context import StaticScene

SETTLE_S = 0.25
WELD_PREFIX = "grasp_weld/"


@dataclass(frozen=True)
class EpisodeConfig:
    """Episode length, rate, image size, the tasks drawn from (odds ``TASK_WEIGHTS``), the randomisation ranges
    and whether grasps may weld (module docstring)."""

    fps: float = FPS
    n_frames: int = 96
    height: int = 64
    width: int = 112
    tasks: tuple[str, ...] = TASKS
    speed: tuple[float, float] = (0.8, 1.6)
    scene: SceneConfig = field(default_factory=SceneConfig)
    grasp_weld: bool = True


def _object_poses(model: mujoco.MjModel, data: mujoco.MjData, bodies: np.ndarray) -> np.ndarray:
    out = np.tile(np.eye(4), (len(bodies), 1, 1))
    out[:, :3, :3] = data.xmat[bodies].reshape(-1, 3, 3)
    out[:, :3, 3] = data.xpos[bodies]
    return out


def _contact_bodies(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(ncon, 2) the bodies of each active contact's geoms."""
    return model.geom_bodyid[data.contact.geom[:data.ncon]].reshape(-1, 2)


def _weld_name(prefix: str, obj: SceneObject) -> str:
    """``grasp_weld/<object>`` for a lone arm (``robot/``), ``grasp_weld/<side>/<object>`` for one of two."""
    return WELD_PREFIX + prefix[len(ROBOT_PREFIX):] + obj.name


class GraspWelds:
    """The per-object grasp welds of one arm in one world (module docstring): added to the spec, then switched at
    run time."""

    def __init__(self, model: mujoco.MjModel, robot_io: RobotBinding, layout: SceneLayout):
        self.robot_io = robot_io
        self.object_bodies = np.array([model.body(SCENE_PREFIX + o.name).id for o in layout.objects])
        self.eq_ids = np.array([model.equality(_weld_name(robot_io.prefix, o)).id for o in layout.objects])
        self.finger_of = np.full(model.nbody, -1)
        for i, bodies in enumerate(robot_io.finger_bodies):
            self.finger_of[list(bodies)] = i

    @staticmethod
    def add_to(spec: mujoco.MjSpec, robot: Any, layout: SceneLayout, prefix: str = ROBOT_PREFIX) -> None:
        """One inactive weld per object, between the (attached, names prefixed ``prefix``) arm's ee body and the
        object."""
        ee_body = spec.site(prefix + robot.ee_frame).parent.name
        for obj in layout.objects:
            spec.add_equality(name=_weld_name(prefix, obj), type=mujoco.mjtEq.mjEQ_WELD,
                              objtype=mujoco.mjtObj.mjOBJ_BODY, name1=ee_body, name2=SCENE_PREFIX + obj.name,
                              active=False, solref=[2 * spec.option.timestep, 1.0])  # as stiff as the step allows

    def enclosed(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """(N,) bool: the thumb (finger 0) and at least one other finger touch object k."""
        pairs = _contact_bodies(model, data)
        out = np.zeros(len(self.object_bodies), dtype=bool)
        for k, body in enumerate(self.object_bodies):
            other = np.concatenate([pairs[pairs[:, 0] == body, 1], pairs[pairs[:, 1] == body, 0]])
            fingers = set(self.finger_of[other].tolist()) - {-1}
            out[k] = 0 in fingers and len(fingers) >= 2
        return out

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, hold: np.ndarray) -> np.ndarray:
        """Switch the welds for the coming step (``hold (N,)``: object k is the object of a grasp commanded
        closed); returns (N,) active."""
        data.eq_active[self.eq_ids[~hold]] = 0
        active = data.eq_active[self.eq_ids].astype(bool)
        if not hold.any():
            return active
        for k in np.nonzero(self.enclosed(model, data) & hold & ~active)[0]:
            self._set_relpose(model, data, self.eq_ids[k], self.object_bodies[k])
            data.eq_active[self.eq_ids[k]] = 1
        return data.eq_active[self.eq_ids].astype(bool)

    def _set_relpose(self, model: mujoco.MjModel, data: mujoco.MjData, eq: int, body: int) -> None:
        """Weld at the present relative pose: the object's pose in the ee body's frame, anchor at its origin."""
        ee = self.robot_io.ee_body
        R_ee = data.xmat[ee].reshape(3, 3)
        quat = np.empty(4)
        mujoco.mju_negQuat(quat, data.xquat[ee])
        rel_quat = np.empty(4)
        mujoco.mju_mulQuat(rel_quat, quat, data.xquat[body])
        model.eq_data[eq, :3] = 0.0
        model.eq_data[eq, 3:6] = R_ee.T @ (data.xpos[body] - data.xpos[ee])
        model.eq_data[eq, 6:10] = rel_quat
        model.eq_data[eq, 10] = 1.0  # torquescale


def _robot_contact(data: mujoco.MjData, is_robot_geom: np.ndarray) -> bool:
    robot = is_robot_geom[data.contact.geom[:data.ncon]].reshape(-1, 2)
    return bool(np.any(robot[:, 0] != robot[:, 1]))


def _labels(model: mujoco.MjModel, robot_geoms: np.ndarray, object_bodies: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per geom id (plus one last entry, index -1, for "no geom"): robot flag and object label ``k + 1`` (0 none)."""
    is_robot = np.zeros(model.ngeom + 1, dtype=bool)
    is_robot[robot_geoms] = True
    label = np.zeros(model.ngeom + 1, dtype=np.uint8)
    for k, body in enumerate(object_bodies):
        label[:-1][model.geom_bodyid == body] = k + 1
    return is_robot, label


def _static_context(layout: SceneLayout, cfg: EpisodeConfig, timestep_s: float) -> dict[str, Any]:
    """The robot-free world as MJCF, and every camera's RGB and depth of it with the objects at their start
    poses (a moving camera along its whole path)."""
    scene_xml = build_world(layout, None, cfg.height, cfg.width, timestep_s).to_xml()
    scene = StaticScene(scene_xml, [c.name for c in layout.cameras], [o.name for o in layout.objects],
                        cfg.height, cfg.width)
    scene.set_objects(None)
    out: dict[str, Any] = {"scene_xml": scene_xml}
    for path in layout.cameras:
        poses = path.poses(cfg.n_frames)
        out[f"{path.name}.static_rgb"], out[f"{path.name}.scene_depth_m"] = scene.render(
            path.name, poses if path.moving else poses[:1])
    scene.close()
    return out


@dataclass(frozen=True, eq=False)
class ArmPlan:
    """One arm of an episode: its MuJoCo name prefix (``robot/``, or ``robot/<side>/`` for one of two), the robot,
    its base ``T_world_base (4, 4)`` (None: the world origin), its joint targets ``actions (T, nq)`` and ``hold
    (T, N)``, the frames in which its grasp is commanded closed on object k (its grasp weld may hold)."""

    prefix: str
    robot: Any
    T_world_base: np.ndarray | None
    actions: np.ndarray
    hold: np.ndarray | None = None


def simulate_episode(robot: Any, layout: SceneLayout, actions: np.ndarray, cfg: EpisodeConfig,
                     hold: np.ndarray | None = None) -> dict[str, Any]:
    """Run ``actions`` (T, nq) in the scene and record states, contacts, object poses and camera videos.

    ``hold (T, N)`` bool marks the frames in which a grasp is commanded closed on object k, where its grasp weld
    may hold (None: never).
    """
    return simulate_arms([ArmPlan(ROBOT_PREFIX, robot, None, actions, hold)], layout, cfg)


def _build_arms_world(arms: list[ArmPlan], layout: SceneLayout, cfg: EpisodeConfig,
                      timestep_s: float) -> mujoco.MjSpec:
    if len(arms) == 1:
        spec = build_world(layout, arms[0].robot.mujoco_spec(), cfg.height, cfg.width, timestep_s,
                           arms[0].T_world_base)
    else:
        spec = build_world(layout, None, cfg.height, cfg.width, timestep_s)
        for arm in arms:
            attach_robot(spec, arm.robot.mujoco_spec(), arm.T_world_base, arm.prefix)
        exclude_base_from_table(spec)
    for arm in arms:
        GraspWelds.add_to(spec, arm.robot, layout, arm.prefix)
    return spec


def simulate_arms(arms: list[ArmPlan], layout: SceneLayout, cfg: EpisodeConfig) -> dict[str, Any]:
    """`simulate_episode` for one or more arms in one world: ``q``, ``qvel`` and ``actions`` hold the arms'
    joints in the order of ``arms``; ``grasp_weld`` is any arm's weld; ``c.T_cam_base`` is the first arm's base in
    camera ``c``, ``c.T_cam_base_<side>`` each further arm's (``robot/<side>/``)."""
    n_sub, timestep_s = substeps(cfg.fps)
    model = _build_arms_world(arms, layout, cfg, timestep_s).compile()
    data = mujoco.MjData(model)
    arm_io = [RobotBinding(model, arm.robot, arm.prefix) for arm in arms]
    welds = [GraspWelds(model, robot_io, layout) for robot_io in arm_io]
    for robot_io, arm in zip(arm_io, arms):
        robot_io.set_state(data, arm.actions[0])
    for _ in range(round(SETTLE_S / timestep_s)):
        mujoco.mj_step(model, data)
    geoms = robot_geom_ids(model)
    object_bodies = welds[0].object_bodies
    is_robot, object_label = _labels(model, geoms, object_bodies)
    cams = SceneCameras(model, [SCENE_PREFIX + c.name for c in layout.cameras], cfg.height, cfg.width)
    camera_poses = [c.poses(cfg.n_frames) for c in layout.cameras]  # each (T, 4, 4) T_world_cam
    T, names = len(arms[0].actions), [c.name for c in layout.cameras]
    N = len(layout.objects)
    holds = [np.zeros((T, N), dtype=bool) if arm.hold is None or not cfg.grasp_weld
             else np.asarray(arm.hold, dtype=bool) for arm in arms]
    rec: dict[str, list] = {k: [] for k in ("q", "qvel", "contact", "T_world_object", "grasp_weld")}
    rec.update({f"{n}.{k}": [] for n in names for k in ("rgb", "robot_mask", "object_seg")})
    touched = _robot_contact(data, is_robot)
    for t in range(T):
        rec["q"].append(np.concatenate([robot_io.q(data) for robot_io in arm_io]))
        rec["qvel"].append(np.concatenate([robot_io.qvel(data) for robot_io in arm_io]))
        rec["contact"].append(touched)
        rec["T_world_object"].append(_object_poses(model, data, object_bodies))
        for i, n in enumerate(names):
            rec[f"{n}.rgb"].append(cams.rgb(data, i, camera_poses[i][t]))
            geom_ids = cams.geom_labels(data, i, camera_poses[i][t])  # -1 (no geom) picks the tables' last entry
            rec[f"{n}.robot_mask"].append(is_robot[geom_ids])
            rec[f"{n}.object_seg"].append(object_label[geom_ids])
        rec["grasp_weld"].append(np.any([w.update(model, data, hold[t]) for w, hold in zip(welds, holds)], axis=0))
        if t + 1 < T:
            for robot_io, arm in zip(arm_io, arms):
                robot_io.set_targets(model, data, arm.actions[t])
            touched = False
            for _ in range(n_sub):
                mujoco.mj_step(model, data)
                touched = touched or _robot_contact(data, is_robot)
    cams.close()
    out: dict[str, Any] = {k: np.asarray(v) for k, v in rec.items()}
    out["grasp_weld"] = out["grasp_weld"].reshape(T, N)
    out["sim_timestep_s"] = timestep_s
    for path, poses in zip(layout.cameras, camera_poses):
        out[f"{path.name}.K"] = intrinsics(path.fovy, cfg.height, cfg.width)
        out[f"{path.name}.T_world_cam"] = poses
        for k, arm in enumerate(arms):
            T_cam_world = np.linalg.inv(poses)
            key = f"{path.name}.T_cam_base" + ("" if k == 0 else "_" + arm.prefix[len(ROBOT_PREFIX):].strip("/"))
            out[key] = T_cam_world if arm.T_world_base is None else T_cam_world @ arm.T_world_base
        out[f"{path.name}.moving"] = path.moving
    out.update(_static_context(layout, cfg, timestep_s))
    return out


def generate_episode(robot: Any, seed: int, index: int, cfg: EpisodeConfig | None = None) -> dict[str, Any]:
    """Episode ``index`` of the dataset with master ``seed``: same arguments, bit-identical arrays."""
    cfg = cfg or EpisodeConfig()
    rng = np.random.default_rng([seed, index])
    layout = sample_layout(rng, cfg.scene)
    task = script_task(draw_task(rng, cfg.tasks), layout, rng)
    actions, grip = TaskScripter(robot).actions(task, cfg.fps, cfg.n_frames, speed=float(rng.uniform(*cfg.speed)))
    target = np.array([o is task.obj for o in layout.objects])
    arrays = simulate_episode(robot, layout, actions, cfg, hold=task.grasp & (grip >= GRIP_CLOSED)[:, None] & target)
    arrays.update(actions=actions, grip=grip, robot=robot.name, joint_names=np.array(robot.joint_names),
                  fps=cfg.fps, task=task.name, task_text=task.text, text=layout.description(),
                  cameras=np.array([c.name for c in layout.cameras]), T_world_base=np.eye(4),
                  object_names=np.array([o.name for o in layout.objects]),
                  task_object=int(np.argmax(target)) if target.any() else -1, seed=seed, index=index)
    return arrays
