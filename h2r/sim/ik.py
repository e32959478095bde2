"""Small damped-least-squares IK on a Pinocchio model, for scripting simulated tasks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class IKConfig:
    iterations: int = 200
    damping: float = 1e-3
    step: float = 0.8
    posture_weight: float = 1e-3
    tolerance: float = 1e-5


class GripIK:
    """Inverse kinematics of the grasp point: the midpoint of the fingertip frames, carried by ``ee_frame``."""

    def __init__(self, model: pin.Model, ee_frame: str, fingertip_frames: tuple[str, ...], arm_dof: int,
                 cfg: IKConfig | None = None):
        self.model, self.data, self.cfg, self.arm_dof = model, model.createData(), cfg or IKConfig(), arm_dof
        self.ee_id = model.getFrameId(ee_frame)
        self.tip_ids = [model.getFrameId(f) for f in fingertip_frames]
        self.knuckle_joints = [self._knuckle_joint(i) for i in self.tip_ids]

    def _knuckle_joint(self, tip_id: int) -> int:
        """The first joint after the ee on the chain to fingertip frame ``tip_id``."""
        ee_joint, j = self.model.frames[self.ee_id].parentJoint, self.model.frames[tip_id].parentJoint
        while self.model.parents[j] != ee_joint:
            j = self.model.parents[j]
        return j

    def _frames(self, q: np.ndarray) -> None:
        pin.framesForwardKinematics(self.model, self.data, q)

    def ee_pose(self, q: np.ndarray) -> np.ndarray:
        """``T_base_ee`` (4, 4)."""
        self._frames(q)
        return self.data.oMf[self.ee_id].homogeneous.copy()

    def tip_positions_ee(self, q: np.ndarray) -> np.ndarray:
        """Fingertip positions in the ee frame (F, 3)."""
        self._frames(q)
        T_ee_base = self.data.oMf[self.ee_id].inverse()
        return np.array([T_ee_base.act(self.data.oMf[i].translation) for i in self.tip_ids])

    def knuckle_positions_ee(self, q: np.ndarray) -> np.ndarray:
        """Positions (F, 3), in the ee frame, of each finger's first joint (its knuckle)."""
        self._frames(q)
        T_ee_base = self.data.oMf[self.ee_id].inverse()
        return np.array([T_ee_base.act(self.data.oMi[j].translation) for j in self.knuckle_joints])

    def grip_offset(self, q: np.ndarray) -> np.ndarray:
        """``T_ee_grip`` (4, 4): the grasp point (fingertip midpoint), with the ee orientation."""
        T = np.eye(4)
        T[:3, 3] = self.tip_positions_ee(q).mean(axis=0)
        return T

    def solve(self, T_base_grip: np.ndarray, q_seed: np.ndarray,
              T_ee_grip: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """Arm joints that put ``T_ee_grip`` (default :meth:`grip_offset` at ``q_seed``) at ``T_base_grip``;
        returns (q, final pose error)."""
        T_ee_grip = self.grip_offset(q_seed) if T_ee_grip is None else T_ee_grip
        target = pin.SE3(T_base_grip @ np.linalg.inv(T_ee_grip))
        q = q_seed.copy()
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        err_norm = np.inf
        for _ in range(self.cfg.iterations):
            self._frames(q)
            current = self.data.oMf[self.ee_id]
            err = pin.log6(current.actInv(target)).vector  # (6,) in the ee frame
            err_norm = float(np.linalg.norm(err))
            if err_norm < self.cfg.tolerance:
                break
            J = pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, pin.LOCAL)[:, :self.arm_dof]
            JJt = J @ J.T + self.cfg.damping * np.eye(6)
            dq = J.T @ np.linalg.solve(JJt, err)
            null = np.eye(self.arm_dof) - J.T @ np.linalg.solve(JJt, J)
            dq += null @ (self.cfg.posture_weight * (q_seed[:self.arm_dof] - q[:self.arm_dof]))
            q[:self.arm_dof] = np.clip(q[:self.arm_dof] + self.cfg.step * dq, lo[:self.arm_dof], hi[:self.arm_dof])
        return q, err_norm


def top_down_pose(position_m: np.ndarray, yaw: float, closing_axis_ee: np.ndarray,
                  approach_axis_ee: np.ndarray) -> np.ndarray:
    """``T_base_grip`` with the approach axis pointing down and the closing axis at ``yaw`` in the xy plane."""
    e1 = closing_axis_ee - approach_axis_ee * (closing_axis_ee @ approach_axis_ee)
    e1 /= np.linalg.norm(e1)
    e3 = approach_axis_ee / np.linalg.norm(approach_axis_ee)
    E = np.stack([e1, np.cross(e3, e1), e3], axis=1)
    w1, w3 = np.array([np.cos(yaw), np.sin(yaw), 0.0]), np.array([0.0, 0.0, -1.0])
    W = np.stack([w1, np.cross(w3, w1), w3], axis=1)
    T = np.eye(4)
    T[:3, :3] = W @ E.T
    T[:3, 3] = position_m
    return T
