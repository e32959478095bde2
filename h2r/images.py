"""Image-sequence helpers shared by the stages."""

from __future__ import annotations

import cv2
import numpy as np


def resize_frames(frames: np.ndarray, height: int, width: int, nearest: bool = False) -> np.ndarray:
    """Resize (T, H, W[, C]) frames to (T, height, width[, C]): area averaging, or nearest (depth, labels)."""
    if frames.shape[1:3] == (height, width):
        return frames
    mode = cv2.INTER_NEAREST if nearest else cv2.INTER_AREA
    return np.stack([cv2.resize(f, (width, height), interpolation=mode) for f in frames])
