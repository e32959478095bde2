"""Synthetic push clips: a red square (the "robot") slides right and pushes a blue square."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from worldmodel.data import save_clip

ROBOT_COLOUR = (230, 40, 40)
OBJECT_COLOUR = (40, 60, 230)


def background(height: int, width: int) -> np.ndarray:
    """A fixed smooth colour gradient, (H, W, 3) uint8."""
    y, x = np.mgrid[0:height, 0:width]
    return np.stack([60 + 80 * x / width, 90 + 60 * y / height, 120 + 0 * x], axis=-1).astype(np.uint8)


def push_clip(frames: int, height: int, width: int, row: int, speed: float, size: int = 6,
              robot_x0: int = 2, object_row: int | None = None, object_x0: int | None = None
              ) -> dict[str, np.ndarray]:
    """The aligned streams of one clip: video, static_rgb, robot_rgb, eef_depth, scene_depth, state.

    The object sits at ``object_row`` (default: the robot's row) and is pushed only when the robot's
    row band overlaps it.
    """
    object_row = row if object_row is None else object_row
    object_x0 = width // 2 if object_x0 is None else object_x0
    contact = abs(row - object_row) < size
    bg = background(height, width)
    video = np.repeat(bg[None], frames, axis=0)
    robot_rgb = np.zeros_like(video)
    eef_depth = np.zeros_like(video)
    state = np.zeros((frames, 2), np.float32)
    static = bg.copy()
    static[object_row:object_row + size, object_x0:object_x0 + size] = OBJECT_COLOUR
    for t in range(frames):
        rx = round(robot_x0 + speed * t)
        ox = max(object_x0, rx + size) if contact else object_x0  # pushed once the robot touches it
        video[t, object_row:object_row + size, ox:ox + size] = OBJECT_COLOUR
        video[t, row:row + size, rx:rx + size] = ROBOT_COLOUR
        robot_rgb[t, row:row + size, rx:rx + size] = ROBOT_COLOUR
        eef_depth[t, row:row + size, rx:rx + size] = 200
        state[t] = (rx / width, row / height)
    scene_depth = np.repeat(np.repeat((bg[..., :1] // 2 + 40), 3, axis=-1)[None], frames, axis=0)
    return {"video": video, "static_rgb": np.repeat(static[None], frames, axis=0), "robot_rgb": robot_rgb,
            "eef_depth": eef_depth, "scene_depth": scene_depth, "state": state}


def write_clips(root: Path, frames: int, height: int, width: int, rows: list[int], speeds: list[float],
                heldout: int = 0, object_row: int | None = None) -> Path:
    """One clip per (row, speed); the last ``heldout`` go to the held-out split."""
    root.mkdir(parents=True, exist_ok=True)
    for i, (row, speed) in enumerate(zip(rows, speeds)):
        split = "heldout" if i >= len(rows) - heldout else "train"
        streams = push_clip(frames, height, width, row, speed, object_row=object_row)
        save_clip(root / f"clip_{i:03d}.npz", **streams,
                  text="a red block pushes a blue block", split=split, episode=f"ep{i}")
    return root
