"""Palm frames from keypoints: exact on an ideal palm, robust to noise, mirrored for left hands."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from retarget.hand_frame import FLIP_Y, MIRROR, WRIST, canonical_palm_keypoints, mirror_keypoints, palm_poses


def random_poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = [pin.exp3(rng.normal(size=3)) for _ in range(n)]
    T[:, :3, 3] = rng.uniform([-0.3, -0.3, 0.4], [0.3, 0.3, 1.0], (n, 3))
    return T


def hand_keypoints(T_cam_palm: np.ndarray, side: str) -> np.ndarray:
    """A hand with the canonical palm, fingers curled toward +x and the thumb toward the thumb side."""
    kp = np.full((len(T_cam_palm), 21, 3), np.nan)
    kp[:, WRIST] = T_cam_palm[:, :3, 3]
    for index, value in canonical_palm_keypoints(T_cam_palm, side).items():
        kp[:, index] = value
    thumb_y = 0.06 if side == "right" else -0.06
    for index, local in ((4, (0.03, thumb_y, 0.08)), (12, (0.05, 0.0, 0.15))):
        kp[:, index] = T_cam_palm[:, :3, :3] @ np.array(local) + T_cam_palm[:, :3, 3]
    return kp


def angle(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    cos = (np.trace(np.swapaxes(R_a, 1, 2) @ R_b, axis1=1, axis2=2) - 1) / 2
    return np.arccos(np.clip(cos, -1, 1))


def test_ideal_palm_recovers_the_pose_exactly():
    for side in ("right", "left"):
        T_true = random_poses(50, 0)
        T, valid = palm_poses(hand_keypoints(T_true, side), side)
        assert valid.all()
        assert np.abs(T - T_true).max() < 1e-12


def test_right_hand_axes_follow_the_palm_convention():
    T, _ = palm_poses(hand_keypoints(random_poses(20, 1), "right"), "right")
    kp = hand_keypoints(random_poses(20, 1), "right")
    R = T[:, :3, :3]
    local_tip = np.einsum("tji,tj->ti", R, kp[:, 12] - kp[:, 0])
    local_thumb = np.einsum("tji,tj->ti", R, kp[:, 4] - kp[:, 0])
    assert (local_tip[:, 0] > 0).all(), "fingers flex toward +x (palm normal)"
    assert (local_tip[:, 2] > 0.1).all(), "z runs from the wrist to the fingers"
    assert (local_thumb[:, 1] > 0).all(), "y points toward the thumb on a right hand"
    assert np.allclose(np.linalg.det(R), 1.0)


def test_noise_moves_the_frame_little():
    T_true = random_poses(200, 2)
    kp = hand_keypoints(T_true, "right")
    noisy = kp + np.random.default_rng(3).normal(0, 0.002, kp.shape)
    T, _ = palm_poses(noisy, "right")
    error = np.degrees(angle(T[:, :3, :3], T_true[:, :3, :3])).mean()
    # The naive frame: normal from one cross product of wrist → index MCP and wrist → little MCP.
    z = noisy[:, 9] - noisy[:, 0]
    x = np.cross(noisy[:, 17] - noisy[:, 0], noisy[:, 5] - noisy[:, 0])
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    z -= np.einsum("ti,ti->t", z, x)[:, None] * x
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    naive = np.degrees(angle(np.stack([x, np.cross(z, x), z], axis=2), T_true[:, :3, :3])).mean()
    assert error < 3.5 and error < naive, (error, naive)


def test_left_hand_is_the_mirror_image_of_the_right():
    kp_right = hand_keypoints(random_poses(30, 4), "right")
    kp_right += np.random.default_rng(5).normal(0, 0.003, kp_right.shape)
    T_right, _ = palm_poses(kp_right, "right")
    T_left, _ = palm_poses(mirror_keypoints(kp_right), "left")
    assert np.allclose(T_left[:, :3, 3], T_right[:, :3, 3] @ MIRROR)
    assert np.allclose(T_left[:, :3, :3], MIRROR @ T_right[:, :3, :3] @ FLIP_Y)
    assert np.allclose(np.linalg.det(T_left[:, :3, :3]), 1.0)


def test_missing_palm_keypoints_make_a_frame_invalid():
    kp = hand_keypoints(random_poses(5, 6), "right")
    kp[2, 13] = np.nan
    T, valid = palm_poses(kp, "right")
    assert valid.tolist() == [True, True, False, True, True]
    assert np.isnan(T[2, :3]).all()
