"""Videos for people to watch: H.264 mp4 writing (atomic) and reading."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import numpy as np

from h2r.errors import H2RError
from h2r.io import atomic_file


def even_size(height: int, width: int) -> tuple[int, int]:
    """The nearest even (H, W) at or above 2: H.264 with yuv420p wants even sizes."""
    return max(2, 2 * round(height / 2)), max(2, 2 * round(width / 2))


def write_mp4(path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float) -> None:
    """Write RGB uint8 frames (H, W, 3), all one even size, as an H.264 mp4 at ``fps``, atomically."""
    with Mp4Writer(path, fps) as video:
        for frame in frames:
            video.append(frame[None])


class Mp4Writer:
    """An H.264 mp4 written chunk by chunk (`append` (n, H, W, 3) uint8 frames), as `write_mp4` writes it;
    atomic (a context manager: the file appears only if the block succeeds)."""

    def __init__(self, path: str | os.PathLike, fps: float):
        self._stack = contextlib.ExitStack()
        with contextlib.ExitStack() as opening:  # closes what was opened if opening fails
            tmp = opening.enter_context(atomic_file(path, ".mp4"))
            self._writer = opening.enter_context(imageio.get_writer(
                tmp, format="FFMPEG", fps=float(fps), codec="libx264", quality=7, macro_block_size=1,
                ffmpeg_log_level="error", output_params=["-preset", "veryfast"]))
            self._stack = opening.pop_all()

    def append(self, frames: np.ndarray) -> None:
        """Encode the next frames (n, H, W, 3) uint8."""
        for frame in frames:
            self._writer.append_data(np.ascontiguousarray(frame, dtype=np.uint8))

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> bool:
        return bool(self._stack.__exit__(exc_type, exc, tb))


def read_mp4(path: str | os.PathLike) -> tuple[np.ndarray, float]:
    """All frames (T, H, W, 3) uint8 and the fps of a video file."""
    path = Path(path)
    try:
        with imageio.get_reader(path, format="FFMPEG") as reader:
            fps = float(reader.get_meta_data().get("fps", 0.0))
            frames = np.stack([np.asarray(f) for f in reader])
    except (OSError, RuntimeError, ValueError) as exc:
        raise H2RError(f"{path}: not a readable video ({exc})") from None
    return frames, fps
