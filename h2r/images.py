"""Image-sequence helpers shared by the stages."""

from __future__ import annotations

import cv2
import numpy as np

INTERPOLATION = {"area": cv2.INTER_AREA, "nearest": cv2.INTER_NEAREST, "cubic": cv2.INTER_CUBIC}


def resize_frames(frames: np.ndarray, height: int, width: int, mode: str = "area") -> np.ndarray:
    """Resize (T, H, W[, C]) frames to (T, height, width[, C]).

    ``mode``: ``area`` (averaging; images being shrunk), ``nearest`` (depth, labels, masks) or
    ``cubic`` (images being enlarged for viewing).
    """
    if frames.shape[1:3] == (height, width):
        return frames
    return np.stack([cv2.resize(f, (width, height), interpolation=INTERPOLATION[mode]) for f in frames])
