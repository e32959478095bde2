"""The per-frame least-squares residual ``r(q, params)`` whose squared norm is the tracking objective.

Terms (each multiplied by the square root of its weight in :class:`~retarget.spec.RetargetConfig`):
wrist position (m) and orientation (``vec(R - R_target) / sqrt(2)``, ≈ rad for small errors),
palm-frame fingertip and intermediate vectors (m), thumb–finger pinch distances (m), a weak posture
term toward ``q_rest``, in per-frame mode a term toward the previous frame's ``q`` and, optionally, a
self-collision term: spheres of ``collision_radius_m`` at the fingertip and intermediate frames of
different fingers must not overlap (a squared hinge, m). Built with ``grasp=True`` it also holds the grasp
terms of :mod:`retarget.grasp`: while the hand holds the frame's object, each fingertip's signed distance to it
(m) and its offset from its contact point (m), for the fingers that touch it, the wrist position, fingertip and
pinch terms then released (weighted by ``1 - held - approach``); in every frame but those of a push the penetration
of the other points and of the palm and finger spheres (a squared hinge, m).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from retarget.grasp import PARAMS_PER_OBJECT, signed_distance_expr
from retarget.kinematics import CasadiKinematics
from retarget.spec import THUMB_TIP, RetargetConfig, RetargetSpec
from retarget.targets import HandTargets, pinch_pairs

PINCH_EPS_M2 = 1e-8  # keeps the distance differentiable at contact
PRESS_SLACK_M = 0.002  # a finger's spheres reach this much past its pad's surface (they round its box geoms)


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

    def __init__(self, kin: CasadiKinematics, spec: RetargetSpec, config: RetargetConfig, grasp: bool = False):
        self.spec, self.config, self.grasp = spec, config, grasp
        self.num_vectors = len(spec.fingertip_frames) + len(spec.intermediate_frames)
        self.pairs = pinch_pairs(spec)
        # grasp block: the object, its held flag, whether an object is known (and not pushed), the approach weight,
        # the human palm normal, one contact point per fingertip and whether that finger touches the object
        self.num_grasp = PARAMS_PER_OBJECT + 6 + 4 * len(spec.fingertip_frames) if grasp else 0
        self.num_params = 3 + 9 + 3 * self.num_vectors + 2 * len(self.pairs) + 1 + self.num_grasp + spec.nq + 1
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
        grasp = p[offset + 2 * n_pair + 1:offset + 2 * n_pair + 1 + self.num_grasp]
        q_prev, sqrt_previous = p[offset + 2 * n_pair + 1 + self.num_grasp:-1], p[-1]
        R_ee, p_ee = kin.frame_expr(spec.ee_frame)
        # while the fingertips are drawn to contacts on an object, they, not the human's wrist and finger shape, place
        # the hand (retarget.grasp): the human's hand is not the robot's
        human = 1 - grasp[PARAMS_PER_OBJECT] - grasp[PARAMS_PER_OBJECT + 2] if self.grasp else 1
        terms = []
        if spec.has_arm:
            terms.append(np.sqrt(cfg.wrist_position) * valid * human * (p_ee - wrist))
            terms.append(np.sqrt(cfg.wrist_rotation / 2) * valid * (ca.vec(R_ee) - R_target))
        frames = list(spec.fingertip_frames) + list(spec.intermediate_frames)
        positions = [kin.frame_expr(f)[1] for f in frames]
        for i, position in enumerate(positions):
            weight = cfg.fingertip if i < len(spec.fingertip_frames) else cfg.intermediate
            terms.append(np.sqrt(weight) * valid * human * (R_ee.T @ (position - p_ee) - vectors[:, i]))
        if self.pairs:
            thumb = positions[spec.fingertip_keypoints.index(THUMB_TIP)]
            for j, finger in enumerate(self.pairs):
                gap = positions[finger] - thumb
                distance = ca.sqrt(ca.dot(gap, gap) + PINCH_EPS_M2)
                terms.append(np.sqrt(cfg.pinch) * pinch_w[j] * human * (distance - pinch_m[j]))
        if cfg.self_collision > 0:
            for i, j in collision_pairs(spec):
                gap = positions[i] - positions[j]
                distance = ca.sqrt(ca.dot(gap, gap) + PINCH_EPS_M2)
                terms.append(np.sqrt(cfg.self_collision) * ca.fmax(0, 2 * cfg.collision_radius_m - distance))
        if self.grasp:
            terms += self._grasp_terms(kin, positions, grasp)
            approach = grasp[PARAMS_PER_OBJECT + 3:PARAMS_PER_OBJECT + 6]  # the human palm normal, base frame
            grasping = grasp[PARAMS_PER_OBJECT] + grasp[PARAMS_PER_OBJECT + 2]
            terms.append(np.sqrt(cfg.grasp_approach) * grasping * (R_ee @ ca.DM(spec.approach_axis) - approach))
        terms.append(np.sqrt(cfg.rest) * (q - ca.DM(spec.q_rest)))
        terms.append(sqrt_previous * (q - q_prev))
        return ca.vertcat(*terms)

    def _grasp_terms(self, kin: CasadiKinematics, positions: list[ca.SX], grasp: ca.SX) -> list[ca.SX]:
        """Fingertips onto the held object at their contact points, every other point and the palm's spheres out
        of the object."""
        cfg, F = self.config, len(self.spec.fingertip_frames)
        obj = grasp[:PARAMS_PER_OBJECT]
        held, known, approach = (grasp[PARAMS_PER_OBJECT + i] for i in range(3))
        contacts = ca.reshape(grasp[PARAMS_PER_OBJECT + 6:PARAMS_PER_OBJECT + 6 + 3 * F], 3, F)
        touching = grasp[PARAMS_PER_OBJECT + 6 + 3 * F:]
        gap = cfg.grasp_pad_m - cfg.grasp_squeeze_m
        clear = cfg.grasp_margin_m * ca.fmax(0, 1 - held - approach)  # away from a hold: a margin for tracking error
        terms = []
        for i, position in enumerate(positions):
            distance = signed_distance_expr(position, obj)
            outside = np.sqrt(cfg.grasp_avoid) * known * ca.fmax(0, cfg.collision_radius_m + clear - distance)
            if i < F:
                terms.append(np.sqrt(cfg.grasp) * held * touching[i] * (distance - gap))
                terms.append(np.sqrt(cfg.grasp_point) * (held + approach) * touching[i] * (position - contacts[:, i]))
                outside = (1 - held * touching[i]) * outside
            terms.append(outside)
        # while holding, jointed fingers' spheres may press into the object as far as the pads do, and no farther
        # (sunk deeper, the fingers would lie on it in physics rather than close round it); a gripper's rigid fingers
        # are all pad: free while holding
        if self.spec.intermediate_frames:
            fingers = (self.spec.finger_spheres, known, held * (cfg.grasp_squeeze_m + PRESS_SLACK_M))
        else:
            fingers = (self.spec.finger_spheres, known * (1 - held), 0.0)
        for spheres, weight, allowance in ((self.spec.palm_spheres, known, 0.0), fingers):
            for frame, centre, radius in spheres:
                R, p = kin.frame_expr(frame)
                distance = signed_distance_expr(p + R @ ca.DM(centre), obj)
                terms.append(np.sqrt(cfg.grasp_avoid) * weight * ca.fmax(0, radius + clear - allowance - distance))
        return terms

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
            *self._grasp_columns(targets),
            q_prev,
            np.full((T, 1), np.sqrt(previous_weight)),
        ], axis=1)
        return columns.T

    def _grasp_columns(self, targets: HandTargets) -> list[np.ndarray]:
        """The grasp block's columns ``(T, num_grasp)`` (none without grasp terms; zeros without an object)."""
        if not self.grasp:
            return []
        T, grasp = targets.num_frames, targets.grasp
        if grasp is None:
            return [np.zeros((T, self.num_grasp))]
        held, approach = grasp.held & targets.valid, grasp.approach * targets.valid
        return [grasp.object_params, held[:, None].astype(float), (targets.valid & ~grasp.pushed)[:, None].astype(float),
                approach[:, None], targets.R_base_palm[:, :, 0],
                np.where((held | (approach > 0))[:, None], grasp.contact_base.reshape(T, -1), 0.0),
                grasp.touching.astype(float)]
