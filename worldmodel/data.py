"""The training-example format (one ``.npz`` per clip) and a Dataset over a directory of clips."""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from worldmodel.errors import WorldModelError
from worldmodel.layouts import CARRY_STREAM, RENDERED_STREAMS, STATIC_STREAM, Layout, check_streams
from worldmodel.metrics import clip_moving_mask, robot_mask

SPLITS = ("train", "heldout")
IMAGE_KEYS = ("video", STATIC_STREAM, CARRY_STREAM, *RENDERED_STREAMS)


def save_clip(path: str | os.PathLike, *, video: np.ndarray, static_rgb: np.ndarray,
              robot_rgb: np.ndarray | None = None, eef_depth: np.ndarray | None = None,
              scene_depth: np.ndarray | None = None, state: np.ndarray | None = None,
              text: str = "", split: str = "train", episode: str = "", carry_rgb: np.ndarray | None = None) -> None:
    """Validate and write one training clip atomically.

    Image arrays are (T, H, W, 3) uint8 (depth already encoded as an image); ``state`` is (T, D). ``carry_rgb``:
    the static RGB with what the robot carries moved along, which evaluation gives a model in its place.
    """
    images = {"video": video, STATIC_STREAM: static_rgb, CARRY_STREAM: carry_rgb, "robot_rgb": robot_rgb,
              "eef_depth": eef_depth, "scene_depth": scene_depth}
    arrays: dict[str, np.ndarray] = {}
    for key, value in images.items():
        if value is None:
            continue
        value = np.asarray(value)
        if value.dtype != np.uint8 or value.ndim != 4 or value.shape[-1] != 3:
            raise WorldModelError(f"{key} must be (T, H, W, 3) uint8, got {value.shape} {value.dtype}")
        if value.shape != np.shape(video):
            raise WorldModelError(f"{key} has shape {value.shape} but video has {np.shape(video)}; "
                                  "all streams must be aligned frame by frame")
        arrays[key] = value
    n_frames = arrays["video"].shape[0]
    state = np.zeros((n_frames, 0), np.float32) if state is None else np.asarray(state, np.float32)
    if state.ndim != 2 or state.shape[0] != n_frames or not np.isfinite(state).all():
        raise WorldModelError(f"state must be finite (T={n_frames}, D) float32, got {state.shape}")
    if split not in SPLITS:
        raise WorldModelError(f"split {split!r} is not one of {', '.join(SPLITS)}")
    arrays.update(state=state, text=np.str_(text), split=np.str_(split), episode=np.str_(episode))
    _atomic_savez(Path(path), arrays)


def _atomic_savez(path: Path, arrays: dict[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp.npz", dir=path.parent)
    os.close(fd)
    try:
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def load_clip(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Every array of one clip file (pickles refused)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise WorldModelError(f"{path}: not a readable clip .npz ({exc})") from None


def pad_state(state: np.ndarray, dim: int) -> np.ndarray:
    """(T, D <= dim) -> (T, dim) float32, zero-padded: the state of an embodiment with fewer hand joints."""
    padded = np.zeros((len(state), dim), np.float32)
    padded[:, :np.shape(state)[1]] = state
    return padded


def to_unit_range(frames: np.ndarray) -> torch.Tensor:
    """(T, H, W, 3) uint8 -> (3, T, H, W) float32 in [-1, 1]."""
    return torch.from_numpy(np.ascontiguousarray(frames)).permute(3, 0, 1, 2).float().div(127.5).sub(1.0)


def to_uint8(video: torch.Tensor) -> np.ndarray:
    """(3, T, H, W) in [-1, 1] -> (T, H, W, 3) uint8."""
    scaled = ((video.float().clamp(-1, 1) + 1.0) * 127.5).round().to(torch.uint8)
    return scaled.permute(1, 2, 3, 0).cpu().numpy()


class ClipDataset(Dataset):
    """Clips of one split in a directory (recursively, sorted by path), as tensors for ``layout``.

    An item is ``{"video": (3,T,H,W), "streams": (3S,T,H,W), "state": (T,D)}``: images in [-1, 1],
    streams in ``layout.required`` order (static RGB first); with ``moving``, also ``"moving"``: the
    (T,H,W) bool moving-object pixels of ``metrics.clip_moving_mask`` (clips must have ``robot_rgb``);
    with ``focus``, also ``"focus"``: those pixels united with the rendered robot's, (T,H,W) bool; with
    ``carry``, also ``"carry"``: the clip's decided carry (its static RGB with what the robot moves), (3,T,H,W).
    States of different sizes (embodiments with more or fewer hand joints) are zero-padded to ``state_dim``
    (default: the largest in the split).
    """

    def __init__(self, root: str | os.PathLike, split: str, layout: Layout, moving: bool = False,
                 focus: bool = False, state_dim: int | None = None, carry: bool = False):
        if split not in SPLITS:
            raise WorldModelError(f"split {split!r} is not one of {', '.join(SPLITS)}")
        root = Path(root)
        if not root.is_dir():
            raise WorldModelError(f"{root}: no such clips directory; make one with `h2r prepare`")
        self.layout = layout
        headers = {p: _header(p) for p in sorted(root.rglob("*.npz"))}
        self.paths = [p for p, (clip_split, _) in headers.items() if clip_split == split]
        if not self.paths:
            raise WorldModelError(f"{root}: no {split!r} clips (*.npz written by worldmodel.data.save_clip)")
        first = load_clip(self.paths[0])
        check_streams(layout, {k for k in IMAGE_KEYS if k in first}, f"clip {self.paths[0].name}")
        if (moving or focus) and "robot_rgb" not in first:
            raise WorldModelError(f"clip {self.paths[0].name} has no robot_rgb, which the moving-object loss weight "
                                  "and robot-centred crops need; prepare clips with a robot render, or train with "
                                  "moving_weight 1 and crop_hw [0, 0]")
        if carry and CARRY_STREAM not in first:
            raise WorldModelError(f"clip {self.paths[0].name} has no {CARRY_STREAM} (the decided carry), which "
                                  "carry_share needs; prepare the clips again without --no-carry, or set carry_share: 0")
        self.moving, self.focus, self.carry = moving, focus, carry
        self.shape = tuple(first["video"].shape)  # (T, H, W, 3)
        widest = max(headers[p][1] for p in self.paths)
        if state_dim is not None and widest > state_dim:
            raise WorldModelError(f"{root}: {split!r} clips have states of up to {widest} values, more than the "
                                  f"model's {state_dim}; use clips of the embodiments the model was trained on")
        self.state_dim = widest if state_dim is None else state_dim

    def __len__(self) -> int:
        return len(self.paths)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        clip = load_clip(self.paths[index])
        if tuple(clip["video"].shape) != self.shape:
            raise WorldModelError(f"{self.paths[index]}: video shape {clip['video'].shape} differs from "
                                  f"{self.shape} of the first clip; prepare all clips at one size")
        streams = torch.cat([to_unit_range(clip[name]) for name in self.layout.required], dim=0)
        item = {"video": to_unit_range(clip["video"]), "streams": streams,
                "state": torch.from_numpy(pad_state(clip["state"], self.state_dim))}
        if self.carry:
            item["carry"] = to_unit_range(clip[CARRY_STREAM])
        if self.moving or self.focus:
            moving = clip_moving_mask(clip)
            if self.moving:
                item["moving"] = torch.from_numpy(moving)
            if self.focus:
                item["focus"] = torch.from_numpy(moving | robot_mask(clip["robot_rgb"]))
        return item


def _header(path: Path) -> tuple[str, int]:
    """A clip file's split and state size, read without its images."""
    try:
        with np.load(path, allow_pickle=False) as data:
            split = str(data["split"]) if "split" in data.files else "train"
            return split, int(data["state"].shape[1]) if "state" in data.files else 0
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise WorldModelError(f"{path}: not a readable clip .npz ({exc})") from None
