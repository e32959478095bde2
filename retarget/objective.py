"""The per-frame least-squares residual ``r(q, params)`` whose squared norm is the tracking objective.

Terms (each multiplied by the square root of its weight in :class:`~retarget.spec.RetargetConfig`):
wrist position (m) and orientation (``vec(R - R_target) / sqrt(2)``, ≈ rad for small errors),
palm-frame fingertip and intermediate vectors (m), thumb–finger pinch distances (m), a weak posture
term toward ``q_rest``, in per-frame mode a term toward the previous frame's ``q`` and, optionally, a
self-collision term: spheres of ``collision_radius_m`` at the fingertip and intermediate frames of
different fingers must not overlap (a squared hinge, m).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from retarget.kinematics import CasadiKinematics
from retarget.spec import THUMB_TIP, RetargetConfig, RetargetSpec
from retarget.targets import HandTargets, pinch_pairs

PINCH_EPS_M2 = 1e-8  # keeps the distance differentiable at contact


def finger_of(keypoint: int) -> int:
    """0 thumb, 1 index, 2 middle, 3 ring, 4 little (MediaPipe keypoints 1–20)."""
    return (keypoint - 1) // 4


def collision_pairs(spec: RetargetSpec) -> list[tuple[int, int]]:
    """Pairs of fingertip/intermediate frames (indices into fingertips + intermediates) on different
    fingers, except thumb tip–fingertip pairs, which pinch on purpose."""
    keypoints = list(spec.fingertip_keypoints) + list(spec.intermediate_keypoints)
    pairs = []
    for i in range(len(keypoints)):
        for j in range(i + 1, len(keypoints)):
            a, b = keypoints[i], keypoints[j]
            pinch = THUMB_TIP in (a, b) and {a, b} <= set(spec.fingertip_keypoints)
            if finger_of(a) != finger_of(b) and not pinch:
                pairs.append((i, j))
    return pairs


class FrameObjective:
    """Builds the residual for one frame; the parameters pack one frame's targets (see :meth:`params`)."""

    def __init__(self, kin: CasadiKinematics, spec: RetargetSpec, config: RetargetConfig):
        self.spec, self.config = spec, config
        self.num_vectors = len(spec.fingertip_frames) + len(spec.intermediate_frames)
        self.pairs = pinch_pairs(spec)
        self.num_params = 3 + 9 + 3 * self.num_vectors + 2 * len(self.pairs) + 1 + spec.nq + 1
        q = kin.q
        p = ca.SX.sym("params", self.num_params)
        self.residual = ca.Function("residual", [q, p], [self._residual(kin, q, p)], ["q", "params"], ["r"])
        self.num_residuals = self.residual.size1_out(0)
        J = ca.jacobian(self.residual(q, p), q)
        # Gauss–Newton Hessian of |r|² (positive semi-definite; IPOPT needs no inertia correction).
        self.gauss_newton = ca.Function("gauss_newton", [q, p], [2 * J.T @ J], ["q", "params"], ["H"])

    def _residual(self, kin: CasadiKinematics, q: ca.SX, p: ca.SX) -> ca.SX:
        spec, cfg = self.spec, self.config
        n_vec, n_pair = self.num_vectors, len(self.pairs)
        wrist, R_target = p[0:3], p[3:12]
        vectors = ca.reshape(p[12:12 + 3 * n_vec], 3, n_vec)
        offset = 12 + 3 * n_vec
        pinch_m, pinch_w = p[offset:offset + n_pair], p[offset + n_pair:offset + 2 * n_pair]
        valid = p[offset + 2 * n_pair]
        q_prev, sqrt_previous = p[offset + 2 * n_pair + 1:-1], p[-1]
        R_ee, p_ee = kin.frame_expr(spec.ee_frame)
        terms = []
        if spec.has_arm:
            terms.append(np.sqrt(cfg.wrist_position) * valid * (p_ee - wrist))
            terms.append(np.sqrt(cfg.wrist_rotation / 2) * valid * (ca.vec(R_ee) - R_target))
        frames = list(spec.fingertip_frames) + list(spec.intermediate_frames)
        positions = [kin.frame_expr(f)[1] for f in frames]
        for i, position in enumerate(positions):
            weight = cfg.fingertip if i < len(spec.fingertip_frames) else cfg.intermediate
            terms.append(np.sqrt(weight) * valid * (R_ee.T @ (position - p_ee) - vectors[:, i]))
        if self.pairs:
            thumb = positions[spec.fingertip_keypoints.index(THUMB_TIP)]
            for j, finger in enumerate(self.pairs):
                gap = positions[finger] - thumb
                distance = ca.sqrt(ca.dot(gap, gap) + PINCH_EPS_M2)
                terms.append(np.sqrt(cfg.pinch) * pinch_w[j] * (distance - pinch_m[j]))
        if cfg.self_collision > 0:
            for i, j in collision_pairs(spec):
                gap = positions[i] - positions[j]
                distance = ca.sqrt(ca.dot(gap, gap) + PINCH_EPS_M2)
                terms.append(np.sqrt(cfg.self_collision) * ca.fmax(0, 2 * cfg.collision_radius_m - distance))
        terms.append(np.sqrt(cfg.rest) * (q - ca.DM(spec.q_rest)))
        terms.append(sqrt_previous * (q - q_prev))
        return ca.vertcat(*terms)

    def params(self, targets: HandTargets, q_prev: np.ndarray | None = None,
               previous_weight: float = 0.0) -> np.ndarray:
        """``(num_params, T)`` parameter columns, one per frame of ``targets``."""
        T = targets.num_frames
        q_prev = np.zeros((T, self.spec.nq)) if q_prev is None else np.broadcast_to(q_prev, (T, self.spec.nq))
        columns = np.concatenate([
            targets.wrist_base,
            targets.R_base_palm.transpose(0, 2, 1).reshape(T, 9),  # column-major, like ca.vec
            targets.vectors_palm.reshape(T, -1),  # vector i at 3i..3i+2, like ca.reshape(., 3, n)
            targets.pinch_m,
            targets.pinch_weight,
            targets.valid[:, None].astype(float),
            q_prev,
            np.full((T, 1), np.sqrt(previous_weight)),
        ], axis=1)
        return columns.T
