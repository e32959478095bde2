"""Robot placement: the base pose ``T_cam_base`` so that a wrist trajectory is reachable with margin.

The base stands upright along ``up_cam``; its yaw and position make the arm's rest posture
(``RetargetSpec.q_rest``, joints away from their limits) hold the wrist at the trajectory's mean palm
pose, as closely as a rotation about the up axis allows. The motion then stays near the middle of the
joint ranges.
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
    """Where the arm reaches, in the base frame: a sphere about the shoulder, and the rest pose."""

    shoulder: np.ndarray  # (3,) base frame, metres
    reach_m: float  # largest shoulder → wrist distance seen over sampled configurations
    T_base_ee_rest: np.ndarray  # (4, 4) the ee frame at q_rest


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
    T_rest = pin.updateFramePlacement(kin.model, data, kin.frame_id(spec.ee_frame)).homogeneous
    return Workspace(shoulder=shoulder, reach_m=reach, T_base_ee_rest=np.array(T_rest))


def _level_frame(up: np.ndarray) -> np.ndarray:
    """A rotation (camera frame) whose z axis is ``up``."""
    x = np.cross([0.0, 0.0, 1.0], up) if abs(up[2]) < 0.9 else np.cross([1.0, 0.0, 0.0], up)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(up, x), up], axis=1)


def candidate_base_poses(T_cam_palm: np.ndarray, valid: np.ndarray, workspace: Workspace,
                         up_cam: np.ndarray = UP_CAM, table_height_m: float | None = None,
                         num_yaws: int = 8) -> np.ndarray:
    """``(num_yaws, 4, 4)`` base poses: the rest-aligned yaw first, then yaws turned by 2π k / num_yaws.

    With ``table_height_m`` (``up_cam · p`` on the table) each base is lowered or raised onto the table.
    """
    T_aligned = auto_base_pose(T_cam_palm, valid, workspace, up_cam)
    candidates = [T_aligned]
    for k in range(1, num_yaws):
        c, s = np.cos(2 * np.pi * k / num_yaws), np.sin(2 * np.pi * k / num_yaws)
        R = T_aligned[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        wrists = T_cam_palm[valid, :3, 3] @ R
        offset = workspace.T_base_ee_rest[:3, 3] - wrists.mean(axis=0)
        offset += _pull_within_reach(wrists + offset, workspace)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, -R @ offset
        candidates.append(T)
    candidates = np.array(candidates)
    if table_height_m is not None:
        up = np.asarray(up_cam, float) / np.linalg.norm(up_cam)
        candidates[:, :3, 3] -= np.outer(candidates[:, :3, 3] @ up - table_height_m, up)
    return candidates


def auto_base_pose(T_cam_palm: np.ndarray, valid: np.ndarray, workspace: Workspace,
                   up_cam: np.ndarray = UP_CAM) -> np.ndarray:
    """``T_cam_base (4, 4)`` for palm poses ``(T, 4, 4)`` (camera frame); only ``valid`` frames count."""
    if not valid.any():
        raise RetargetError("no frame has a visible hand, so the robot cannot be placed; check the clip")
    U, _, Vt = np.linalg.svd(T_cam_palm[valid, :3, :3].mean(axis=0))
    R_mean = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt  # chordal mean of the palm rotations
    A = _level_frame(np.asarray(up_cam, float) / np.linalg.norm(up_cam))
    R_rest = workspace.T_base_ee_rest[:3, :3]
    M = R_rest @ R_mean.T @ A  # maximise trace(Rz(yaw) M) for R_cam_base = A Rz(yaw)
    yaw = np.arctan2(M[0, 1] - M[1, 0], M[0, 0] + M[1, 1])
    c, s = np.cos(yaw), np.sin(yaw)
    R_cam_base = A @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    wrists = T_cam_palm[valid, :3, 3] @ R_cam_base  # base axes, origin still unknown
    offset = workspace.T_base_ee_rest[:3, 3] - wrists.mean(axis=0)  # mean wrist at the rest pose
    offset += _pull_within_reach(wrists + offset, workspace)
    T = np.eye(4)
    T[:3, :3] = R_cam_base
    T[:3, 3] = -R_cam_base @ offset
    return T


def _pull_within_reach(wrist_base: np.ndarray, workspace: Workspace, fraction: float = 0.8) -> np.ndarray:
    """The smallest shift toward the shoulder that brings every wrist within ``fraction`` of the reach."""
    centre = wrist_base.mean(axis=0) - workspace.shoulder
    direction = centre / max(np.linalg.norm(centre), 1e-9)
    shifts = np.linspace(0.0, np.linalg.norm(centre), 41)
    worst = [np.linalg.norm(wrist_base - s * direction - workspace.shoulder, axis=1).max() for s in shifts]
    inside = np.flatnonzero(np.array(worst) <= fraction * workspace.reach_m)
    return -direction * shifts[inside[0] if len(inside) else int(np.argmin(worst))]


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


def table_plane(depth_m: np.ndarray, K: np.ndarray, mask: np.ndarray | None = None, samples: int = 4000,
                iterations: int = 200, inlier_m: float = 0.01, seed: int = 0) -> tuple[np.ndarray, float]:
    """``(up (3,), height_m)``: the dominant plane (a table) of a depth image, ``up · p = height_m`` on it.

    ``up`` (camera frame) is the plane normal pointing toward the camera, which is up for a table seen
    from above.

    ``depth_m`` (H, W) metres, 0 or NaN invalid; ``mask`` (H, W) True where pixels may be used (e.g. not
    the hand). RANSAC on back-projected points, refined by least squares on the inliers; the normal
    points toward the camera, which is up for a table seen from above.
    """
    valid = np.isfinite(depth_m) & (depth_m > 0)
    if mask is not None:
        valid &= mask
    v, u = np.nonzero(valid)
    if len(u) < 3:
        raise RetargetError("the depth image has too few valid pixels to find a table plane")
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(u), size=min(samples, len(u)), replace=False)
    z = depth_m[v[pick], u[pick]]
    points = np.stack([(u[pick] - K[0, 2]) * z / K[0, 0], (v[pick] - K[1, 2]) * z / K[1, 1], z], axis=1)
    best = np.zeros(len(points), dtype=bool)
    for _ in range(iterations):
        a, b, c = points[rng.choice(len(points), 3, replace=False)]
        normal = np.cross(b - a, c - a)
        if np.linalg.norm(normal) < 1e-12:
            continue
        normal /= np.linalg.norm(normal)
        inliers = np.abs((points - a) @ normal) < inlier_m
        if inliers.sum() > best.sum():
            best = inliers
    if best.sum() < 3:
        raise RetargetError("no plane found in the depth image; pass the base pose explicitly")
    inlier_points = points[best]
    centre = inlier_points.mean(axis=0)
    normal = np.linalg.svd(inlier_points - centre, full_matrices=False)[2][2]
    up = normal if normal @ centre < 0 else -normal
    return up, float(up @ centre)
