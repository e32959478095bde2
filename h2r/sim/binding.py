"""The robot inside a compiled MuJoCo world: its joints, actuators and finger bodies, found by name."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from h2r.errors import H2RError


class RobotBinding:
    """Reads and writes the robot's independent joints (order of ``robot.joint_names``) in a MuJoCo world.

    ``ee_body`` is the body that carries the ee frame; ``finger_bodies`` the bodies of each finger, in the order
    of ``robot.fingertip_frames`` (the thumb first).
    """

    def __init__(self, model: mujoco.MjModel, robot: Any, prefix: str):
        self.robot, self.prefix = robot, prefix
        names = [model.joint(j).name for j in range(model.njnt)]
        missing = [n for n in robot.joint_names if prefix + n not in names]
        if missing:
            raise H2RError(f"robot {robot.name!r}: MuJoCo model lacks joints {missing}; check robot.mujoco_spec()")
        joint_ids = [model.joint(prefix + n).id for n in robot.joint_names]
        self.qpos_adr = np.array([model.jnt_qposadr[j] for j in joint_ids])
        self.qvel_adr = np.array([model.jnt_dofadr[j] for j in joint_ids])
        self.actuator_ids = np.array([self._actuator_of(model, j, n) for j, n in zip(joint_ids, robot.joint_names)])
        self.all_joints = {n[len(prefix):]: model.jnt_qposadr[model.joint(n).id]
                           for n in names if n.startswith(prefix)}
        self.ee_body = int(model.site(prefix + robot.ee_frame).bodyid[0])
        self.finger_bodies = [self._finger(model, int(model.site(prefix + f).bodyid[0]))
                              for f in robot.fingertip_frames]

    def _finger(self, model: mujoco.MjModel, tip_body: int) -> frozenset[int]:
        """Bodies of one finger: from its tip's body up to, not including, the ee's body."""
        bodies = []
        while tip_body not in (self.ee_body, 0):
            bodies.append(tip_body)
            tip_body = int(model.body_parentid[tip_body])
        return frozenset(bodies)

    @staticmethod
    def _actuator_of(model: mujoco.MjModel, joint_id: int, name: str) -> int:
        for a in range(model.nu):
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] == joint_id:
                return a
        raise H2RError(f"joint {name!r} has no position actuator in the MuJoCo model; check robot.mujoco_spec()")

    def set_state(self, data: mujoco.MjData, q: np.ndarray, qvel: np.ndarray | None = None) -> None:
        """Set every robot joint (mimic ones from ``robot.full_configuration``), velocities and targets."""
        for name, value in self.robot.full_configuration(np.asarray(q)).items():
            if name in self.all_joints:
                data.qpos[self.all_joints[name]] = value
        data.qpos[self.qpos_adr] = q
        data.qvel[self.qvel_adr] = 0.0 if qvel is None else qvel
        data.ctrl[self.actuator_ids] = q

    def q(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.qpos_adr].copy()

    def qvel(self, data: mujoco.MjData) -> np.ndarray:
        return data.qvel[self.qvel_adr].copy()

    def set_targets(self, model: mujoco.MjModel, data: mujoco.MjData, q_target: np.ndarray) -> None:
        """Position targets, clipped to the actuators' control ranges."""
        lo, hi = model.actuator_ctrlrange[self.actuator_ids].T
        limited = model.actuator_ctrllimited[self.actuator_ids].astype(bool)
        data.ctrl[self.actuator_ids] = np.where(limited, np.clip(q_target, lo, hi), q_target)


def substeps(fps: float, max_timestep_s: float = 0.002) -> tuple[int, float]:
    """(physics steps per frame, timestep) so that an integer number of steps spans one frame."""
    n = int(np.ceil(1.0 / (fps * max_timestep_s) - 1e-9))
    return n, 1.0 / (fps * n)
