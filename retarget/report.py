"""How well a joint trajectory follows its targets: the retargeting report (a JSON-ready dict)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from retarget.grasp import LIFTED_M, signed_distance
from retarget.hand_scale import HandScale
from retarget.kinematics import CasadiKinematics
from retarget.spec import RetargetConfig, RetargetSpec
from retarget.targets import HandTargets

LIMIT_TOLERANCE = 1e-9  # rad or m: below this an excursion is rounding, not a violation
AT_LIMIT_FRACTION = 1e-3  # of a joint's range (position) or of v_max (velocity): closer than this is "at" it
SATURATED_SHARE = 0.5  # a joint at a limit for more than this share of the clip is reported


def summary(values: np.ndarray) -> dict[str, float]:
    """``{mean, p95, max}`` of ``values`` (zeros for an empty array)."""
    values = np.asarray(values, dtype=float).ravel()
    if not values.size:
        return {"mean": 0.0, "p95": 0.0, "max": 0.0}
    return {"mean": float(values.mean()), "p95": float(np.percentile(values, 95)), "max": float(values.max())}


def mean_abs_jerk(q: np.ndarray, fps: float) -> float:
    """Mean absolute third finite difference of ``q (T, nq)``, in rad/s³."""
    if len(q) < 4:
        return 0.0
    return float(np.abs(np.diff(q, n=3, axis=0)).mean() * fps**3)


def saturation_warnings(q: np.ndarray, spec: RetargetSpec, fps: float) -> list[str]:
    """Warnings for joints of ``q (T, nq)`` at a position limit (of frames) or velocity limit (of steps) for more
    than ``SATURATED_SHARE`` of the clip: there the robot cannot follow the human, whatever the error says."""
    margin = AT_LIMIT_FRACTION * (spec.q_upper - spec.q_lower)
    at_position = (q <= spec.q_lower + margin) | (q >= spec.q_upper - margin)  # (T, nq)
    at_speed = np.abs(np.diff(q, axis=0)) * fps >= spec.v_max * (1 - AT_LIMIT_FRACTION)  # (T - 1, nq)
    warnings = []
    for kind, at, unit in (("position", at_position, "frames"), ("velocity", at_speed, "steps")):
        if not len(at):
            continue
        share = at.mean(axis=0)
        names = [f"{spec.joint_names[j]} ({int(at[:, j].sum())} of {len(at)} {unit})"
                 for j in np.flatnonzero(share > SATURATED_SHARE)]
        if names:
            warnings.append(f"joints at their {kind} limit for more than half of the clip: {', '.join(names)}; "
                            "the robot cannot follow the hand there")
    return warnings


class Reporter:
    """Evaluates a trajectory against targets with the CasADi kinematics."""

    def __init__(self, kin: CasadiKinematics, spec: RetargetSpec):
        self.spec = spec
        R_ee, p_ee = kin.frame_expr(spec.ee_frame)
        tips = [kin.frame_expr(f)[1] for f in spec.fingertip_frames]
        self._fk = ca.Function("report_fk", [kin.q], [ca.vec(R_ee), p_ee, ca.vertcat(*tips)])
        points = [kin.frame_expr(f)[1] for f in (*spec.fingertip_frames, *spec.intermediate_frames)]
        self._points = ca.Function("report_points", [kin.q], [ca.vertcat(*points), p_ee])

    def grasp_report(self, q: np.ndarray, targets: HandTargets, object_names: list[str],
                     config: RetargetConfig) -> dict:
        """Whether the grasp terms were on and, if so, how the fingertips meet the held object (frames held,
        their gap from the commanded one), how deep the robot's points reach into the nearest object and how far
        the wrist is from the human's in the frames the human's wrist is followed (away from holds and their
        lead-ins; in those the contacts place the hand)."""
        grasp = targets.grasp
        if grasp is None:
            return {"enabled": False, "note": "no object geometry given: the fingers follow the hand alone"}
        T, F = len(q), len(self.spec.fingertip_frames)
        points, p_ee = (np.array(x).T for x in self._points.map(T)(q.T))
        points = points.reshape(T, -1, 3)  # (T, F + I, 3) base frame; p_ee (T, 3)
        n = points.shape[1]
        distance = signed_distance(points.reshape(-1, 3), np.repeat(grasp.object_params, n, axis=0))[0]
        distance = distance.reshape(T, n)
        held, valid = grasp.held & targets.valid, targets.valid
        gap = config.grasp_pad_m - config.grasp_squeeze_m
        touching = held[:, None] & grasp.touching  # (T, F): the fingertips commanded onto the object
        free = np.ones((T, n), dtype=bool)
        free[:, :F] = ~touching
        kept_out = valid & ~grasp.pushed  # a pushed object is touched as the human touches it
        overlap = np.maximum(0.0, config.collision_radius_m - distance)[free & kept_out[:, None]]
        names = sorted({object_names[i] for i in grasp.object_index[held]})
        followed = valid & ~grasp.held & (grasp.approach == 0)
        wrist_err = np.linalg.norm(p_ee - targets.wrist_base, axis=1)[followed]
        return {"enabled": True, "objects": len(object_names), "held_frames": int(held.sum()), "held_objects": names,
                "pushed_frames": int((grasp.pushed & valid).sum()), "wrist_followed_frames": int(followed.sum()),
                "wrist_followed_pos_err_mm": summary(1e3 * wrist_err) if self.spec.has_arm else None,
                "contact_gap_err_mm": summary(1e3 * np.abs(distance[:, :F][touching] - gap)),
                "squeeze_mm": 1e3 * config.grasp_squeeze_m,
                "penetration_mm": summary(1e3 * overlap),
                "note": f"held: a hand keypoint within {1e3 * config.grasp_contact_m:g} mm of an object that moves and "
                        f"rises or sinks {1e3 * LIFTED_M:g} mm (moved without: pushed, the hand left to follow the "
                        "human's); "
                        f"then each touching fingertip pad is commanded {1e3 * config.grasp_squeeze_m:g} mm into it (the "
                        f"grip; contact_gap_err_mm over those); penetration: of the other points' "
                        f"{1e3 * config.collision_radius_m:g} mm spheres"}

    def report(self, q: np.ndarray, targets: HandTargets, fps: float, solver: str, solve_time_s: float,
               warnings: list[str], unreachable: np.ndarray, scale: HandScale) -> dict:
        """The report fields of the issue: errors over visible frames, limit violations, timing, warnings.

        Fingertip errors are also given in the human hand's units: divided by the scale (human millimetres)
        and, when the clip's hand was measured, as a percentage of its length (wrist to middle fingertip).
        """
        spec, T, F = self.spec, len(q), len(self.spec.fingertip_frames)
        R_vec, p_ee, tips = (np.array(x) for x in self._fk.map(T)(q.T))
        R_ee = R_vec.T.reshape(T, 3, 3).transpose(0, 2, 1)
        p_ee, tips = p_ee.T, tips.T.reshape(T, F, 3)
        v = targets.valid
        wrist_err = np.linalg.norm(p_ee - targets.wrist_base, axis=1)[v]
        R_err = np.einsum("tji,tjk->tik", targets.R_base_palm, R_ee)[v]
        cos = np.clip((np.trace(R_err, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
        tip_target = targets.wrist_base[:, None] + np.einsum("tij,tfj->tfi", targets.R_base_palm,
                                                             targets.vectors_palm[:, :F])
        tip_err = np.linalg.norm(tips - tip_target, axis=2)[v]
        limit = (q < spec.q_lower - LIMIT_TOLERANCE) | (q > spec.q_upper + LIMIT_TOLERANCE)
        speed = np.abs(np.diff(q, axis=0)) * fps
        return {
            "frames": int(T),
            "visible_frames": int(v.sum()),
            "solver": solver,
            "wrist_pos_err_mm": summary(1e3 * wrist_err) if spec.has_arm else None,
            "wrist_rot_err_deg": summary(np.degrees(np.arccos(cos))) if spec.has_arm else None,
            "hand_scale": scale.as_report(),
            "fingertip_err_mm": summary(1e3 * tip_err),
            "fingertip_err_human_mm": summary(1e3 * tip_err / scale.value),
            "fingertip_err_hand_pct": (None if scale.human_hand_length_m is None
                                       else summary(100 * tip_err / scale.value / scale.human_hand_length_m)),
            "joint_limit_violations": int(limit.sum()),
            "velocity_limit_violations": int((speed > spec.v_max * (1 + 1e-6) + LIMIT_TOLERANCE).sum()),
            "max_joint_speed_ratio": float((speed / spec.v_max).max()) if len(speed) else 0.0,
            "mean_abs_jerk_rad_s3": mean_abs_jerk(q, fps),
            "unreachable_frames": int(unreachable.sum()),
            "solve_time_s": float(solve_time_s),
            "warnings": [*warnings, *saturation_warnings(q, spec, fps)],
        }
