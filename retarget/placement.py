"""Robot placement: the base pose ``T_cam_base`` so that a wrist trajectory is reachable with margin.

The base stands where the human forearm came from (opposite the mean wrist → fingers direction, in the
horizontal plane), upright along ``up_cam``, at the distance and height that puts the centre of the
wrist trajectory at a comfortable point of the arm's workspace.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from retarget.errors import RetargetError
from retarget.kinematics import CasadiKinematics
from retarget.spec import RetargetSpec

UP_CAM = np.array([0.0, -1.0, 0.0])  # OpenCV camera: y points down, so "up" is -y for a level camera


@dataclass(frozen=True)
class Workspace:
    """Where the arm reaches, in the base frame: a sphere about the shoulder."""

    shoulder: np.ndarray  # (3,) base frame, metres
    reach_m: float  # largest shoulder → wrist distance seen over sampled configurations
    comfortable: np.ndarray  # (3,) base frame: where the centre of a trajectory goes


def arm_workspace(kin: CasadiKinematics, spec: RetargetSpec, samples: int = 2000, seed: int = 0) -> Workspace:
    """Estimate the arm's workspace by sampling configurations within the joint limits."""
    if not spec.has_arm:
        raise RetargetError("the robot has no arm joints, so it cannot be placed to reach a trajectory")
    position = kin.frame_position(spec.ee_frame).map(samples)
    rng = np.random.default_rng(seed)
    qs = rng.uniform(spec.q_lower, spec.q_upper, size=(samples, spec.nq))
    ee = np.array(position(qs.T)).T  # (samples, 3)
    data = kin.model.createData()
    pin.forwardKinematics(kin.model, data, spec.q_rest)
    shoulder_joint = kin.model.getJointId(spec.arm_joints[min(1, len(spec.arm_joints) - 1)])
    shoulder = np.array(data.oMi[shoulder_joint].translation)  # second arm joint: the shoulder pitch
    reach = float(np.linalg.norm(ee - shoulder, axis=1).max())
    forward = np.array([1.0, 0.0, -0.3]) / np.linalg.norm([1.0, 0.0, -0.3])
    return Workspace(shoulder=shoulder, reach_m=reach, comfortable=shoulder + 0.55 * reach * forward)


def auto_base_pose(T_cam_palm: np.ndarray, valid: np.ndarray, workspace: Workspace,
                   up_cam: np.ndarray = UP_CAM) -> np.ndarray:
    """``T_cam_base (4, 4)`` for palm poses ``(T, 4, 4)`` (camera frame); only ``valid`` frames count."""
    if not valid.any():
        raise RetargetError("no frame has a visible hand, so the robot cannot be placed; check the clip")
    up = np.asarray(up_cam, float) / np.linalg.norm(up_cam)
    reach_dir = T_cam_palm[valid, :3, 2].mean(axis=0)  # mean wrist → fingers: the arm reaches this way
    reach_dir -= reach_dir.dot(up) * up
    if np.linalg.norm(reach_dir) < 1e-6:  # fingers straight up or down: reach away from the camera
        reach_dir = np.array([0.0, 0.0, 1.0]) - up[2] * up
    x = reach_dir / np.linalg.norm(reach_dir)
    R_cam_base = np.stack([x, np.cross(up, x), up], axis=1)
    centre = T_cam_palm[valid, :3, 3].mean(axis=0)
    T = np.eye(4)
    T[:3, :3] = R_cam_base
    T[:3, 3] = centre - R_cam_base @ workspace.comfortable
    return T


def unreachable_frames(wrist_base: np.ndarray, valid: np.ndarray, workspace: Workspace,
                       margin: float = 0.95) -> np.ndarray:
    """(T,) bool: valid frames whose wrist target (base frame) lies beyond ``margin`` of the reach."""
    distance = np.linalg.norm(np.where(valid[:, None], wrist_base, 0.0) - workspace.shoulder, axis=1)
    return valid & (distance > margin * workspace.reach_m)


def pose_from_xyz_rpy(xyz_rpy: np.ndarray) -> np.ndarray:
    """A 4x4 pose from ``(x, y, z, roll, pitch, yaw)``: metres, radians, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    x, y, z, roll, pitch, yaw = np.asarray(xyz_rpy, dtype=float)
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                 [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                 [-sp, cp * sr, cp * cr]]
    T[:3, 3] = (x, y, z)
    return T
