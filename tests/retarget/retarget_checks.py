"""Checks of the retarget library shared by its own tests and by h2r's tests on its registered robots
(``tests/stages``): CasADi kinematics against Pinocchio, and the retargeting round trip."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from retarget.kinematics import CasadiKinematics
from retarget.placement import pose_from_xyz_rpy
from retarget.retargeter import Retargeter
from retarget.spec import RetargetConfig
from retarget.synthetic import keypoints_from_robot

FPS = 16.0
FRAMES = 12
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])  # base below, in front of the camera


def random_configurations(model: pin.Model, n: int, seed: int = 0) -> np.ndarray:
    """``(n, nq)`` configurations uniform within the joint limits (clipped to ±π where unbounded)."""
    lo = np.clip(model.lowerPositionLimit, -np.pi, np.pi)
    hi = np.clip(model.upperPositionLimit, -np.pi, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, model.nq))


def all_frames_function(kin: CasadiKinematics) -> ca.Function:
    """``q -> (R (3, 3F), p (3, F))`` for every frame, in model order."""
    exprs = [kin.frame_expr(i) for i in range(kin.model.nframes)]
    return ca.Function("all", [kin.q], [ca.horzcat(*[R for R, _ in exprs]), ca.horzcat(*[p for _, p in exprs])])


def assert_fk_matches_pinocchio(model: pin.Model, random_qs, n: int = 100) -> None:
    kin = CasadiKinematics(model)
    fk = all_frames_function(kin)
    data = model.createData()
    for q in random_qs(model, n, 0):
        R_all, p_all = (np.array(x) for x in fk(q))
        pin.framesForwardKinematics(model, data, q)
        for j in range(model.nframes):
            ref = data.oMf[j]
            assert np.abs(p_all[:, j] - ref.translation).max() < 1e-9, model.frames[j].name
            R = R_all[:, 3 * j:3 * j + 3]
            assert np.linalg.norm(pin.log3(ref.rotation.T @ R)) < 1e-9, model.frames[j].name


def assert_jacobian_matches(model: pin.Model, frame: str, random_qs) -> None:
    kin = CasadiKinematics(model)
    pose, jac = kin.frame_pose(frame), kin.frame_jacobian(frame)
    data = model.createData()
    eps = 1e-6
    for q in random_qs(model, 5, 1):
        J = np.array(jac(q))
        J_fd = np.zeros_like(J)
        for k in range(model.nq):
            dq = np.zeros(model.nq)
            dq[k] = eps
            (R_plus, p_plus), (R_minus, p_minus) = pose(q + dq), pose(q - dq)
            J_fd[:3, k] = (np.array(p_plus) - np.array(p_minus)).ravel() / (2 * eps)
            J_fd[3:, k] = pin.log3(np.array(R_plus) @ np.array(R_minus).T) / (2 * eps)
        assert np.abs(J - J_fd).max() < 1e-6
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J_pin = pin.getFrameJacobian(model, data, model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED)
        assert np.abs(J - J_pin).max() < 1e-9


def check_round_trip(model, spec, smooth_trajectory, mode: str, seed: int = 0) -> None:
    retargeter = Retargeter(model, spec, RetargetConfig(hand_scale=1.0))
    q_true = smooth_trajectory(spec, FRAMES, FPS, seed)
    side = spec.side or "right"
    keypoints = keypoints_from_robot(retargeter.kin, spec, q_true, T_CAM_BASE, side)
    result = retargeter.retarget(keypoints, FPS, side, T_cam_base=T_CAM_BASE, mode=mode)
    report = result.report
    assert report["fingertip_err_mm"]["max"] <= 1.0, report["fingertip_err_mm"]
    assert report["wrist_pos_err_mm"]["max"] <= 1.0, report["wrist_pos_err_mm"]
    assert report["wrist_rot_err_deg"]["max"] <= 0.5, report["wrist_rot_err_deg"]
    assert (result.q >= spec.q_lower).all() and (result.q <= spec.q_upper).all()
    assert report["joint_limit_violations"] == 0 and report["velocity_limit_violations"] == 0
    # Independent check of the report's fingertip numbers with Pinocchio.
    data = model.createData()
    tips = [model.getFrameId(f) for f in spec.fingertip_frames]
    for t in range(FRAMES):
        pin.framesForwardKinematics(model, data, result.q[t])
        for f, k in zip(tips, spec.fingertip_keypoints):
            tip_cam = T_CAM_BASE[:3, :3] @ data.oMf[f].translation + T_CAM_BASE[:3, 3]
            assert np.linalg.norm(tip_cam - keypoints[t, k]) < 1e-3
