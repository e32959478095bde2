"""Two arms, two hands: both arms retargeted in one whole-clip problem that keeps the arms apart.

Each arm keeps its own :class:`~retarget.retargeter.Retargeter` (its hand's observation, placement, targets,
per-frame residual and report). The pair's residual per frame is the right arm's residual, the left arm's, and
an arm-arm clearance term: each arm is a set of capsules (:func:`body_capsules`: ``link_radius_m`` capsules on
the segments between its arm joints' origins, from the base to the palm; its spec's palm spheres; a
``finger_radius_m`` capsule from the wrist to each fingertip), and for every pair of capsules of different arms
``sqrt(clearance) · max(0, min_distance_m + margin_m − d)``, ``d`` the gap between the two capsules' surfaces
(m). The same per-frame and trajectory solvers as one arm's solve it, joint limits and velocity limits hard.
The right arm's base frame is the pair's frame; the left base is posed in it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from retarget.errors import RetargetError
from retarget.kinematics import CasadiKinematics
from retarget.objective import PINCH_EPS_M2, FrameObjective
from retarget.per_frame import PerFrameSolver
from retarget.placement import UP_CAM
from retarget.report import summary
from retarget.retargeter import MODES, ObservedHand, Retargeter, placement_frames
from retarget.spec import SIDES, RetargetSpec
from retarget.targets import HandTargets
from retarget.trajectory import SOLVED, TrajectorySolver

MAX_ROUNDS = 3  # solves of a clip, each adding the capsule pairs the last one brought too close
Capsule = tuple[str, tuple[float, float, float], str, tuple[float, float, float], float]
# (frame of one end, that end in it (m), frame of the other end, that end in it (m), radius (m)); a sphere when
# both ends are the same point


@dataclass(frozen=True)
class BimanualConfig:
    """How far apart the two arms stay and how their bodies are approximated."""

    min_distance_m: float = 0.02  # required gap between the two arms' capsules in every frame
    margin_m: float = 0.015  # the clearance term acts from min_distance_m + margin_m, so solutions clear it
    clearance: float = 1e6  # per m² of gap below min_distance_m + margin_m
    link_radius_m: float = 0.06  # arm link capsules (a Panda link is some 0.12 m across)
    finger_radius_m: float = 0.015  # wrist → fingertip capsules
    activation_m: float = 0.10  # clearance terms for the capsule pairs this close in the arms' own solutions

    def __post_init__(self) -> None:
        for name in ("min_distance_m", "margin_m", "clearance", "activation_m"):
            if getattr(self, name) < 0:
                raise RetargetError(f"BimanualConfig.{name} must be >= 0")
        for name in ("link_radius_m", "finger_radius_m"):
            if not getattr(self, name) > 0:
                raise RetargetError(f"BimanualConfig.{name} must be positive")


def body_capsules(kin: CasadiKinematics, spec: RetargetSpec, config: BimanualConfig) -> tuple[Capsule, ...]:
    """Capsules covering one arm and its hand (see the module docstring), their ends in frames of ``kin.model``."""
    model = kin.model
    segments = []  # (frame the segment is fixed in: its start's, its end in that frame)
    for name in spec.arm_joints:
        joint = model.getJointId(name)
        segments.append((model.names[model.parents[joint]], model.jointPlacements[joint].translation))
    ee = model.frames[kin.frame_id(spec.ee_frame)]
    segments.append((model.names[ee.parentJoint], ee.placement.translation))
    origin = (0.0, 0.0, 0.0)
    capsules: list[Capsule] = [(frame, origin, frame, tuple(map(float, end)), config.link_radius_m)
                               for frame, end in segments if np.linalg.norm(end) > 1e-6]
    capsules += [(frame, tuple(map(float, centre)), frame, tuple(map(float, centre)), float(radius))
                 for frame, centre, radius in spec.palm_spheres]
    capsules += [(spec.ee_frame, origin, tip, origin, config.finger_radius_m) for tip in spec.fingertip_frames]
    return tuple(capsules)


def _capsule_ends(kin: CasadiKinematics, capsules: tuple[Capsule, ...]) -> ca.Function:
    """``q -> (starts (3, C), ends (3, C))`` in the arm's base frame."""
    ends = []
    for frame_a, a, frame_b, b, _ in capsules:
        for frame, point in ((frame_a, a), (frame_b, b)):
            R, p = kin.frame_expr(frame)
            ends.append(p + R @ ca.DM(point))
    return ca.Function("capsule_ends", [kin.q], [ca.horzcat(*ends[0::2]), ca.horzcat(*ends[1::2])])


def _is_sphere(capsule: Capsule) -> bool:
    return capsule[0] == capsule[2] and capsule[1] == capsule[3]


def _clamp(x: ca.SX) -> ca.SX:
    return ca.fmin(ca.fmax(x, 0.0), 1.0)


def segment_distance(p1: ca.SX, q1: ca.SX, p2: ca.SX, q2: ca.SX, point1: bool, point2: bool) -> ca.SX:
    """Distance between segments ``p1 q1`` and ``p2 q2`` (3-vectors); ``point1``/``point2``: that segment is a
    point. The closest points of Ericson's *Real-Time Collision Detection* (5.1.9), parallel segments included."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = ca.dot(d1, d1), ca.dot(d2, d2), ca.dot(d2, r)
    if point1 and point2:
        s, t = 0, 0
    elif point1:
        s, t = 0, _clamp(f / e)
    elif point2:
        s, t = _clamp(-ca.dot(d1, r) / a), 0
    else:
        b, c = ca.dot(d1, d2), ca.dot(d1, r)
        denom = a * e - b * b  # >= 0, 0 when parallel
        s0 = ca.if_else(denom > 1e-9 * a * e, _clamp((b * f - c * e) / (denom + 1e-30)), 0.0)
        t0 = (b * s0 + f) / e
        s = ca.if_else(t0 < 0, _clamp(-c / a), ca.if_else(t0 > 1, _clamp((b - c) / a), s0))
        t = _clamp(t0)
    gap = p1 + d1 * s - p2 - d2 * t
    return ca.sqrt(ca.dot(gap, gap) + PINCH_EPS_M2)


@dataclass(frozen=True)
class PairLimits:
    """The pair's joints for the solvers: the right arm's ``q`` then the left arm's."""

    q_lower: np.ndarray  # (nq,)
    q_upper: np.ndarray
    v_max: np.ndarray
    q_rest: np.ndarray
    arm_joints: tuple[str, ...]  # every joint: the first-frame tie-break compares whole configurations

    @property
    def nq(self) -> int:
        return len(self.q_lower)


@dataclass(frozen=True)
class PairTargets:
    """Both hands' targets, each in its arm's base frame, and where the left base stands."""

    right: HandTargets
    left: HandTargets
    T_right_left: np.ndarray  # (4, 4) the left arm's base in the right arm's base frame

    @property
    def num_frames(self) -> int:
        return self.right.num_frames

    @property
    def valid(self) -> np.ndarray:
        """(T,) frames where either hand is seen."""
        return self.right.valid | self.left.valid


class ArmPairGeometry:
    """Both arms' capsules and the gaps between them (m, surface to surface)."""

    def __init__(self, right: Retargeter, left: Retargeter, config: BimanualConfig):
        self.capsules = (body_capsules(right.kin, right.spec, config), body_capsules(left.kin, left.spec, config))
        self._ends = (_capsule_ends(right.kin, self.capsules[0]), _capsule_ends(left.kin, self.capsules[1]))
        self.nq_right = right.spec.nq
        self.all_pairs = tuple((i, j) for i in range(len(self.capsules[0])) for j in range(len(self.capsules[1])))
        q = ca.SX.sym("q", right.spec.nq + left.spec.nq)
        pose = ca.SX.sym("T_right_left", 12)
        self._all = ca.Function("arm_gaps", [q, pose], [self.gaps(q, pose, self.all_pairs)], ["q", "pose"], ["gaps"])

    def gaps(self, q: ca.SX, pose: ca.SX, pairs: tuple[tuple[int, int], ...]) -> ca.SX:
        """``(len(pairs),)`` gaps between right capsule ``i`` and left capsule ``j`` of each pair; ``q`` both arms'
        joints, ``pose`` the left base in the right base frame packed by :func:`_packed`."""
        R, t = ca.reshape(pose[:9], 3, 3), pose[9:12]
        starts_r, ends_r = self._ends[0](q[:self.nq_right])
        starts_l, ends_l = (R @ x + ca.repmat(t, 1, x.shape[1]) for x in self._ends[1](q[self.nq_right:]))
        gaps = []
        for i, j in pairs:
            right, left = self.capsules[0][i], self.capsules[1][j]
            distance = segment_distance(starts_r[:, i], ends_r[:, i], starts_l[:, j], ends_l[:, j],
                                        _is_sphere(right), _is_sphere(left))
            gaps.append(distance - right[4] - left[4])
        return ca.vertcat(*gaps) if gaps else ca.SX(0, 1)

    def all_gaps(self, q: np.ndarray, T_right_left: np.ndarray) -> np.ndarray:
        """``(T, len(all_pairs))`` gaps of every pair of capsules in each frame of ``q (T, nq_right + nq_left)``."""
        return np.array(self._all.map(len(q))(np.asarray(q).T, _packed(T_right_left))).T


class PairObjective:
    """The pair's per-frame residual (clearance terms for ``pairs`` of capsules), with the interface the
    per-frame and trajectory solvers use."""

    def __init__(self, right: Retargeter, left: Retargeter, geometry: ArmPairGeometry, config: BimanualConfig,
                 pairs: tuple[tuple[int, int], ...]):
        self.arms = (right.objective, left.objective)
        self.geometry, self.bimanual, self.pairs = geometry, config, pairs
        self.config = right.config  # solver settings (acceleration, iterations, windows) of the pair
        specs = (right.spec, left.spec)
        self.spec = PairLimits(*(np.concatenate([getattr(s, n) for s in specs]) for n in
                                 ("q_lower", "q_upper", "v_max", "q_rest")),
                               arm_joints=tuple(f"{side}/{j}" for side, s in zip(SIDES, specs) for j in s.joint_names))
        self.nq_arms = (right.spec.nq, left.spec.nq)
        self.num_heads = tuple(o.num_params - s.nq - 1 for o, s in zip(self.arms, specs))  # params before q_prev
        self.num_params = sum(self.num_heads) + 12 + self.spec.nq + 1
        q = ca.SX.sym("q", self.spec.nq)
        p = ca.SX.sym("params", self.num_params)
        self.residual = ca.Function("pair_residual", [q, p], [self._residual(q, p)], ["q", "params"], ["r"])
        self.num_residuals = self.residual.size1_out(0)
        J = ca.jacobian(self.residual(q, p), q)
        self.gauss_newton = ca.Function("pair_gauss_newton", [q, p], [2 * J.T @ J], ["q", "params"], ["H"])

    def _residual(self, q: ca.SX, p: ca.SX) -> ca.SX:
        (nq_r, nq_l), (head_r, head_l) = self.nq_arms, self.num_heads
        q_prev, sqrt_previous = p[-1 - self.spec.nq:-1], p[-1]
        r_right = self.arms[0].residual(q[:nq_r], ca.vertcat(p[:head_r], q_prev[:nq_r], sqrt_previous))
        r_left = self.arms[1].residual(q[nq_r:], ca.vertcat(p[head_r:head_r + head_l], q_prev[nq_r:], sqrt_previous))
        cfg = self.bimanual
        gaps = self.geometry.gaps(q, p[head_r + head_l:head_r + head_l + 12], self.pairs)
        shortfall = ca.fmax(0, cfg.min_distance_m + cfg.margin_m - gaps)
        return ca.vertcat(r_right, r_left, np.sqrt(cfg.clearance) * shortfall)

    def params(self, targets: PairTargets, q_prev: np.ndarray | None = None,
               previous_weight: float = 0.0) -> np.ndarray:
        """``(num_params, T)`` parameter columns, one per frame."""
        T = targets.num_frames
        heads = [o.params(t)[:h] for o, t, h in zip(self.arms, (targets.right, targets.left), self.num_heads)]
        q_prev = np.zeros((T, self.spec.nq)) if q_prev is None else np.broadcast_to(q_prev, (T, self.spec.nq))
        return np.concatenate([*heads, np.tile(_packed(targets.T_right_left)[:, None], (1, T)), q_prev.T,
                               np.full((1, T), np.sqrt(previous_weight))], axis=0)


def _packed(T_right_left: np.ndarray) -> np.ndarray:
    """(12,) the rotation column-major (as ``ca.reshape`` reads it), then the translation."""
    return np.concatenate([T_right_left[:3, :3].T.ravel(), T_right_left[:3, 3]])


@dataclass(frozen=True)
class BimanualResult:
    """Both arms' joint trajectories, their base poses and the report (per arm, and the arms' gap)."""

    q: dict[str, np.ndarray]  # side -> (T, nq of that arm)
    T_cam_base: dict[str, np.ndarray]  # side -> (4, 4)
    report: dict


def _pose_in(T_cam_a: np.ndarray, T_cam_b: np.ndarray) -> np.ndarray:
    return np.linalg.inv(T_cam_a) @ T_cam_b


class BimanualRetargeter:
    """Retargets two-hand clips onto a right and a left arm (each a one-arm :class:`Retargeter`).

    The clearance terms cover the pairs of capsules that come within ``activation_m`` of each other in the arms'
    own (clearance-free) per-frame solutions; a pair that the solution brings closer than ``min_distance_m +
    margin_m`` joins them and the clip is solved again (at most ``MAX_ROUNDS`` times). One solver is built and
    kept per set of pairs.
    """

    def __init__(self, right: Retargeter, left: Retargeter, config: BimanualConfig = BimanualConfig()):
        for side, arm in (("right", right), ("left", left)):
            if not arm.spec.has_arm:
                raise RetargetError(f"the {side} robot has no arm joints; a bimanual robot needs two arms")
            if arm.spec.side not in (side, None):
                raise RetargetError(f"the {side} arm carries a {arm.spec.side} hand; give it a {side} hand or a "
                                    "gripper")
        self.arms = {"right": right, "left": left}
        self.config = config
        self.geometry = ArmPairGeometry(right, left, config)
        self._solvers: dict[tuple, tuple[PerFrameSolver, TrajectorySolver]] = {}

    def solvers(self, pairs: tuple[tuple[int, int], ...]) -> tuple[PerFrameSolver, TrajectorySolver]:
        """The pair's per-frame and trajectory solvers with clearance terms for ``pairs`` (built on first use)."""
        if pairs not in self._solvers:
            objective = PairObjective(self.arms["right"], self.arms["left"], self.geometry, self.config, pairs)
            per_frame = PerFrameSolver(objective)
            self._solvers[pairs] = per_frame, TrajectorySolver(objective, per_frame)
        return self._solvers[pairs]

    def min_gaps(self, q: np.ndarray, T_right_left: np.ndarray) -> np.ndarray:
        """(T,) the smallest gap (m) between the two arms' capsules in each frame of ``q (T, nq_right + nq_left)``."""
        return self.geometry.all_gaps(q, T_right_left).min(axis=1)

    def retarget(self, hands: dict[str, np.ndarray], fps: float,
                 T_cam_base: dict[str, np.ndarray] | None = None, mode: str = "trajectory",
                 up_cam: np.ndarray = UP_CAM, table_height_m: float | None = None) -> BimanualResult:
        """Retarget ``hands`` ``{"right": (T, 21, 3), "left": (T, 21, 3)}`` (camera frame, metres, NaN = unseen).

        ``T_cam_base`` ``{"right": (4, 4), "left": (4, 4)}`` places the arms; None places both on one plane
        (``table_height_m`` along ``up_cam`` if given), each where its hand's path is reachable, the pair of
        candidate poses with the lowest quick-fit cost whose arms clear each other at rest.
        """
        if mode not in MODES:
            raise RetargetError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
        if sorted(hands) != sorted(SIDES):
            raise RetargetError(f"a bimanual retarget needs a right and a left hand, got {', '.join(hands) or 'none'}")
        if len(hands["right"]) != len(hands["left"]):
            raise RetargetError(f"the hands have {len(hands['right'])} and {len(hands['left'])} frames; they must "
                                "have one row per frame each")
        if T_cam_base is not None and sorted(T_cam_base) != sorted(SIDES):
            raise RetargetError("T_cam_base needs one base pose per arm: {'right': (4, 4), 'left': (4, 4)}")
        start = time.perf_counter()
        observed = {side: arm.observe(hands[side], fps, side) for side, arm in self.arms.items()}
        if T_cam_base is None:
            T_cam_base = self.place(observed, up_cam, table_height_m)
        T_cam_base = {side: arm._base_pose(observed[side], T_cam_base[side]) for side, arm in self.arms.items()}
        per_arm = {side: arm.targets(observed[side], T_cam_base[side]) for side, arm in self.arms.items()}
        targets = PairTargets(per_arm["right"][0], per_arm["left"][0], _pose_in(T_cam_base["right"],
                                                                               T_cam_base["left"]))
        q, ipopt, pairs = self._solve(targets, fps, mode)
        solve_time_s = time.perf_counter() - start
        warnings = []
        if ipopt is not None and ipopt["status"] not in SOLVED:
            warnings.append(f"IPOPT did not converge ({ipopt['status']}); the result may be less smooth or accurate")
        nq_right = self.arms["right"].spec.nq
        q_arms = {"right": q[:, :nq_right], "left": q[:, nq_right:]}
        reports = {side: arm.reporter.report(q_arms[side], per_arm[side][0], fps, mode, solve_time_s,
                                             observed[side].warnings, per_arm[side][1], observed[side].scale)
                   for side, arm in self.arms.items()}
        gaps = self.min_gaps(q, targets.T_right_left)
        close = int((gaps < self.config.min_distance_m).sum())
        if close:
            warnings.append(f"the arms come within {1e3 * self.config.min_distance_m:g} mm of each other in {close} "
                            "frames; place the bases farther apart (--base-pose)")
        report = {**reports, "frames": int(len(q)), "solver": mode, "solve_time_s": float(solve_time_s),
                  "ipopt": ipopt, "arm_gap_mm": {**summary(1e3 * gaps), "min": float(1e3 * gaps.min())},
                  "frames_below_min_gap": close, "min_gap_required_mm": 1e3 * self.config.min_distance_m,
                  "clearance_pairs": len(pairs), "warnings": warnings}
        return BimanualResult(q=q_arms, T_cam_base=T_cam_base, report=report)

    def _solve(self, targets: PairTargets, fps: float, mode: str) -> tuple[np.ndarray, dict | None, tuple]:
        """``(q (T, nq_right + nq_left), IPOPT's stats or None, the clearance pairs used)``."""
        q = np.concatenate([self.arms[side].per_frame.solve(
            getattr(targets, side), fps, arm.config.velocity_limits, arm.spec.q_rest, arm.config.previous,
            arm.config.max_iterations, arm.config.tolerance) for side, arm in self.arms.items()], axis=1)
        q_free, ipopt = q, None
        gaps = self.geometry.all_gaps(q, targets.T_right_left).min(axis=0)
        pairs = tuple(p for p, gap in zip(self.geometry.all_pairs, gaps) if gap < self.config.activation_m)
        need = self.config.min_distance_m + self.config.margin_m
        for _ in range(MAX_ROUNDS):
            per_frame, trajectory = self.solvers(pairs)
            if mode == "trajectory":  # from the clearance-free solution: IPOPT moves the arms apart
                q, ipopt = trajectory.solve(targets, fps, q_free)
            elif pairs:
                cfg = per_frame.objective.config
                q = per_frame.solve(targets, fps, cfg.velocity_limits, per_frame.objective.spec.q_rest, cfg.previous,
                                    cfg.max_iterations, cfg.tolerance)
            gaps = self.geometry.all_gaps(q, targets.T_right_left).min(axis=0)
            new = tuple(p for p, gap in zip(self.geometry.all_pairs, gaps) if gap < need and p not in pairs)
            if not new:
                break
            pairs = tuple(sorted(pairs + new))
        return q, ipopt, pairs

    def place(self, observed: dict[str, ObservedHand], up_cam: np.ndarray = UP_CAM,
              table_height_m: float | None = None) -> dict[str, np.ndarray]:
        """Both bases, upright on one plane: the pair of each arm's candidate poses with the lowest summed
        quick-fit cost whose arms clear ``min_distance_m + margin_m`` at rest and in their quick fits (frames both
        hands show); when no pair clears it in the fits, the pair that comes closest to it among those clear at
        rest. Without ``table_height_m`` the plane is the mean height of each arm's own best pose."""
        up = np.asarray(up_cam, float) / np.linalg.norm(up_cam)
        both = observed["right"].valid & observed["left"].valid
        frames = {side: placement_frames(both if both.any() else observed[side].valid) for side in SIDES}
        if table_height_m is None:
            best = [self.arms[side].placement_candidates(observed[side], up_cam, frames=frames[side])[:2]
                    for side in SIDES]
            table_height_m = float(np.mean([c[int(np.argmin(k))][:3, 3] @ up for c, k in best]))
        (poses_r, cost_r, fit_r), (poses_l, cost_l, fit_l) = (
            self.arms[side].placement_candidates(observed[side], up_cam, table_height_m, frames[side])
            for side in SIDES)
        need = self.config.min_distance_m + self.config.margin_m
        rest = np.concatenate([self.arms[side].spec.q_rest for side in SIDES])[None]  # (1, nq)
        order = np.argsort(np.add.outer(cost_r, cost_l), axis=None)
        clear_at_rest = []
        for flat in order:
            i, j = np.unravel_index(flat, (len(cost_r), len(cost_l)))
            T_right_left = _pose_in(poses_r[i], poses_l[j])
            if self.min_gaps(rest, T_right_left)[0] <= need:
                continue
            if not both.any():
                return {"right": poses_r[i], "left": poses_l[j]}
            moving_gap = float(self.min_gaps(np.concatenate([fit_r[i], fit_l[j]], axis=1), T_right_left).min())
            if moving_gap > need:
                return {"right": poses_r[i], "left": poses_l[j]}
            clear_at_rest.append((moving_gap, i, j))
        if not clear_at_rest:
            raise RetargetError("no placement keeps the two arms apart at rest; pass both base poses (--base-pose)")
        _, i, j = max(clear_at_rest)
        return {"right": poses_r[i], "left": poses_l[j]}