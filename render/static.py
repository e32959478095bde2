"""Static context for a fixed camera: the scene with the hand removed (clean plate) and its depth.

Every pixel takes its value from the earliest frame in which the hand does not cover it (so the plate
shows the scene as it was at the start, before objects moved); pixels the hand never uncovers are
filled by an inpainter. The inpainter is pluggable: anything with the ``Inpainter`` call signature,
for example a learned video inpainter wrapped in a small class, can replace the OpenCV default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from render.errors import RenderError


class Inpainter(Protocol):
    """Fills the ``missing (H, W) bool`` pixels of an image: ``(H, W, 3) uint8`` or depth ``(H, W) float32``."""

    def __call__(self, image: np.ndarray, missing: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class OpenCVInpainter:
    """OpenCV's classical inpainting (Telea's fast marching, or Navier-Stokes)."""

    radius_px: int = 5
    method: str = "telea"

    def __post_init__(self) -> None:
        if self.method not in ("telea", "ns"):
            raise RenderError(f"unknown inpainting method {self.method!r}; choose one of: telea, ns")

    def __call__(self, image: np.ndarray, missing: np.ndarray) -> np.ndarray:
        if not missing.any():
            return image
        if missing.all():
            raise RenderError("nothing to inpaint from: every pixel is missing (hand mask covers the whole image?)")
        flag = cv2.INPAINT_TELEA if self.method == "telea" else cv2.INPAINT_NS
        mask = missing.astype(np.uint8)
        if image.ndim == 2:  # depth: through 16 bits over the known range (OpenCV's float Telea is unreliable)
            known = image[~missing]
            lo, span = float(known.min()), max(float(known.max() - known.min()), 1e-6)
            codes = np.rint((np.clip(image, lo, lo + span) - lo) / span * 65535).astype(np.uint16)
            filled = cv2.inpaint(codes, mask, self.radius_px, flag).astype(np.float32) / 65535 * span + lo
            return np.where(missing, filled, image).astype(np.float32)
        return cv2.inpaint(np.ascontiguousarray(image), mask, self.radius_px, flag)


@dataclass(frozen=True)
class CleanPlate:
    """The hand-free scene of a fixed camera.

    Attributes:
        rgb: (H, W, 3) uint8 static scene colour.
        depth_m: (H, W) float32 static scene depth in metres (None without a depth channel).
        inpainted: (H, W) bool pixels never seen without the hand, filled by the inpainter.
    """

    rgb: np.ndarray
    depth_m: np.ndarray | None
    inpainted: np.ndarray

    def repeat(self, num_frames: int) -> tuple[np.ndarray, np.ndarray | None]:
        """``static_rgb (T, H, W, 3)`` and ``scene_depth_m (T, H, W)`` (read-only views, no copies)."""
        rgb = np.broadcast_to(self.rgb, (num_frames, *self.rgb.shape))
        depth = None if self.depth_m is None else np.broadcast_to(self.depth_m, (num_frames, *self.depth_m.shape))
        return rgb, depth


def dilate(mask: np.ndarray, radius_px: int) -> np.ndarray:
    """Dilate each ``(T, H, W)`` or ``(H, W)`` boolean mask by a disc of ``radius_px``."""
    if radius_px <= 0:
        return mask.astype(bool)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_px + 1, 2 * radius_px + 1))
    frames = mask.reshape(-1, *mask.shape[-2:]).astype(np.uint8)
    return np.stack([cv2.dilate(f, kernel) for f in frames]).reshape(mask.shape).astype(bool)


def _earliest(frames: np.ndarray, usable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel, the value of ``frames (T, H, W, ...)`` at the first usable frame, and whether any was."""
    first = np.argmax(usable, axis=0)  # (H, W); 0 where none
    rows, cols = np.indices(first.shape)
    return frames[first, rows, cols], usable.any(axis=0)


def clean_plate(rgb: np.ndarray, hand_mask: np.ndarray, depth_m: np.ndarray | None = None,
                dilate_px: int = 4, inpainter: Inpainter | None = None) -> CleanPlate:
    """The static scene of a fixed-camera clip with the hand removed.

    Args:
        rgb: (T, H, W, 3) uint8 frames.
        hand_mask: (T, H, W) bool, True where the hand (or arm) covers the scene.
        depth_m: Optional (T, H, W) float32 depth in metres, 0 or NaN = invalid.
        dilate_px: Grow the hand mask by this many pixels first (mask edges, shadows, blur).
        inpainter: Fills pixels never uncovered (default ``OpenCVInpainter()``).
    """
    rgb, hand_mask = np.asarray(rgb), np.asarray(hand_mask, dtype=bool)
    if rgb.ndim != 4 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
        raise RenderError(f"rgb must be (T, H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    if hand_mask.shape != rgb.shape[:3]:
        raise RenderError(f"hand_mask must be (T, H, W) = {rgb.shape[:3]} like rgb, got {hand_mask.shape}")
    if depth_m is not None and np.shape(depth_m) != rgb.shape[:3]:
        raise RenderError(f"depth must be (T, H, W) = {rgb.shape[:3]} like rgb, got {np.shape(depth_m)}")
    builder = PlateBuilder(dilate_px, inpainter)
    builder.add(rgb, hand_mask, depth_m)
    return builder.plate()


class PlateBuilder:
    """`clean_plate` over a clip fed in chunks of frames (`add`), holding one frame's plate: the same result."""

    def __init__(self, dilate_px: int = 4, inpainter: Inpainter | None = None):
        self.dilate_px, self.inpainter = dilate_px, inpainter or OpenCVInpainter()
        self._rgb: tuple[np.ndarray, np.ndarray] | None = None  # plate so far, and where it is seen
        self._depth: tuple[np.ndarray, np.ndarray] | None = None

    def add(self, rgb: np.ndarray, hand_mask: np.ndarray, depth_m: np.ndarray | None = None) -> None:
        """The next frames: ``rgb (n, H, W, 3)`` uint8, ``hand_mask (n, H, W)`` bool, ``depth_m (n, H, W)``."""
        free = ~dilate(np.asarray(hand_mask, dtype=bool), self.dilate_px)
        self._rgb = _first_seen(self._rgb, np.asarray(rgb), free)
        if depth_m is not None:
            depth = np.nan_to_num(np.asarray(depth_m, dtype=np.float32), nan=0.0)
            self._depth = _first_seen(self._depth, depth, free & (depth > 0))

    def plate(self) -> CleanPlate:
        """The plate of every frame added, pixels never seen inpainted."""
        if self._rgb is None:
            raise RenderError("no frames were added to the clean plate")
        plate, seen = self._rgb
        depth_plate = None if self._depth is None else self.inpainter(self._depth[0], ~self._depth[1])
        return CleanPlate(self.inpainter(plate, ~seen), depth_plate, ~seen)


def _first_seen(so_far: tuple[np.ndarray, np.ndarray] | None, frames: np.ndarray, usable: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(value, seen)`` per pixel at its first usable frame: ``so_far``'s where seen, else these frames'."""
    value, seen = _earliest(frames, usable)
    if so_far is None:
        return value, seen
    old_value, old_seen = so_far
    return np.where(_expand(old_seen, value), old_value, value), old_seen | seen


def _expand(mask: np.ndarray, like: np.ndarray) -> np.ndarray:
    return mask.reshape(mask.shape + (1,) * (like.ndim - mask.ndim))
