"""The streams bundle: a directory holding the four aligned conditioning streams and the robot's masks.

Layout (written atomically: a temporary sibling directory renamed into place):

- ``static_rgb.npz`` (T, H, W, 3) uint8 — the scene without hand or robot (a fixed camera stores one
  frame, ``static_frames`` = 1 in ``meta.json``; it is repeated on load);
- ``scene_depth.npz`` (T or 1, H, W) float32 metres, 0 = unknown;
- ``robot_rgb.npz`` (T, H, W, 3) uint8 lit robot on black; ``robot_depth.npz`` / ``eef_depth.npz``
  (T, H, W) float32 metres, 0 = no robot / no end effector; ``robot_seg.npz`` (T, H, W) int16 index
  into ``meta["seg_links"]``, -1 = background;
- ``meta.json``: ``K``, ``image_size`` [H, W], ``fps``, ``num_frames``, ``static_frames``, ``robot``,
  ``seg_links`` and ``seg_is_eef`` (per segmentation index), ``camera`` ("fixed" | "moving"), ``depth_encoding`` (the ``render.depth`` range used for previews and models),
  ``provenance`` (free-form: inputs, command, versions);
- ``preview.mp4`` (H.264, for people): static | robot RGB | eef depth | scene depth, side by side.

Each array file is a compressed npz holding one array under its stream name.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from h2r.errors import H2RError
from h2r.formats.video import even_size, write_mp4
from h2r.io import atomic_dir, load_json, load_npz, save_json, save_npz
from render.depth import FAR_M, NEAR_M, encode_depth

STREAMS = {"static_rgb": np.uint8, "scene_depth": np.float32, "robot_rgb": np.uint8, "robot_depth": np.float32,
           "eef_depth": np.float32, "robot_seg": np.int16}
PREVIEW_MAX_WIDTH = 480  # per panel


@dataclass(frozen=True, eq=False)
class StreamsBundle:
    """Aligned streams of one clip (shapes in the module docstring) and their ``meta`` (see ``meta.json``)."""

    static_rgb: np.ndarray
    scene_depth: np.ndarray
    robot_rgb: np.ndarray
    robot_depth: np.ndarray
    eef_depth: np.ndarray
    robot_seg: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        T, H, W = np.shape(self.robot_depth)[:3] if np.ndim(self.robot_depth) == 3 else (0, 0, 0)
        if T == 0:
            raise H2RError(f"robot_depth must be (T >= 1, H, W), got {np.shape(self.robot_depth)}")
        for name, dtype in STREAMS.items():
            value = np.asarray(getattr(self, name))
            tail = (H, W, 3) if name.endswith("rgb") else (H, W)
            frames = (T, 1) if name in ("static_rgb", "scene_depth") else (T,)
            if value.shape[1:] != tail or value.shape[0] not in frames or value.dtype != dtype:
                raise H2RError(f"stream {name} must be ({T}, {', '.join(map(str, tail))}) {np.dtype(dtype).name}, "
                               f"got {value.shape} {value.dtype}")

    @property
    def num_frames(self) -> int:
        return len(self.robot_depth)


def _single_frame(frames: np.ndarray) -> np.ndarray:
    """One frame (1, ...) if every frame equals the first, else ``frames``."""
    return frames[:1] if all(np.array_equal(frames[0], f) for f in frames[1:]) else frames


def check_output(path: str | os.PathLike, overwrite: bool) -> None:
    """Fail early (before any rendering) if ``path`` may not be written."""
    path = Path(path)
    if path.exists() and (not path.is_dir() or (any(path.iterdir()) and not overwrite)):
        raise H2RError(f"{path}: exists and is not an empty folder; pass --overwrite or choose another output")


def save_streams(path: str | os.PathLike, bundle: StreamsBundle, overwrite: bool = False,
                 preview_fps: float | None = None) -> Path:
    """Write ``bundle`` as a streams directory at ``path`` (atomically; nothing half written)."""
    path = Path(path)
    static_rgb, scene_depth = _single_frame(np.asarray(bundle.static_rgb)), _single_frame(np.asarray(bundle.scene_depth))
    arrays = {name: np.asarray(getattr(bundle, name)) for name in STREAMS}
    arrays.update(static_rgb=static_rgb, scene_depth=scene_depth)
    meta = {**bundle.meta, "num_frames": bundle.num_frames, "image_size": list(bundle.robot_depth.shape[1:]),
            "static_frames": int(min(len(static_rgb), len(scene_depth))),
            "depth_encoding": {"near_m": NEAR_M, "far_m": FAR_M}}
    with atomic_dir(path, overwrite=overwrite) as tmp:
        for name, value in arrays.items():
            save_npz(tmp / f"{name}.npz", {name: value})
        save_json(tmp / "meta.json", meta)
        write_preview(tmp / "preview.mp4", bundle, fps=preview_fps or float(bundle.meta.get("fps", 16.0)))
    return path


def load_streams(path: str | os.PathLike) -> StreamsBundle:
    """Read a streams directory; static streams stored as one frame are repeated to ``num_frames``."""
    path = Path(path)
    if not (path / "meta.json").is_file():
        raise H2RError(f"{path}: not a streams bundle (no meta.json); write one with `h2r render`")
    meta = load_json(path / "meta.json")
    if not isinstance(meta, dict):
        raise H2RError(f"{path / 'meta.json'}: expected a JSON object of the streams' camera, size and robot; "
                       "write the bundle again with `h2r render`")
    arrays = {}
    for name in STREAMS:
        data = load_npz(path / f"{name}.npz")
        if name not in data:
            raise H2RError(f"{path / (name + '.npz')}: missing array {name!r}")
        arrays[name] = data[name]
    T = len(arrays["robot_depth"])
    for name in ("static_rgb", "scene_depth"):
        if len(arrays[name]) == 1 and T > 1:
            arrays[name] = np.repeat(arrays[name], T, axis=0)
    return StreamsBundle(**arrays, meta=meta)


def _depth_panel(depth_m: np.ndarray) -> np.ndarray:
    code = encode_depth(depth_m)[..., 0]
    coloured = cv2.applyColorMap(code, cv2.COLORMAP_TURBO)[..., ::-1]
    return np.where(code[..., None] > 0, coloured, 0).astype(np.uint8)


def write_preview(path: str | os.PathLike, bundle: StreamsBundle, fps: float) -> None:
    """An H.264 mp4 of static | robot RGB | eef depth | scene depth (depth in the turbo colour map)."""
    T, H, W = bundle.robot_depth.shape
    scale = min(1.0, PREVIEW_MAX_WIDTH / W)
    h, w = even_size(H * scale, W * scale)

    def frame(t: int) -> np.ndarray:
        panels = [bundle.static_rgb[min(t, len(bundle.static_rgb) - 1)], bundle.robot_rgb[t],
                  _depth_panel(bundle.eef_depth[t]), _depth_panel(bundle.scene_depth[min(t, len(bundle.scene_depth) - 1)])]
        return np.hstack([cv2.resize(p, (w, h), interpolation=cv2.INTER_AREA) for p in panels])

    write_mp4(path, (frame(t) for t in range(T)), fps)
