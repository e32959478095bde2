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

import contextlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from h2r.errors import H2RError
from h2r.formats.video import Mp4Writer, even_size
from h2r.io import NpzWriter, atomic_dir, load_json, load_npz, save_json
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
    static_frames = min(len(_single_frame(np.asarray(bundle.static_rgb))),
                        len(_single_frame(np.asarray(bundle.scene_depth))))
    with StreamsWriter(path, bundle.num_frames, bundle.robot_depth.shape[1:], static_frames, bundle.meta, overwrite,
                       preview_fps) as writer:
        writer.append(bundle)
    return Path(path)


class StreamsWriter:
    """A streams directory written chunk by chunk: `append` bundles of consecutive frames (a fixed camera's
    ``static_frames`` = 1: its static streams are taken from the first). Written as `save_streams` writes it,
    atomically (a context manager: the directory appears only if the block succeeds)."""

    def __init__(self, path: str | os.PathLike, num_frames: int, image_size: tuple[int, int], static_frames: int,
                 meta: dict[str, Any], overwrite: bool = False, preview_fps: float | None = None):
        H, W = image_size
        self.num_frames, self.static_frames, self._written = num_frames, static_frames, 0
        with contextlib.ExitStack() as opening:  # closes what was opened if opening fails
            tmp = opening.enter_context(atomic_dir(path, overwrite=overwrite))
            save_json(tmp / "meta.json", {**meta, "num_frames": num_frames, "image_size": [H, W],
                                          "static_frames": static_frames,
                                          "depth_encoding": {"near_m": NEAR_M, "far_m": FAR_M}})
            self._arrays = {}
            for name, dtype in STREAMS.items():
                frames = static_frames if name in ("static_rgb", "scene_depth") else num_frames
                self._arrays[name] = opening.enter_context(NpzWriter(tmp / f"{name}.npz"))
                self._arrays[name].begin(name, (frames, H, W, 3) if name.endswith("rgb") else (frames, H, W), dtype)
            self._preview = opening.enter_context(Mp4Writer(tmp / "preview.mp4",
                                                            preview_fps or float(meta.get("fps", 16.0))))
            self._scale = min(1.0, PREVIEW_MAX_WIDTH / W)
            self._stack = opening.pop_all()

    def append(self, bundle: StreamsBundle) -> None:
        """The streams of the next ``bundle.num_frames`` frames."""
        for name, writer in self._arrays.items():
            frames = np.asarray(getattr(bundle, name))
            if name in ("static_rgb", "scene_depth") and self.static_frames == 1:
                if self._written:
                    continue
                frames = frames[:1]
            writer.append(frames)
        self._preview.append(preview_frames(bundle, self._scale))
        self._written += bundle.num_frames

    def __enter__(self) -> StreamsWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> bool:
        if exc_type is None and self._written != self.num_frames:
            exc = H2RError(f"the streams bundle got {self._written} of its {self.num_frames} frames")
            exc_type, tb = type(exc), None
            self._stack.__exit__(exc_type, exc, tb)
            raise exc
        return bool(self._stack.__exit__(exc_type, exc, tb))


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


def preview_frames(bundle: StreamsBundle, scale: float) -> np.ndarray:
    """``(T, h, w, 3)`` frames of the bundle's ``preview.mp4``, panels scaled by ``scale``."""
    T, H, W = bundle.robot_depth.shape
    h, w = even_size(H * scale, W * scale)

    def frame(t: int) -> np.ndarray:
        panels = [bundle.static_rgb[min(t, len(bundle.static_rgb) - 1)], bundle.robot_rgb[t],
                  _depth_panel(bundle.eef_depth[t]), _depth_panel(bundle.scene_depth[min(t, len(bundle.scene_depth) - 1)])]
        return np.hstack([cv2.resize(p, (w, h), interpolation=cv2.INTER_AREA) for p in panels])

    return np.stack([frame(t) for t in range(T)])
