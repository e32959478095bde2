"""One simulated robot episode: scripted task, physics, camera renders and the robot-free scene.

Arrays (the DESIGN.md robot-episode contract; T frames at ``fps``):
``actions (T, nq)`` joint targets (``actions[t]`` is held from frame t to t+1), ``q``/``qvel (T, nq)``
logged joint states at frame times, ``contact (T,)`` the robot touched the scene since the previous frame,
``T_world_object (T, N, 4, 4)``, ``T_world_base (4, 4)``, and per camera ``c`` (names in ``cameras``): ``c.rgb (T, H, W, 3) uint8``, ``c.robot_mask (T, H, W) bool`` (MuJoCo segmentation
of the robot geoms), ``c.K (3, 3)``, ``c.T_world_cam (T, 4, 4)`` and ``c.T_cam_base (T, 4, 4)`` (OpenCV),
``c.static_rgb (S, H, W, 3)`` and ``c.scene_depth_m (S, H, W)`` rendered without the robot, objects at
their start poses (S = 1 for a fixed camera, T for a moving one), ``c.moving``, and ``scene_xml``: the
robot-free world as MJCF, to render the scene in any later state (``h2r.sim.context``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from h2r.sim.binding import RobotBinding, substeps
from h2r.sim.camera import SceneCameras, intrinsics
from h2r.sim.context import StaticScene
from h2r.sim.scene import (
    ROBOT_PREFIX,
    SCENE_PREFIX,
    SceneConfig,
    SceneLayout,
    build_world,
    robot_geom_ids,
    sample_layout,
)
from h2r.sim.tasks import TASKS, TaskScripter, script_task

SETTLE_S = 0.25


@dataclass(frozen=True)
class EpisodeConfig:
    """Episode length, rate, image size and the randomisation ranges."""

    fps: float = 16.0
    n_frames: int = 96
    height: int = 64
    width: int = 112
    tasks: tuple[str, ...] = TASKS
    speed: tuple[float, float] = (0.8, 1.6)
    scene: SceneConfig = field(default_factory=SceneConfig)


def _object_poses(model: mujoco.MjModel, data: mujoco.MjData, layout: SceneLayout) -> np.ndarray:
    out = np.tile(np.eye(4), (len(layout.objects), 1, 1))
    for i, obj in enumerate(layout.objects):
        body = model.body(SCENE_PREFIX + obj.name).id
        out[i, :3, :3] = data.xmat[body].reshape(3, 3)
        out[i, :3, 3] = data.xpos[body]
    return out


def _robot_contact(data: mujoco.MjData, robot_geoms: set[int]) -> bool:
    return any((int(c.geom1) in robot_geoms) != (int(c.geom2) in robot_geoms) for c in data.contact[:data.ncon])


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


def simulate_episode(robot: Any, layout: SceneLayout, actions: np.ndarray, cfg: EpisodeConfig) -> dict[str, Any]:
    """Run ``actions`` (T, nq) in the scene and record states, contacts, object poses and camera videos."""
    n_sub, timestep_s = substeps(cfg.fps)
    model = build_world(layout, robot.mujoco_spec(), cfg.height, cfg.width, timestep_s).compile()
    data = mujoco.MjData(model)
    robot_io = RobotBinding(model, robot, ROBOT_PREFIX)
    robot_io.set_state(data, actions[0])
    for _ in range(round(SETTLE_S / timestep_s)):
        mujoco.mj_step(model, data)
    geoms = robot_geom_ids(model)
    robot_geoms = set(geoms.tolist())
    cams = SceneCameras(model, [SCENE_PREFIX + c.name for c in layout.cameras], cfg.height, cfg.width)
    camera_poses = [c.poses(cfg.n_frames) for c in layout.cameras]  # each (T, 4, 4) T_world_cam
    T, names = len(actions), [c.name for c in layout.cameras]
    rec: dict[str, list] = {k: [] for k in ("q", "qvel", "contact", "T_world_object")}
    rec.update({f"{n}.{k}": [] for n in names for k in ("rgb", "robot_mask")})
    touched = _robot_contact(data, robot_geoms)
    for t in range(T):
        rec["q"].append(robot_io.q(data))
        rec["qvel"].append(robot_io.qvel(data))
        rec["contact"].append(touched)
        rec["T_world_object"].append(_object_poses(model, data, layout))
        for i, n in enumerate(names):
            rec[f"{n}.rgb"].append(cams.rgb(data, i, camera_poses[i][t]))
            rec[f"{n}.robot_mask"].append(cams.segmentation(data, i, camera_poses[i][t], geoms))
        if t + 1 < T:
            robot_io.set_targets(model, data, actions[t])
            touched = False
            for _ in range(n_sub):
                mujoco.mj_step(model, data)
                touched = touched or _robot_contact(data, robot_geoms)
    cams.close()
    out: dict[str, Any] = {k: np.asarray(v) for k, v in rec.items()}
    out["sim_timestep_s"] = timestep_s
    for path, poses in zip(layout.cameras, camera_poses):
        out[f"{path.name}.K"] = intrinsics(path.fovy, cfg.height, cfg.width)
        out[f"{path.name}.T_world_cam"] = poses
        out[f"{path.name}.T_cam_base"] = np.linalg.inv(poses)  # the base is at the world origin
        out[f"{path.name}.moving"] = path.moving
    out.update(_static_context(layout, cfg, timestep_s))
    return out


def generate_episode(robot: Any, seed: int, index: int, cfg: EpisodeConfig | None = None) -> dict[str, Any]:
    """Episode ``index`` of the dataset with master ``seed``: same arguments, bit-identical arrays."""
    cfg = cfg or EpisodeConfig()
    rng = np.random.default_rng([seed, index])
    layout = sample_layout(rng, cfg.scene)
    task = script_task(cfg.tasks[int(rng.integers(len(cfg.tasks)))], layout, rng)
    actions = TaskScripter(robot).actions(task, cfg.fps, cfg.n_frames, speed=float(rng.uniform(*cfg.speed)))
    arrays = simulate_episode(robot, layout, actions, cfg)
    arrays.update(actions=actions, robot=robot.name, joint_names=np.array(robot.joint_names), fps=cfg.fps,
                  task=task.name, task_text=task.text, text=layout.description(), cameras=np.array(
                      [c.name for c in layout.cameras]), T_world_base=np.eye(4),
                  object_names=np.array([o.name for o in layout.objects]), seed=seed, index=index)
    return arrays
