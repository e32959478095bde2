"""A simulated episode of a two-arm robot: each arm does its own scripted task on its own object, in one world.

The arms stand on the table plane facing +x, the right arm's base at ``y = -BASE_OFFSET_Y_M``, the left's at
``+BASE_OFFSET_Y_M``. The scene's objects spread over a wider workspace than one arm's (``WORKSPACE_Y_M``, at
least two objects); the right arm handles the object farthest to the right (lowest y), the left arm the one
farthest to the left, each with a task drawn from ``TASKS`` (a one-arm reach ends over the cameras' target, where
the arms would meet) and scripted in its own base frame (`h2r.sim.tasks`).

Arrays: those of a one-arm episode (`h2r.sim.episode`), with the two-arm trajectory's conventions
(`h2r.formats.bimanual_trajectory`): ``actions``, ``q``, ``qvel`` (T, nq_right + nq_left), ``joint_names``
prefixed ``right/`` and ``left/``, ``robot`` the pair's name and ``arm_robots`` (right, left); ``T_world_base``
and ``c.T_cam_base`` are the right arm's, ``T_world_base_left`` and ``c.T_cam_base_left`` the left's; ``grip``,
``task``, ``task_object`` are the right arm's and ``grip_left``, ``task_left``, ``task_object_left`` the left's;
``task_text`` says both.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from h2r.errors import H2RError
from h2r.robots.bimanual import SIDES, BimanualRobot
from h2r.sim.episode import ArmPlan, EpisodeConfig, simulate_arms
from h2r.sim.scene import ROBOT_PREFIX, SceneLayout, sample_layout
from h2r.sim.tasks import GRIP_CLOSED, TaskScripter, draw_task, script_task

BASE_OFFSET_Y_M = 0.28
WORKSPACE_Y_M = (-0.3, 0.3)
TASKS = ("push", "pick_place", "failed_grasp")


def base_poses() -> dict[str, np.ndarray]:
    """``T_world_base`` (4, 4) of each arm (right, left)."""
    out = {}
    for side, sign in zip(SIDES, (-1.0, 1.0)):
        T = np.eye(4)
        T[1, 3] = sign * BASE_OFFSET_Y_M
        out[side] = T
    return out


def in_base_frame(layout: SceneLayout, T_world_base: np.ndarray) -> SceneLayout:
    """``layout`` with its objects and camera targets in the frame of a base that ``T_world_base`` only translates."""
    shift = -np.asarray(T_world_base)[:3, 3]

    def moved(p: tuple[float, float, float]) -> tuple[float, float, float]:
        return tuple(float(v) for v in np.asarray(p) + shift)

    return dataclasses.replace(
        layout, objects=tuple(dataclasses.replace(o, pos_m=moved(o.pos_m)) for o in layout.objects),
        cameras=tuple(dataclasses.replace(c, target_m=moved(c.target_m)) for c in layout.cameras))


def bimanual_config(cfg: EpisodeConfig) -> EpisodeConfig:
    """``cfg`` for two arms: the wider workspace, at least two objects, the tasks of ``TASKS`` it allows."""
    tasks = tuple(t for t in cfg.tasks if t in TASKS)
    if not tasks:
        raise H2RError(f"two-arm episodes run the tasks {', '.join(TASKS)}; none of {', '.join(cfg.tasks)} is one")
    lo, hi = cfg.scene.n_objects
    scene = dataclasses.replace(cfg.scene, workspace_y_m=WORKSPACE_Y_M, n_objects=(max(lo, 2), max(hi, 2)))
    return dataclasses.replace(cfg, tasks=tasks, scene=scene)


def generate_bimanual_episode(pair: BimanualRobot, seed: int, index: int,
                              cfg: EpisodeConfig | None = None) -> dict[str, Any]:
    """Episode ``index`` of a two-arm dataset with master ``seed``: same arguments, bit-identical arrays."""
    cfg = bimanual_config(cfg or EpisodeConfig())
    rng = np.random.default_rng([seed, index])
    layout = sample_layout(rng, cfg.scene)
    by_y = sorted(layout.objects, key=lambda o: o.pos_m[1])
    own = {"right": by_y[0], "left": by_y[-1]}
    bases = base_poses()
    plans, tasks, grips = [], {}, {}
    for side in SIDES:
        arm, local = pair.arms[side], in_base_frame(layout, bases[side])
        k = layout.objects.index(own[side])
        task = script_task(draw_task(rng, cfg.tasks), local, rng, objects=(local.objects[k],))
        actions, grip = TaskScripter(arm).actions(task, cfg.fps, cfg.n_frames, speed=float(rng.uniform(*cfg.speed)))
        target = np.arange(len(layout.objects)) == k
        plans.append(ArmPlan(f"{ROBOT_PREFIX}{side}/", arm, bases[side], actions,
                             hold=task.grasp & (grip >= GRIP_CLOSED)[:, None] & target))
        tasks[side], grips[side] = (task, k), grip
    arrays = simulate_arms(plans, layout, cfg)
    arrays.update(
        actions=np.concatenate([p.actions for p in plans], axis=1), grip=grips["right"], grip_left=grips["left"],
        robot=pair.name, arm_robots=np.array([pair.right.name, pair.left.name]),
        joint_names=np.array([f"{side}/{n}" for side in SIDES for n in pair.arms[side].joint_names]),
        fps=cfg.fps, task=tasks["right"][0].name, task_left=tasks["left"][0].name,
        task_text=f"right arm: {tasks['right'][0].text}; left arm: {tasks['left'][0].text}",
        text=layout.description().replace("A robot arm", "Two robot arms"),
        cameras=np.array([c.name for c in layout.cameras]), T_world_base=bases["right"],
        T_world_base_left=bases["left"], object_names=np.array([o.name for o in layout.objects]),
        task_object=tasks["right"][1], task_object_left=tasks["left"][1], seed=seed, index=index)
    return arrays


def split_arms(pair: BimanualRobot, values: np.ndarray) -> dict[str, np.ndarray]:
    """Per-arm columns (right, left) of a two-arm episode's ``(T, nq_right + nq_left)`` array."""
    n_right = len(pair.right.joint_names)
    return {"right": values[..., :n_right], "left": values[..., n_right:]}
