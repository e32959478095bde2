"""Retarget a human hand keypoint clip to an arm + hand joint trajectory: the package's entry point."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from retarget.errors import RetargetError
from retarget.grasp import ObjectGeometry, grasp_targets
from retarget.hand_frame import PALM_KEYPOINTS, mirror_keypoints, palm_poses
from retarget.hand_scale import HandScale, fingertip_reach, fit_scale, measure_hand
from retarget.kinematics import CasadiKinematics
from retarget.objective import FrameObjective
from retarget.per_frame import PerFrameSolver
from retarget.placement import UP_CAM, Workspace, arm_workspace, candidate_base_poses, unreachable_frames
from retarget.report import Reporter
from retarget.spec import SIDES, RetargetConfig, RetargetSpec
from retarget.targets import HandTargets, hand_targets
from retarget.trajectory import SOLVED, TrajectorySolver

MODES = ("trajectory", "per-frame")
PLACEMENT_FRAMES = 9  # frames of a clip tried with each candidate base pose
PLACEMENT_ITERATIONS = 30
MAX_KEYPOINT_M = 5.0  # keypoints farther than this from the camera are almost surely millimetres



def placement_frames(valid: np.ndarray) -> np.ndarray:
    """Up to ``PLACEMENT_FRAMES`` frames spread over the ``valid (T,)`` ones: those a placement fits."""
    visible = np.flatnonzero(valid)
    return visible[np.linspace(0, len(visible) - 1, min(PLACEMENT_FRAMES, len(visible))).astype(int)]

@dataclass(frozen=True)
class ObservedHand:
    """A clip's hand as one robot sees it: keypoints on the robot's side, palm poses, scale, warnings so far."""

    keypoints: np.ndarray  # (T, 21, 3) camera frame, metres, NaN = unseen
    fps: float
    T_cam_palm: np.ndarray  # (T, 4, 4), NaN where not valid
    valid: np.ndarray  # (T,) bool: every keypoint the robot needs is seen
    scale: HandScale
    mirror_fingers: bool  # a hand of the other side drives the robot hand in place
    warnings: list[str]  # appended to by later steps


@dataclass(frozen=True)
class RetargetResult:
    """A joint trajectory with the base placement it assumes and its report."""

    q: np.ndarray  # (T, nq) in RetargetSpec.joint_names order
    T_cam_base: np.ndarray  # (4, 4) robot base in the camera frame
    report: dict


def check_keypoints(keypoints: np.ndarray) -> np.ndarray:
    """Validate ``(T, 21, 3)`` metre keypoints (NaN = unseen) with one-line errors."""
    keypoints = np.asarray(keypoints, dtype=float)
    if keypoints.ndim != 3 or keypoints.shape[1:] != (21, 3):
        raise RetargetError(f"keypoints have shape {keypoints.shape}; expected (T, 21, 3)")
    if not len(keypoints):
        raise RetargetError("the clip has no frames")
    finite = keypoints[np.isfinite(keypoints)]
    if not finite.size:
        raise RetargetError("no keypoint is finite in any frame; the hand was never seen")
    if np.abs(finite).max() > MAX_KEYPOINT_M:
        raise RetargetError(f"keypoints reach {np.abs(finite).max():.0f} from the camera; they must be in "
                            "metres (millimetres? divide by 1000)")
    return keypoints


class Retargeter:
    """Retargets clips for one robot; kinematics and solvers are built once and reused across clips."""

    def __init__(self, model: pin.Model, spec: RetargetSpec, config: RetargetConfig = RetargetConfig()):
        if model.nq != spec.nq:
            raise RetargetError(f"the model has nq={model.nq} but the spec lists {spec.nq} joints")
        self.spec, self.config = spec, config
        self.kin = CasadiKinematics(model)
        self.objective = FrameObjective(self.kin, spec, config)
        self.per_frame = PerFrameSolver(self.objective)
        self.trajectory = TrajectorySolver(self.objective, self.per_frame)
        self.reporter = Reporter(self.kin, spec)
        self._workspace: Workspace | None = None
        self._reach = None
        self._grasp_solvers: tuple[PerFrameSolver, TrajectorySolver] | None = None

    def solvers(self, grasp: bool) -> tuple[PerFrameSolver, TrajectorySolver]:
        """The per-frame and trajectory solvers, with the grasp terms (built on first use) or without."""
        if not grasp:
            return self.per_frame, self.trajectory
        if self._grasp_solvers is None:
            per_frame = PerFrameSolver(FrameObjective(self.kin, self.spec, self.config, grasp=True))
            self._grasp_solvers = per_frame, TrajectorySolver(per_frame.objective, per_frame)
        return self._grasp_solvers

    def hand_scale(self, keypoints: np.ndarray, T_cam_palm: np.ndarray, valid: np.ndarray) -> HandScale:
        """The config's scale if given, else the one fitted to the clip's hand (of the robot's side), else the
        spec's."""
        hand = measure_hand(keypoints, T_cam_palm, valid)
        if self.config.hand_scale is not None:
            return HandScale(self.config.hand_scale, "given", None if hand is None else hand.length_m)
        if hand is None:
            return HandScale(self.spec.hand_scale, "robot default", None,
                             "the clip does not show every finger joint, so its bones cannot be measured")
        if self._reach is None:
            self._reach = fingertip_reach(self.kin, self.spec)
        return HandScale(fit_scale(hand, self._reach, self.spec), "auto", hand.length_m,
                         "fitted: the measured hand's open-to-closed fingertips nearest the robot's reachable set")

    @property
    def workspace(self) -> Workspace:
        if self._workspace is None:
            self._workspace = arm_workspace(self.kin, self.spec)
        return self._workspace

    def retarget(self, keypoints: np.ndarray, fps: float, side: str, T_cam_base: np.ndarray | None = None,
                 mode: str = "trajectory", up_cam: np.ndarray = UP_CAM,
                 table_height_m: float | None = None, objects: Sequence[ObjectGeometry] = ()) -> RetargetResult:
        """Retarget keypoints ``(T, 21, 3)`` (camera frame, metres, NaN = unseen) seen at ``fps``.

        ``T_cam_base`` places the robot; ``None`` chooses it from the wrist trajectory, upright along
        ``up_cam`` (camera frame) and, given ``table_height_m`` (``up_cam · p`` on a table), standing on it.
        ``objects`` (same camera frame) turn on the grasp terms (:mod:`retarget.grasp`). A hand of the other side
        than the robot's drives the robot hand in place (`observe`).
        """
        if mode not in MODES:
            raise RetargetError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
        start = time.perf_counter()
        hand = self.observe(keypoints, fps, side)
        if T_cam_base is None and self.spec.has_arm:
            candidates, costs, _ = self.placement_candidates(hand, up_cam, table_height_m)
            T_cam_base = candidates[int(np.argmin(costs))]
        T_cam_base = self._base_pose(hand, T_cam_base)
        targets, unreachable = self.targets(hand, T_cam_base, objects)
        per_frame, trajectory = self.solvers(bool(objects))
        q = per_frame.solve(targets, fps, self.config.velocity_limits, self.spec.q_rest,
                            self.config.previous, self.config.max_iterations, self.config.tolerance)
        ipopt = None
        if mode == "trajectory":
            q, ipopt = trajectory.solve(targets, fps, q)
            if ipopt["status"] not in SOLVED:
                hand.warnings.append(f"IPOPT did not converge ({ipopt['status']}); the result may be less smooth or "
                                     "accurate")
        report = self.reporter.report(q, targets, fps, mode, time.perf_counter() - start, hand.warnings, unreachable,
                                      hand.scale)
        report["ipopt"] = ipopt
        report["grasp"] = self.reporter.grasp_report(q, targets, [o.name for o in objects], self.config)
        return RetargetResult(q=q, T_cam_base=T_cam_base, report=report)

    def observe(self, keypoints: np.ndarray, fps: float, side: str) -> ObservedHand:
        """The clip's hand as this robot sees it, its palm poses and scale; one-line errors for bad input. A hand of
        the other side keeps its place (the robot's palm takes its palm's pose, so the robot acts where the human
        did) and only its fingers are mirrored onto the robot's hand."""
        if side not in SIDES:
            raise RetargetError(f"unknown side {side!r}; choose 'right' or 'left'")
        if not fps > 0:
            raise RetargetError(f"fps is {fps}; it must be positive")
        keypoints = check_keypoints(keypoints)
        warnings: list[str] = []
        mirror_fingers = self.spec.side is not None and side != self.spec.side
        if mirror_fingers:
            warnings.append(f"a {side} hand drives a {self.spec.side} robot hand in place: the palm follows the hand, "
                            "the fingers are mirrored")
        T_cam_palm, valid = palm_poses(keypoints, side)
        used = list(self.spec.fingertip_keypoints) + list(self.spec.intermediate_keypoints)
        valid &= np.isfinite(keypoints[:, used]).all(axis=(1, 2))
        if not valid.any():
            needed = sorted({*PALM_KEYPOINTS, *used})
            raise RetargetError(f"no frame shows every keypoint this robot needs ({', '.join(map(str, needed))})")
        if (~valid).any():
            warnings.append(f"{int((~valid).sum())} of {len(valid)} frames have no hand; bridged by smoothness")
        if mirror_fingers:  # the hand's shape measured as the robot's side sees it: its mirror image
            mirrored = mirror_keypoints(keypoints)
            scale = self.hand_scale(mirrored, palm_poses(mirrored, self.spec.side)[0], valid)
        else:
            scale = self.hand_scale(keypoints, T_cam_palm, valid)
        return ObservedHand(keypoints, fps, T_cam_palm, valid, scale, mirror_fingers, warnings)

    def targets(self, hand: ObservedHand, T_cam_base: np.ndarray, objects: Sequence[ObjectGeometry] = ()
                ) -> tuple[HandTargets, np.ndarray]:
        """``(targets, unreachable (T,) bool)`` of ``hand`` for a robot standing at ``T_cam_base``; warns (in
        ``hand.warnings``) about frames beyond the arm's reach."""
        targets = hand_targets(hand.keypoints, hand.T_cam_palm, hand.valid, T_cam_base, self.spec, self.config,
                               hand.scale.value, hand.mirror_fingers)
        if objects:
            targets = dataclasses.replace(targets, grasp=grasp_targets(hand.keypoints, hand.valid, list(objects),
                                                                       T_cam_base, targets.R_base_palm, self.spec,
                                                                       self.config, hand.fps))
        unreachable = (unreachable_frames(targets.wrist_base, hand.valid, self.workspace) if self.spec.has_arm
                       else np.zeros(len(hand.valid), dtype=bool))
        if unreachable.any():
            hand.warnings.append(f"{int(unreachable.sum())} frames put the wrist beyond 95% of the arm's reach; "
                                 "expect large wrist errors there (try another --base-pose)")
        return targets, unreachable

    def placement_candidates(self, hand: ObservedHand, up_cam: np.ndarray = UP_CAM,
                             table_height_m: float | None = None,
                             frames: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(T_cam_base (N, 4, 4), cost (N,), q (N, F, nq))``: candidate base poses, the cost of a quick per-frame
        fit of a few of the hand's frames from each (velocity limits scaled to the frames' spacing) and that fit.
        ``frames`` (F,) picks the frames (default ``placement_frames``)."""
        frames = placement_frames(hand.valid) if frames is None else frames
        spacing_s = max(float(np.diff(frames).max()) if len(frames) > 1 else 1.0, 1.0) / hand.fps
        sub_valid = np.ones(len(frames), dtype=bool)
        candidates = candidate_base_poses(hand.T_cam_palm, hand.valid, self.workspace, up_cam, table_height_m)
        costs, fits = [], []
        for T_cam_base in candidates:
            targets = hand_targets(hand.keypoints[frames], hand.T_cam_palm[frames], sub_valid, T_cam_base, self.spec,
                                   self.config, hand.scale.value, hand.mirror_fingers)
            q = self.per_frame.solve(targets, 1.0 / spacing_s, self.config.velocity_limits, self.spec.q_rest,
                                     self.config.previous, PLACEMENT_ITERATIONS, self.config.tolerance,
                                     first_frame_starts=1)
            costs.append(self.per_frame.total_cost(q, targets))
            fits.append(q)
        return candidates, np.array(costs), np.array(fits)

    def _base_pose(self, hand: ObservedHand, T_cam_base: np.ndarray | None) -> np.ndarray:
        """``T_cam_base`` checked, or for a hand without an arm, the pose that holds the palm at the first frame's."""
        if T_cam_base is not None:
            T_cam_base = np.asarray(T_cam_base, dtype=float)
            if T_cam_base.shape != (4, 4) or not np.allclose(T_cam_base[:3, :3] @ T_cam_base[:3, :3].T,
                                                              np.eye(3), atol=1e-6):
                raise RetargetError("T_cam_base must be a 4x4 rigid transform (orthonormal rotation)")
            return T_cam_base
        R_ee, p_ee = (np.array(x) for x in self.kin.frame_pose(self.spec.ee_frame)(self.spec.q_rest))
        T_base_ee = np.eye(4)
        T_base_ee[:3, :3], T_base_ee[:3, 3] = R_ee, p_ee.ravel()
        return hand.T_cam_palm[np.flatnonzero(hand.valid)[0]] @ np.linalg.inv(T_base_ee)
