"""A hand mask from 3D hand keypoints: a drawn silhouette (bones, palm, forearm stub), projected with K.

For clips that carry no segmentation: bones become thick lines whose width in pixels follows the
keypoint depth, the palm polygon is filled, and a stub of forearm extends from the wrist away from the
fingers. Keypoints are the 21 MediaPipe landmarks (wrist; thumb 1-4; index 5-8; middle 9-12;
ring 13-16; little 17-20) in the camera frame, metres; NaN = unseen.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from render.camera import Camera
from render.errors import RenderError

BONES = ((0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (9, 10), (10, 11), (11, 12),
         (13, 14), (14, 15), (15, 16), (0, 17), (17, 18), (18, 19), (19, 20), (5, 9), (9, 13), (13, 17))
PALM = (0, 1, 5, 9, 13, 17)
WRIST, MIDDLE_MCP = 0, 9


@dataclass(frozen=True)
class HandSilhouette:
    """Sizes of the drawn hand, in metres."""

    finger_width_m: float = 0.022
    forearm_length_m: float = 0.25
    forearm_width_m: float = 0.07


def _line(mask: np.ndarray, camera: Camera, a: np.ndarray, b: np.ndarray, width_m: float) -> None:
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or min(a[2], b[2]) <= 1e-3:
        return
    (ua, va), (ub, vb) = camera.project(np.stack([a, b]))
    width_px = camera.K[0, 0] * width_m / (0.5 * (a[2] + b[2]))
    thickness = int(np.clip(round(width_px), 1, 4 * max(camera.height, camera.width)))
    cv2.line(mask, (round(ua), round(va)), (round(ub), round(vb)), 1, thickness, cv2.LINE_8)


def hand_mask_from_keypoints(keypoints_cam: np.ndarray, camera: Camera,
                             silhouette: HandSilhouette = HandSilhouette()) -> np.ndarray:
    """Rasterise the hand silhouette of ``keypoints_cam (T, 21, 3)`` into masks ``(T, H, W)`` bool."""
    keypoints = np.asarray(keypoints_cam, dtype=np.float64)
    if keypoints.ndim != 3 or keypoints.shape[1:] != (21, 3):
        raise RenderError(f"keypoints must be (T, 21, 3) in the camera frame, got {keypoints.shape}")
    masks = np.zeros((len(keypoints), camera.height, camera.width), np.uint8)
    for mask, kp in zip(masks, keypoints):
        for i, j in BONES:
            _line(mask, camera, kp[i], kp[j], silhouette.finger_width_m)
        palm = kp[list(PALM)]
        if np.all(np.isfinite(palm)) and np.all(palm[:, 2] > 1e-3):
            cv2.fillPoly(mask, [np.rint(camera.project(palm)).astype(np.int32)], 1)
        direction = kp[WRIST] - kp[MIDDLE_MCP]
        length = np.linalg.norm(direction)
        if silhouette.forearm_length_m > 0 and np.isfinite(length) and length > 0:
            elbow_side = kp[WRIST] + direction / length * silhouette.forearm_length_m
            _line(mask, camera, kp[WRIST], elbow_side, silhouette.forearm_width_m)
    return masks.astype(bool)
