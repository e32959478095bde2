"""Hand scale from the clip: bone lengths measured, the open-to-closed sweep, the fit, and ``--hand-scale``."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.hand_frame import palm_poses
from retarget.hand_scale import CHAINS, CLOSED_RAD, SCALE_GRID, fingertip_reach, fit_scale, measure_hand, sweep_tips
from retarget.placement import pose_from_xyz_rpy

BONES_M = np.array([[0.031, 0.042, 0.031, 0.024], [0.084, 0.041, 0.024, 0.018], [0.085, 0.044, 0.027, 0.019],
                    [0.083, 0.041, 0.025, 0.018], [0.081, 0.032, 0.018, 0.017]])
MCP_Y = (0.035, 0.020, 0.0, -0.020, -0.037)  # thumb CMC, then index … little MCPs (palm frame y)


def planar_hand(flex: np.ndarray, T_cam_palm: np.ndarray) -> np.ndarray:
    """Keypoints ``(T, 21, 3)`` of a hand with ``BONES_M`` whose fingers flex by ``flex (T,)`` of ``CLOSED_RAD``,
    each chain drawn independently as points of a plane curve (a complex-number walk)."""
    keypoints = np.zeros((len(flex), 21, 3))
    for t, fraction in enumerate(flex):
        for f, chain in enumerate(CHAINS):
            base_dir = np.array([0.0, MCP_Y[f], 0.08])
            base_dir /= np.linalg.norm(base_dir)
            base = BONES_M[f, 0] * base_dir
            # in the plane of (along, palm normal x): complex z = along + i * x
            walk = np.cumsum([length * np.exp(1j * a) for length, a in
                              zip(BONES_M[f, 1:], np.cumsum(fraction * CLOSED_RAD[f]))])
            points = [base] + [base + w.real * base_dir + w.imag * np.array([1.0, 0, 0]) for w in walk]
            keypoints[t, list(chain)] = points
    return keypoints @ T_cam_palm[:3, :3].T + T_cam_palm[:3, 3]


def test_bones_measured_in_any_camera_pose_and_sweep_matches_a_plane_walk():
    T_cam_palm = pose_from_xyz_rpy([0.1, -0.05, 0.6, 0.4, -0.3, 1.2])
    keypoints = planar_hand(np.linspace(0.0, 0.8, 12), T_cam_palm)
    poses, valid = palm_poses(keypoints, "right")
    hand = measure_hand(keypoints, poses, valid)
    assert np.allclose(hand.bones_m, BONES_M, atol=1e-9)
    assert hand.length_m == pytest.approx(BONES_M[2].sum())
    # The sweep's open and closed fingertips are those of the same hand drawn at 0 and 1 (in the palm frame).
    expected = np.einsum("ji,tkj->tki", poses[0, :3, :3], planar_hand(np.array([0.0, 1.0]), T_cam_palm)
                         - poses[0, :3, 3])
    sweep = sweep_tips(hand)
    tips = [c[-1] for c in CHAINS]
    assert np.allclose(sweep[:, 0], expected[0, tips], atol=1e-6)
    assert np.allclose(sweep[:, -1], expected[1, tips], atol=1e-6)


def test_unmeasurable_hand_is_none():
    keypoints = planar_hand(np.zeros(3), np.eye(4) @ pose_from_xyz_rpy([0, 0, 0.5, 0, 0, 0]))
    keypoints[:, 7] = np.nan  # an index DIP never seen
    poses, valid = palm_poses(keypoints, "right")
    assert measure_hand(keypoints, poses, valid) is None


def test_fitted_scale_is_inverse_to_the_human_hand_size(panda_allegro_model):
    """A hand k times bigger needs a scale k times smaller (to the grid's resolution)."""
    from retarget.kinematics import CasadiKinematics

    model, spec = panda_allegro_model
    reach = fingertip_reach(CasadiKinematics(model), spec, samples=4096)
    T_cam_palm = pose_from_xyz_rpy([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    scales = {}
    for k in (0.85, 1.0, 1.2):
        keypoints = planar_hand(np.linspace(0, 1, 5), T_cam_palm)
        keypoints = T_cam_palm[:3, 3] + k * (keypoints - T_cam_palm[:3, 3])
        poses, valid = palm_poses(keypoints, "right")
        scales[k] = fit_scale(measure_hand(keypoints, poses, valid), reach, spec)
    assert SCALE_GRID[0] < scales[1.0] < SCALE_GRID[-1]
    for k in (0.85, 1.2):
        assert scales[k] == pytest.approx(scales[1.0] / k, abs=0.011)


def test_saturation_warnings_name_joints_at_a_limit_for_more_than_half_the_clip():
    from retarget.report import saturation_warnings
    from retarget.spec import RetargetSpec

    spec = RetargetSpec(ee_frame="palm", joint_names=("a", "b", "c"), arm_joints=(), hand_joints=("a", "b", "c"),
                        q_lower=[0, 0, 0], q_upper=[1, 1, 1], v_max=[1, 1, 1], fingertip_frames=("tip",),
                        fingertip_keypoints=(8,), side="right")
    fps, T = 10.0, 11
    q = np.full((T, 3), 0.5)  # b stays mid-range and still
    q[:7, 0] = 1.0  # a: at its upper limit in 7 of 11 frames
    q[:4, 2] = 0.1 * np.arange(4)  # c: at 1 rad/s for 3 of 10 steps only
    warnings = saturation_warnings(q, spec, fps)
    assert len(warnings) == 1 and "position" in warnings[0] and "a (7 of 11 frames)" in warnings[0]
    q[:, 2] = 0.09 * np.arange(T)  # c: 0.9 rad/s throughout, below its limit
    assert len(saturation_warnings(q, spec, fps)) == 1
    q[:, 2] = np.minimum(0.1 * np.arange(T), 0.9)  # c: at 1 rad/s for 9 of 10 steps
    warnings = saturation_warnings(q, spec, fps)
    assert len(warnings) == 2 and "velocity" in warnings[1] and "c (9 of 10 steps)" in warnings[1]
