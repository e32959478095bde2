"""CasADi symbolic forward kinematics built by walking a ``pinocchio.Model``.

The pip ``pin`` wheel has no ``pinocchio.casadi``, so the kinematic tree is rebuilt here in CasADi SX:
``T_world_joint[i] = T_world_joint[parent] @ jointPlacement[i] @ M_i(q)`` and
``T_world_frame = T_world_joint[frame.parentJoint] @ frame.placement``. Supported joints: revolute
(RX/RY/RZ, unaligned, unbounded), prismatic (PX/PY/PZ, unaligned) and pin 4's mimic joints, whose value
is ``scaling * q[primary] + offset`` (mimic coordinates are not part of ``q``: ``model.nq`` excludes them).
"""

from __future__ import annotations

import re
from functools import cached_property

import casadi as ca
import numpy as np
import pinocchio as pin

from retarget.errors import RetargetError

_AXES = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


def _se3(T: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    return np.array(T.rotation), np.array(T.translation)


def _rotation_about(axis: np.ndarray, c: ca.SX, s: ca.SX) -> ca.SX:
    """Rodrigues' rotation about a unit ``axis`` with cos ``c`` and sin ``s`` of the angle."""
    K = ca.SX(np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]]))
    return ca.SX.eye(3) + s * K + (1 - c) * (K @ K)


def _mimic_inner_twist(model: pin.Model, joint_id: int, mimic: pin.JointModelMimic) -> np.ndarray:
    """The constant unit twist (v, w) of a mimic joint's own motion, probed numerically.

    pin's Python bindings do not expose the joint model inside a ``JointModelMimic``; its motion at an
    inner value of 1 is ``exp(twist)``, read back from ``data.joints[joint_id].M``.
    """
    primary = model.mimicked_joints[list(model.mimicking_joints).index(joint_id)]
    q = pin.neutral(model)
    q[model.joints[primary].idx_q] = (1.0 - mimic.offset) / mimic.scaling
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    return np.array(pin.log6(data.joints[joint_id].M).vector)


def _function_name(kind: str, frame: str | int) -> str:
    return f"{kind}_" + re.sub(r"\W", "_", str(frame))


class CasadiKinematics:
    """Symbolic forward kinematics (positions, rotations, Jacobians) for every frame of a model."""

    def __init__(self, model: pin.Model):
        self.model = model
        self.nq = model.nq
        self.q = ca.SX.sym("q", model.nq)
        self._joint_poses = self._walk()

    def _joint_motion(self, joint_id: int) -> tuple[ca.SX, ca.SX]:
        """Rotation and translation of joint ``joint_id``'s own motion as functions of ``self.q``."""
        jmodel = self.model.joints[joint_id]
        name = jmodel.shortname()
        if name == "JointModelMimic":
            mimic = jmodel.extract()
            primary = self.model.mimicked_joints[list(self.model.mimicking_joints).index(joint_id)]
            value = mimic.scaling * self.q[self.model.joints[primary].idx_q] + mimic.offset
            twist = _mimic_inner_twist(self.model, joint_id, mimic)
            v, w = twist[:3], twist[3:]
            if np.linalg.norm(w) > 1e-9 and np.linalg.norm(v) < 1e-9:
                return _rotation_about(w / np.linalg.norm(w), ca.cos(value), ca.sin(value)), ca.SX.zeros(3)
            if np.linalg.norm(w) < 1e-9:
                return ca.SX.eye(3), ca.SX(v) * value
            raise RetargetError(f"mimic joint {self.model.names[joint_id]!r} is neither revolute nor "
                                "prismatic; only those can be mimicked")
        i = jmodel.idx_q
        if name in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"):
            axis = _AXES[name[-1]] if name != "JointModelRevoluteUnaligned" else np.array(jmodel.extract().axis)
            return _rotation_about(axis, ca.cos(self.q[i]), ca.sin(self.q[i])), ca.SX.zeros(3)
        if name in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
            return _rotation_about(_AXES[name[-1]], self.q[i], self.q[i + 1]), ca.SX.zeros(3)
        if name in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"):
            axis = _AXES[name[-1]] if name != "JointModelPrismaticUnaligned" else np.array(jmodel.extract().axis)
            return ca.SX.eye(3), ca.SX(axis) * self.q[i]
        raise RetargetError(f"joint {self.model.names[joint_id]!r} has unsupported type {name}; supported: "
                            "revolute (RX/RY/RZ, unaligned, unbounded), prismatic (PX/PY/PZ, unaligned), mimic")

    def _walk(self) -> list[tuple[ca.SX, ca.SX]]:
        poses: list[tuple[ca.SX, ca.SX]] = [(ca.SX.eye(3), ca.SX.zeros(3))]
        for joint_id in range(1, self.model.njoints):
            R_parent, p_parent = poses[self.model.parents[joint_id]]
            R_place, p_place = _se3(self.model.jointPlacements[joint_id])
            R_motion, p_motion = self._joint_motion(joint_id)
            R_pj = R_parent @ ca.SX(R_place)
            poses.append((R_pj @ R_motion, p_parent + R_parent @ ca.SX(p_place) + R_pj @ p_motion))
        return poses

    def frame_id(self, frame: str | int) -> int:
        """The index of ``frame`` (a name or an index) in the model; a helpful error if there is none."""
        if isinstance(frame, (int, np.integer)) and 0 <= frame < self.model.nframes:
            return int(frame)
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            names = ", ".join(f.name for f in self.model.frames)
            raise RetargetError(f"frame {frame!r} not in model {self.model.name!r}; frames: {names}")
        return self.model.getFrameId(frame)

    def frame_expr(self, frame: str | int) -> tuple[ca.SX, ca.SX]:
        """Symbolic ``(R_world_frame (3, 3), p_world_frame (3,))`` in terms of :attr:`q`."""
        f = self.model.frames[self.frame_id(frame)]
        R_joint, p_joint = self._joint_poses[f.parentJoint]
        R_place, p_place = _se3(f.placement)
        return R_joint @ ca.SX(R_place), p_joint + R_joint @ ca.SX(p_place)

    def frame_pose(self, frame: str | int) -> ca.Function:
        """``q (nq,) -> (R (3, 3), p (3,))``, the frame's pose in the model's world (base) frame."""
        R, p = self.frame_expr(frame)
        return ca.Function(_function_name("pose", frame), [self.q], [R, p], ["q"], ["R", "p"])

    def frame_position(self, frame: str | int) -> ca.Function:
        """``q (nq,) -> p (3,)`` in the base frame."""
        return ca.Function(_function_name("position", frame), [self.q], [self.frame_expr(frame)[1]], ["q"], ["p"])

    def frame_jacobian(self, frame: str | int) -> ca.Function:
        """``q -> J (6, nq)``: linear then angular velocity of the frame, both in base axes.

        This is Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian; angular columns are
        ``vee(dR/dq_k @ R^T)``.
        """
        R, p = self.frame_expr(frame)
        J_lin = ca.jacobian(p, self.q)
        cols = []
        for k in range(self.nq):
            dR = ca.reshape(ca.jacobian(ca.vec(R), self.q[k]), 3, 3)
            W = dR @ R.T
            cols.append(ca.vertcat(W[2, 1], W[0, 2], W[1, 0]))
        J_ang = ca.horzcat(*cols) if cols else ca.SX(3, 0)
        return ca.Function(_function_name("jacobian", frame), [self.q], [ca.vertcat(J_lin, J_ang)], ["q"], ["J"])

    @cached_property
    def frame_names(self) -> tuple[str, ...]:
        """Names of all frames of the model, in model order."""
        return tuple(f.name for f in self.model.frames)
