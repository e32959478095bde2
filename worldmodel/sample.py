"""Generating a robot video from conditioning streams with a trained model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from worldmodel.config import resolution_shift, static_at_window_start
from worldmodel.data import pad_state, to_uint8, to_unit_range
from worldmodel.errors import WorldModelError
from worldmodel.flow import euler_sample, sampling_sigmas
from worldmodel.layouts import check_streams
from worldmodel.metrics import MOVING_THRESHOLD, robot_mask


def default_steps(model: nn.Module) -> int:
    """The step count a model samples with by default (its own schedule when it has one)."""
    return len(getattr(model, "schedule_sigmas", [])) or 20


def default_noise_scale(model: nn.Module) -> float:
    """The initial-noise scale a model samples with by default (its config's ``sample_noise_scale``, else 1)."""
    return float(getattr(model.config, "sample_noise_scale", 1.0))


@torch.no_grad()
def generate(model: nn.Module, conditions: dict[str, np.ndarray], state: np.ndarray | None = None,
             steps: int | None = None, seed: int = 0, guidance: float = 1.0,
             noise_scale: float | None = None) -> np.ndarray:
    """Sample a (T, H, W, 3) uint8 video from ``conditions`` (stream name -> (T, H, W, 3) uint8).

    The streams the model's layout needs must be present (``static_rgb`` plus rendered streams);
    ``state`` (T, D) is required by layouts that use it. Videos longer than the model's training
    clip are sampled window by window (the last window aligned to the end, keeping only its new
    frames), so every window is the length the model learned. Deterministic for a given ``seed``.
    ``noise_scale`` scales the initial noise: 1 samples the model, 0 follows the sampler's path from the noise's
    mean (the same video for every seed); None takes the model's own (`default_noise_scale`).
    """
    return generate_batch(model, [conditions], [state], steps, [seed], guidance, noise_scale=noise_scale)[0]


@torch.no_grad()
def generate_batch(model: nn.Module, conditions: list[dict[str, np.ndarray]], states: list[np.ndarray | None],
                   steps: int | None = None, seeds: list[int] | None = None, guidance: float = 1.0,
                   max_batch: int = 8, noise_scale: float | None = None) -> list[np.ndarray]:
    """`generate` for several videos at once: windows of equal shape share forward passes (up to
    ``max_batch`` at a time). Each video draws its noise from its own seed, as `generate` does.

    With a model whose config sets ``carry_scene`` (and a static context of one repeated frame), each window
    after the first takes as static context the last frame generated before it (its own first frame where
    windows overlap: `worldmodel.config.static_at_window_start`) where it changed the static context before, and
    that context on the rendered robot's pixels (`carried_scene`): an object moved stays moved."""
    seeds = seeds if seeds is not None else [0] * len(conditions)
    noise_scale = default_noise_scale(model) if noise_scale is None else noise_scale
    device = next(model.parameters()).device
    videos = [_plan(model, cond, state, seed) for cond, state, seed in zip(conditions, states, seeds, strict=True)]
    outputs = [np.zeros((v.frames, *v.size, 3), np.uint8) for v in videos]
    carries = [_carries(model, c["static_rgb"]) for c in conditions]
    carried: list[np.ndarray | None] = [None] * len(videos)  # (H, W, 3): the scene a video's next window inherits
    for round_ in range(max(len(v.starts) for v in videos)):
        windows: list[_Window] = []
        for index, (video, cond) in enumerate(zip(videos, conditions)):
            if round_ < len(video.starts):
                start, window = video.starts[round_], video.window
                static = (cond["static_rgb"][start:start + window] if carried[index] is None
                          else np.repeat(carried[index][None], window, axis=0))
                stacked = torch.cat([to_unit_range(np.asarray(static if n == "static_rgb" else
                                                              cond[n][start:start + window], np.uint8))
                                     for n in model.layout.required])[None]
                z_like, cond_t = model.encode(torch.zeros(1, 3, window, *video.size, device=device),
                                              stacked.to(device))
                keep_from = video.starts[round_ - 1] + window if round_ else 0
                windows.append(_Window(index, start, keep_from, video.size, cond_t[0],
                                       video.state[0, start:start + window],
                                       torch.randn(z_like.shape, generator=video.generator) * noise_scale))
        _sample_windows(model, windows, outputs, steps, guidance, max_batch)
        for w in windows:
            starts, cond = videos[w.video].starts, conditions[w.video]
            if carries[w.video] and round_ + 1 < len(starts):
                # the last frame generated before the next window, or its first one where windows overlap
                frame = starts[round_ + 1] - 1 + videos[w.video].overlap
                before = cond["static_rgb"][frame] if carried[w.video] is None else carried[w.video]
                carried[w.video] = carried_scene(outputs[w.video][frame], cond["robot_rgb"][frame], before)
    return outputs


CARRY_DILATE_PX = 2  # the rendered robot's mask grows by this much before its pixels are left out of a carried scene
CARRY_CHANGE_LEVELS = MOVING_THRESHOLD  # grey levels: a generated pixel nearer the context before is not carried


def carried_scene(frame: np.ndarray, robot_rgb: np.ndarray, static: np.ndarray) -> np.ndarray:
    """The static frame (H, W, 3) uint8 a window inherits: ``frame``, a generated frame, where it changed the
    previous ``static`` by more than ``CARRY_CHANGE_LEVELS`` in some channel (a moved object, what it uncovered),
    ``static`` elsewhere and on the pixels of the rendered robot ``robot_rgb`` (on black) dilated by
    ``CARRY_DILATE_PX``: a window's small departures from its context (a slight blur or fade) do not add up
    from window to window."""
    unchanged = np.abs(frame.astype(np.int16) - static).max(axis=-1) <= CARRY_CHANGE_LEVELS
    keep = robot_mask(robot_rgb[None], CARRY_DILATE_PX)[0] | unchanged
    return np.where(keep[..., None], static, frame)


def _carries(model: nn.Module, static: np.ndarray) -> bool:
    """Whether windows carry the generated scene: the model asks for it, renders the robot, the static context
    is one frame."""
    return (getattr(model.config, "carry_scene", False) and "robot_rgb" in model.layout.required
            and bool((static == static[:1]).all()))


def _sample_windows(model: nn.Module, windows: list[_Window], outputs: list[np.ndarray], steps: int | None,
                    guidance: float, max_batch: int) -> None:
    """Sample ``windows``, equal shapes batched, into their videos' ``outputs`` (frames from ``keep_from`` on)."""
    by_shape: dict[tuple[int, ...], list[_Window]] = {}
    for w in windows:
        by_shape.setdefault((*w.cond.shape, *w.size), []).append(w)
    for group in by_shape.values():
        for first in range(0, len(group), max_batch):
            chunk = group[first:first + max_batch]
            videos = _sample(model, torch.stack([w.cond for w in chunk]), torch.stack([w.state for w in chunk]),
                             torch.cat([w.noise for w in chunk]), chunk[0].size, steps, guidance)
            for w, video in zip(chunk, videos):
                outputs[w.video][w.keep_from:w.start + len(video)] = video[w.keep_from - w.start:]


def window_starts(frames: int, window: int, overlap: int = 0) -> list[int]:
    """First frames of ``window``-long windows covering ``frames``, each sharing ``overlap`` frames with the one
    before, the last one end-aligned."""
    starts = list(range(0, frames - window + 1, window - overlap))
    if starts[-1] + window < frames:
        starts.append(frames - window)
    return starts


@dataclass(frozen=True)
class _Video:
    frames: int
    size: tuple[int, int]        # (H, W) pixels
    window: int                  # frames per window
    overlap: int                 # frames each window shares with the one before
    starts: list[int]            # first frame of each window
    state: torch.Tensor          # (1, T, D)
    generator: torch.Generator   # its noise, drawn window by window


def _plan(model: nn.Module, conditions: dict[str, np.ndarray], state: np.ndarray | None, seed: int) -> _Video:
    frames, height, width = _check_conditions(model, conditions)
    window = min(frames, model.config.frames)
    # a window shares its first frame with the one before when its static frame must show that frame
    overlap = int(static_at_window_start(model.config) and window > 1)
    return _Video(frames, (height, width), window, overlap, window_starts(frames, window, overlap),
                  _state_tensor(model, state, frames), torch.Generator().manual_seed(seed))


@dataclass(frozen=True)
class _Window:
    video: int               # index of the video the window belongs to
    start: int               # its first frame
    keep_from: int           # first frame it contributes (earlier ones come from the previous window)
    size: tuple[int, int]    # (H, W) pixels
    cond: torch.Tensor       # the model's encoded condition, without the batch axis
    state: torch.Tensor      # (T, D)
    noise: torch.Tensor      # (1, ...) initial noise in the model's latent shape


def _check_conditions(model: nn.Module, conditions: dict[str, np.ndarray]) -> tuple[int, int, int]:
    check_streams(model.layout, set(conditions), "the given conditions")
    shapes = {name: np.shape(conditions[name]) for name in model.layout.required}
    if len(set(shapes.values())) != 1 or len(shapes[model.layout.required[0]]) != 4:
        raise WorldModelError(f"condition streams must share one (T, H, W, 3) shape, got {shapes}")
    frames, height, width, _ = shapes[model.layout.required[0]]
    return frames, height, width


def _sample(model: nn.Module, cond: torch.Tensor, state: torch.Tensor, noise: torch.Tensor, size: tuple[int, int],
            steps: int | None, guidance: float) -> list[np.ndarray]:
    """Euler-sample a batch of windows; (T, H, W, 3) uint8 each."""
    device = cond.device
    height, width = size
    if steps is None and hasattr(model, "schedule_sigmas"):
        sigmas = torch.tensor([*model.schedule_sigmas, 0.0])
    else:
        sigmas = sampling_sigmas(steps or default_steps(model), resolution_shift(model.config, height, width))
    z = euler_sample(model, cond, state.to(device), noise.to(device, cond.dtype), sigmas, guidance)
    decoded = model.decode(z)
    return [to_uint8(video) for video in decoded]


def _state_tensor(model: nn.Module, state: np.ndarray | None, frames: int) -> torch.Tensor:
    dim = model.config.state_dim
    if not model.layout.uses_state:
        return torch.zeros(1, frames, 0)
    if state is None or np.ndim(state) != 2 or len(state) != frames or np.shape(state)[1] > dim:
        raise WorldModelError(f"layout {model.layout.name!r} needs a ({frames}, D <= {dim}) state array, "
                              f"got {None if state is None else np.shape(state)}")
    return torch.as_tensor(pad_state(state, dim))[None]  # as in training
