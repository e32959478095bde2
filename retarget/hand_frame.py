"""The palm frame of a human hand from its 21 keypoints, and left/right mirroring.

The frame follows the palm convention of :mod:`retarget.spec`: x is the least-squares normal of the
plane through the wrist and the index, middle, ring and little MCPs (keypoints 0, 5, 9, 13, 17), signed
toward the palm; z is wrist → middle MCP made orthogonal to x (Gram–Schmidt); y = z × x. It is
estimated for a right hand; a left hand is mirrored into a right hand (x → -x in the camera frame),
estimated, and mirrored back.
"""

from __future__ import annotations

import numpy as np

WRIST, INDEX_MCP, MIDDLE_MCP, RING_MCP, LITTLE_MCP = 0, 5, 9, 13, 17
PALM_KEYPOINTS = (WRIST, INDEX_MCP, MIDDLE_MCP, RING_MCP, LITTLE_MCP)
MIRROR = np.diag([-1.0, 1.0, 1.0])  # reflection of the camera frame across its y-z plane
FLIP_Y = np.diag([1.0, -1.0, 1.0])  # keeps a mirrored frame a proper rotation

# MCP keypoints in the right-hand palm frame of an average adult hand (metres): in the palm plane x = 0,
# the middle MCP on the z axis (z is wrist → middle MCP by definition).
CANONICAL_MCP_PALM = {
    INDEX_MCP: (0.0, 0.022, 0.087),
    MIDDLE_MCP: (0.0, 0.0, 0.090),
    RING_MCP: (0.0, -0.020, 0.085),
    LITTLE_MCP: (0.0, -0.038, 0.078),
}


def mirror_keypoints(keypoints: np.ndarray) -> np.ndarray:
    """Mirror keypoints ``(..., 3)`` across the camera's y-z plane (a left hand becomes a right hand)."""
    return keypoints @ MIRROR


def _right_palm_rotation(palm_points: np.ndarray) -> np.ndarray:
    """``R_cam_palm (T, 3, 3)`` of right hands from their wrist and index, middle, ring, little MCPs (T, 5, 3)."""
    wrist, index, middle, _, little = (palm_points[:, i] for i in range(5))
    centred = palm_points - palm_points.mean(axis=1, keepdims=True)
    normal = np.linalg.svd(centred)[2][:, 2]  # (T, 3) least-squares plane normal
    along = middle - wrist
    toward_thumb = index - little
    sign = np.sign(np.einsum("ti,ti->t", normal, np.cross(toward_thumb, along)))
    x = normal * np.where(sign == 0, 1.0, sign)[:, None]
    z = along - np.einsum("ti,ti->t", along, x)[:, None] * x  # Gram–Schmidt against the normal
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2)


def palm_poses(keypoints: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
    """``(T_cam_palm (T, 4, 4), valid (T,))`` from keypoints ``(T, 21, 3)``; invalid frames are NaN."""
    points = keypoints[:, PALM_KEYPOINTS]  # (T, 5, 3)
    valid = np.isfinite(points).all(axis=(1, 2))
    if side == "left":
        points = mirror_keypoints(points)
    T = np.full((len(keypoints), 4, 4), np.nan)
    T[:, 3] = (0.0, 0.0, 0.0, 1.0)
    if valid.any():
        R = _right_palm_rotation(points[valid])
        if side == "left":
            R = MIRROR @ R @ FLIP_Y
        T[valid, :3, :3] = R
        T[valid, :3, 3] = keypoints[valid, WRIST]
    return T, valid


def canonical_palm_keypoints(T_cam_palm: np.ndarray, side: str) -> dict[int, np.ndarray]:
    """MCP keypoints ``{index: (T, 3)}`` of an average hand whose palm frame is ``T_cam_palm (T, 4, 4)``."""
    mirror = FLIP_Y if side == "left" else np.eye(3)
    return {k: T_cam_palm[:, :3, :3] @ (mirror @ np.array(p)) + T_cam_palm[:, :3, 3]
            for k, p in CANONICAL_MCP_PALM.items()}
