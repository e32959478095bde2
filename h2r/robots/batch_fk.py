"""Forward kinematics vectorised over many configurations (numpy), for rendering whole clips.

Walks a Pinocchio model whose joints are all independent one-DoF revolute or prismatic joints
(``Robot.full_model``); tests check it against ``pinocchio.forwardKinematics``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from h2r.errors import H2RError

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def joint_axis(joint: pin.JointModel) -> tuple[str, np.ndarray]:
    """("revolute" | "prismatic", unit axis in the joint frame) of a one-DoF Pinocchio joint."""
    short = joint.shortname().removeprefix("JointModel")
    for prefix, kind in (("R", "revolute"), ("P", "prismatic")):
        if short in (f"{prefix}X", f"{prefix}Y", f"{prefix}Z"):
            return kind, np.array(_AXES[short[1]])
    if short in ("RevoluteUnaligned", "PrismaticUnaligned"):
        axis = np.asarray(joint.extract().axis, dtype=np.float64)
        return ("revolute" if short.startswith("R") else "prismatic"), axis / np.linalg.norm(axis)
    raise H2RError(f"joint type {short} is not supported; use revolute or prismatic joints")


@dataclass(frozen=True)
class BatchFK:
    """T_base_joint for every joint of ``model`` at many configurations at once."""

    parents: np.ndarray  # (J,) parent joint index (0 = base)
    T_parent_joint: np.ndarray  # (J, 4, 4) joint placements at q = 0
    axes: np.ndarray  # (J, 3)
    revolute: np.ndarray  # (J,) bool
    q_index: np.ndarray  # (J,) column of q

    @classmethod
    def from_model(cls, model: pin.Model) -> BatchFK:
        kinds, axes = zip(*(joint_axis(j) for j in model.joints[1:])) if model.njoints > 1 else ((), ())
        return cls(np.array(model.parents[1:], dtype=int),
                   np.array([model.jointPlacements[j].homogeneous for j in range(1, model.njoints)]).reshape(-1, 4, 4),
                   np.array(axes).reshape(-1, 3), np.array([k == "revolute" for k in kinds], dtype=bool),
                   np.array([j.idx_q for j in model.joints[1:]], dtype=int))

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """q (T, nq) → T_base_joint (T, njoints, 4, 4); index 0 is the base (identity)."""
        q = np.asarray(q, dtype=np.float64)
        n_frames, n_joints = len(q), len(self.parents)
        angle = q[:, self.q_index]  # (T, J)
        motion = np.broadcast_to(np.eye(4), (n_frames, n_joints, 4, 4)).copy()
        k = self.axes  # Rodrigues: R = I + sin θ K + (1 − cos θ) K²
        K = np.zeros((n_joints, 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
        K -= K.transpose(0, 2, 1)
        theta = np.where(self.revolute, angle, 0.0)[..., None, None]  # (T, J, 1, 1)
        motion[..., :3, :3] += np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)
        motion[..., :3, 3] = np.where(self.revolute, 0.0, angle)[..., None] * k
        local = self.T_parent_joint @ motion  # (T, J, 4, 4)
        out = np.empty((n_frames, n_joints + 1, 4, 4))
        out[:, 0] = np.eye(4)
        for j, parent in enumerate(self.parents):  # parents precede children in Pinocchio
            np.matmul(out[:, parent], local[:, j], out=out[:, j + 1])
        return out
