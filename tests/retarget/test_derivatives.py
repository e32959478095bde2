"""Objective derivatives vs central finite differences: per-frame residual Jacobian, trajectory gradient,
and the Gauss–Newton Hessian given to IPOPT (2 JᵀJ with J by finite differences, plus the smoothness part)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from retarget.hand_frame import palm_poses
from retarget.placement import pose_from_xyz_rpy
from retarget.retargeter import Retargeter
from retarget.spec import RetargetConfig
from retarget.synthetic import keypoints_from_robot
from retarget.targets import hand_targets

EPS = 1e-6
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])


@pytest.fixture
def problem(panda_allegro_model, smooth_qs):
    """A retargeter, noisy targets of 5 frames (pinch terms active) and a trajectory near them."""
    model, spec = panda_allegro_model
    retargeter = Retargeter(model, spec, RetargetConfig(pinch_start_m=0.2, pinch_full_m=0.01))
    q = smooth_qs(spec, 5, 16.0, 7)
    keypoints = keypoints_from_robot(retargeter.kin, spec, q, T_CAM_BASE, "right", scale=1.6)
    keypoints += np.random.default_rng(0).normal(0, 0.005, keypoints.shape)
    T_cam_palm, valid = palm_poses(keypoints, "right")
    targets = hand_targets(keypoints, T_cam_palm, valid, T_CAM_BASE, spec, retargeter.config, 1.6)
    assert (targets.pinch_weight > 0).any()
    q_eval = q + np.random.default_rng(1).normal(0, 0.05, q.shape)
    return retargeter, targets, q_eval


def central_differences(f, x: np.ndarray) -> np.ndarray:
    columns = []
    for k in range(len(x)):
        dx = np.zeros_like(x)
        dx[k] = EPS
        columns.append((np.asarray(f(x + dx)) - np.asarray(f(x - dx))).ravel() / (2 * EPS))
    return np.stack(columns, axis=1)


def test_residual_jacobian_matches_finite_differences(problem):
    retargeter, targets, q = problem
    params = retargeter.objective.params(targets, q_prev=q[0], previous_weight=0.1)
    p = params[:, 1]
    q_sym = ca.SX.sym("q", retargeter.spec.nq)
    J_fun = ca.Function("J", [q_sym], [ca.jacobian(retargeter.objective.residual(q_sym, p), q_sym)])
    J = np.array(J_fun(q[1]))
    J_fd = central_differences(lambda x: retargeter.objective.residual(x, p), q[1])
    assert np.abs(J - J_fd).max() < 1e-6 * max(1.0, np.abs(J).max())


def test_trajectory_gradient_and_hessian_match_finite_differences(problem):
    retargeter, targets, q = problem
    T = targets.num_frames
    solver = retargeter.trajectory._solver(T)
    p = retargeter.objective.params(targets).T.ravel()
    f = solver.get_function("nlp_f")
    grad_f = solver.get_function("nlp_grad_f")
    hess = solver.get_function("nlp_hess_l")
    x = q.ravel()
    grad = np.array(grad_f(x, p)[1]).ravel()
    grad_fd = central_differences(lambda z: f(z, p), x).ravel()
    assert np.abs(grad - grad_fd).max() < 1e-5 * max(1.0, np.abs(grad).max())
    H = np.array(ca.densify(hess(x, p, 1.0, np.zeros(solver.size1_in("lbg")))))
    H = np.triu(H) + np.triu(H, 1).T
    params = retargeter.objective.params(targets)
    nq = retargeter.spec.nq
    H_fd = np.zeros_like(H)
    for t in range(T):
        J_fd = central_differences(lambda z: retargeter.objective.residual(z, params[:, t]), q[t])
        H_fd[t * nq:(t + 1) * nq, t * nq:(t + 1) * nq] = 2 * J_fd.T @ J_fd
    D = np.zeros((T - 2, T))
    for t in range(T - 2):
        D[t, t:t + 3] = (1.0, -2.0, 1.0)
    H_fd += 2 * retargeter.config.acceleration * np.kron(D.T @ D, np.eye(nq))
    assert np.abs(H - H_fd).max() < 1e-5 * max(1.0, np.abs(H).max())
