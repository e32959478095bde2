"""Tiny clips for batch tests: the example clip cut to a few frames and shrunk to 48x64."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from h2r.formats.hand_clip import HandClip, load_hand_clip, save_hand_clip

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "hand_clip.npz"
FRAMES, H, W = 5, 48, 64


def tiny_clip(start: int) -> HandClip:
    """``FRAMES`` frames of the example from ``start``, resized to (H, W) with the intrinsics scaled to match."""
    clip = load_hand_clip(EXAMPLE)
    sy, sx = H / clip.image_size[0], W / clip.image_size[1]
    K = np.diag([sx, sy, 1.0]) @ clip.K
    frames = slice(start, start + FRAMES)

    def resize(images: np.ndarray, interpolation: int) -> np.ndarray:
        return np.stack([cv2.resize(f, (W, H), interpolation=interpolation) for f in images])

    return HandClip(keypoints=clip.keypoints[frames], fps=clip.fps, K=K, image_size=(H, W),
                    rgb=resize(clip.rgb[frames], cv2.INTER_AREA),
                    depth=resize(clip.depth[frames], cv2.INTER_NEAREST),
                    hand_mask=resize(clip.hand_mask[frames].astype(np.uint8), cv2.INTER_NEAREST).astype(bool),
                    side=clip.side, text=f"{clip.text} (from frame {start})")


def write_clips(folder: Path, count: int, corrupt: tuple[int, ...] = ()) -> list[Path]:
    """``count`` tiny clips ``clip_<i>.npz`` in ``folder``; those in ``corrupt`` are truncated files."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(count):
        path = folder / f"clip_{i}.npz"
        save_hand_clip(path, tiny_clip(8 * i))
        if i in corrupt:
            path.write_bytes(path.read_bytes()[:200])
        paths.append(path)
    return paths


@pytest.fixture(scope="session")
def clips_dir(tmp_path_factory) -> Path:
    """Six tiny clips, the fourth one corrupt."""
    folder = tmp_path_factory.mktemp("clips")
    write_clips(folder, 6, corrupt=(3,))
    return folder
