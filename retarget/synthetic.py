"""Human-like keypoints made from a robot's own motion (for round-trip checks and benchmarks)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from retarget.hand_frame import WRIST, canonical_palm_keypoints
from retarget.kinematics import CasadiKinematics
from retarget.spec import RetargetSpec


def keypoints_from_robot(kin: CasadiKinematics, spec: RetargetSpec, q: np.ndarray, T_cam_base: np.ndarray,
                         side: str, scale: float = 1.0) -> np.ndarray:
    """Keypoints ``(T, 21, 3)`` (camera frame) whose retargeting at ``scale`` reproduces ``q (T, nq)``.

    The wrist is the ee frame origin, the MCPs an average palm posed like the ee frame, fingertips and
    intermediates the robot's frames shrunk about the wrist by ``scale``; other keypoints are NaN.
    """
    frames = list(spec.fingertip_frames) + list(spec.intermediate_frames)
    R_ee, p_ee = kin.frame_expr(spec.ee_frame)
    fk = ca.Function("fk", [kin.q], [ca.vec(R_ee), p_ee, ca.vertcat(*[kin.frame_expr(f)[1] for f in frames])])
    T = len(q)
    R_vec, p, points = (np.array(x).T for x in fk.map(T)(np.asarray(q).T))
    T_base_ee = np.tile(np.eye(4), (T, 1, 1))
    T_base_ee[:, :3, :3] = R_vec.reshape(T, 3, 3).transpose(0, 2, 1)
    T_base_ee[:, :3, 3] = p
    T_cam_ee = T_cam_base @ T_base_ee
    points_cam = points.reshape(T, -1, 3) @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
    keypoints = np.full((T, 21, 3), np.nan)
    keypoints[:, WRIST] = T_cam_ee[:, :3, 3]
    for index, value in canonical_palm_keypoints(T_cam_ee, side).items():
        keypoints[:, index] = value
    indices = list(spec.fingertip_keypoints) + list(spec.intermediate_keypoints)
    keypoints[:, indices] = keypoints[:, [WRIST]] + (points_cam - keypoints[:, [WRIST]]) / scale
    return keypoints


def smooth_joint_motion(spec: RetargetSpec, num_frames: int, fps: float, seed: int = 0,
                        speed_fraction: float = 0.5) -> np.ndarray:
    """``(T, nq)`` seeded sinusoids in the middle of the joint ranges, at most ``speed_fraction`` of
    the velocity limits."""
    rng = np.random.default_rng(seed)
    span = spec.q_upper - spec.q_lower
    centre = spec.q_lower + span * rng.uniform(0.35, 0.65, spec.nq)
    omega = rng.uniform(0.5, 1.5, spec.nq)  # rad/s
    amplitude = np.minimum(0.2 * span, speed_fraction * spec.v_max / omega)
    t = np.arange(num_frames)[:, None] / fps
    return centre + amplitude * np.sin(omega * t + rng.uniform(0, 2 * np.pi, spec.nq))
