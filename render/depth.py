"""THE depth-to-image encoding shared by training-clip preparation and inference.

A video model sees depth as an ordinary RGB video, so metric depth becomes a grey image:

* valid depth ``z`` in metres is clipped to ``[near_m, far_m]`` and mapped linearly to the codes
  ``255`` (at ``near_m``) down to ``1`` (at ``far_m``): nearer is brighter;
* invalid depth (0, NaN or negative: "no surface", e.g. background of end-effector depth) is code ``0``,
  black, i.e. "infinitely far";
* the code is repeated in the three channels.

Defaults (0.1 m to 2.5 m, 9.4 mm per code) cover table-top manipulation seen from a nearby camera.
``decode_depth`` inverts the encoding up to the quantisation step.
"""

from __future__ import annotations

import numpy as np

from render.errors import RenderError

NEAR_M = 0.1
FAR_M = 2.5
_MAX_CODE = 255


def _check_range(near_m: float, far_m: float) -> None:
    if not 0 <= near_m < far_m:
        raise RenderError(f"depth encoding needs 0 <= near < far, got near={near_m:g} m, far={far_m:g} m")


def encode_depth(depth_m: np.ndarray, near_m: float = NEAR_M, far_m: float = FAR_M) -> np.ndarray:
    """Encode metric depth ``(..., H, W)`` float metres as a grey image ``(..., H, W, 3)`` uint8."""
    _check_range(near_m, far_m)
    depth = np.asarray(depth_m, dtype=np.float32)
    valid = np.isfinite(depth) & (depth > 0)
    scaled = (far_m - np.clip(np.where(valid, depth, far_m), near_m, far_m)) / (far_m - near_m)  # 0 far .. 1 near
    code = np.where(valid, 1 + np.rint(scaled * (_MAX_CODE - 1)), 0).astype(np.uint8)
    return np.repeat(code[..., None], 3, axis=-1)


def decode_depth(image: np.ndarray, near_m: float = NEAR_M, far_m: float = FAR_M) -> np.ndarray:
    """Metric depth ``(..., H, W)`` float32 from an encoded image ``(..., H, W, 3)`` (channel mean); 0 = none."""
    _check_range(near_m, far_m)
    image = np.asarray(image)
    if image.ndim < 3 or image.shape[-1] != 3:
        raise RenderError(f"encoded depth must be (..., H, W, 3), got shape {image.shape}")
    code = np.rint(image.astype(np.float32).mean(axis=-1))
    depth = far_m - (code - 1) / (_MAX_CODE - 1) * (far_m - near_m)
    return np.where(code >= 1, depth, 0.0).astype(np.float32)
