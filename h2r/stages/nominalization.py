"""Nominalization (the paper's ``Φ_R``): the motion an action sequence produces through the robot's own controller,
scene-free.

The actions are replayed from the clip-start state in a robot-only MuJoCo world (no table, no objects),
with the same actuators, limits and physics step as the robot's episodes. In free space the result agrees
with the logged states; where the robot touched the scene the two differ.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from h2r.formats.trajectory import Trajectory
from h2r.robots import Robot, load_robot
from h2r.sim.binding import RobotBinding, substeps
from h2r.sim.scene import ROBOT_PREFIX, attach_robot

SIGNALS = ("nominal", "raw", "logged")  # robot signals a clip can be rendered from


def robot_only_model(robot: Any, timestep_s: float) -> mujoco.MjModel:
    """The robot alone in an empty world (gravity on), names prefixed ``robot/`` as in the scenes."""
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep_s
    attach_robot(spec, robot.mujoco_spec())
    return spec.compile()


def nominal_trajectory(robot: Any, actions: np.ndarray, fps: float, q_start: np.ndarray,
                       qvel_start: np.ndarray | None = None, timestep_s: float | None = None) -> np.ndarray:
    """Joint states (T, nq) at frame times when ``actions`` (T, nq) are replayed from ``q_start``.

    ``actions[t]`` is the target held from frame t to frame t+1; the result's first row is ``q_start``.
    ``timestep_s`` defaults to the simulator's own (the largest step <= 2 ms that divides a frame).
    """
    dt = timestep_s or substeps(fps)[1]
    n_sub = round(1.0 / (fps * dt))
    model = robot_only_model(robot, dt)
    data = mujoco.MjData(model)
    robot_io = RobotBinding(model, robot, ROBOT_PREFIX)
    robot_io.set_state(data, q_start, qvel_start)
    mujoco.mj_forward(model, data)
    out = np.empty((len(actions), len(robot.joint_names)))
    for t in range(len(actions)):
        out[t] = robot_io.q(data)
        if t + 1 < len(actions):
            robot_io.set_targets(model, data, actions[t])
            for _ in range(n_sub):
                mujoco.mj_step(model, data)
    return out


def raw_trajectory(robot: Any, actions: np.ndarray) -> np.ndarray:
    """The targets themselves, clipped to the joint limits (the paper's raw-action ablation)."""
    return np.clip(actions, robot.q_lower, robot.q_upper)


def nominalize_stage(trajectory: Trajectory, robot: Robot | None = None) -> tuple[Trajectory, dict[str, Any]]:
    """Replay the joint targets through the robot-only controller: a physically trackable trajectory.

    ``robot`` is the trajectory's robot when the caller has it (default: looked up)."""
    robot = robot or load_robot(trajectory.robot)
    q = nominal_trajectory(robot, trajectory.q, trajectory.fps, trajectory.q[0])
    deviation = np.abs(q - trajectory.q)
    report = {"max_deviation_rad": float(deviation.max()), "mean_deviation_rad": float(deviation.mean())}
    return dataclasses.replace(trajectory, q=q), report
