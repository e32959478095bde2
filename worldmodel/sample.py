"""Generating a robot video from conditioning streams with a trained model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from worldmodel.config import resolution_shift
from worldmodel.data import pad_state, to_uint8, to_unit_range
from worldmodel.errors import WorldModelError
from worldmodel.flow import euler_sample, sampling_sigmas
from worldmodel.layouts import check_streams


def default_steps(model: nn.Module) -> int:
    """The step count a model samples with by default (its own schedule when it has one)."""
    return len(getattr(model, "schedule_sigmas", [])) or 20


@torch.no_grad()
def generate(model: nn.Module, conditions: dict[str, np.ndarray], state: np.ndarray | None = None,
             steps: int | None = None, seed: int = 0, guidance: float = 1.0) -> np.ndarray:
    """Sample a (T, H, W, 3) uint8 video from ``conditions`` (stream name -> (T, H, W, 3) uint8).

    The streams the model's layout needs must be present (``static_rgb`` plus rendered streams);
    ``state`` (T, D) is required by layouts that use it. Videos longer than the model's training
    clip are sampled window by window (the last window aligned to the end, keeping only its new
    frames), so every window is the length the model learned. Deterministic for a given ``seed``.
    """
    return generate_batch(model, [conditions], [state], steps, [seed], guidance)[0]


@torch.no_grad()
def generate_batch(model: nn.Module, conditions: list[dict[str, np.ndarray]], states: list[np.ndarray | None],
                   steps: int | None = None, seeds: list[int] | None = None, guidance: float = 1.0,
                   max_batch: int = 8) -> list[np.ndarray]:
    """`generate` for several videos at once: windows of equal shape share forward passes (up to
    ``max_batch`` at a time). Each video draws its noise from its own seed, as `generate` does."""
    seeds = seeds if seeds is not None else [0] * len(conditions)
    device = next(model.parameters()).device
    windows: list[_Window] = []
    outputs: list[np.ndarray] = []
    for index, (cond, state, seed) in enumerate(zip(conditions, states, seeds, strict=True)):
        frames, height, width = _check_conditions(model, cond)
        state_t = _state_tensor(model, state, frames)
        gen = torch.Generator().manual_seed(seed)
        window, done = min(frames, model.config.frames), 0
        for start in window_starts(frames, window):
            streams = torch.cat([to_unit_range(np.asarray(cond[n][start:start + window], np.uint8))
                                 for n in model.layout.required])[None]
            z_like, cond_t = model.encode(torch.zeros(1, 3, window, height, width, device=device), streams.to(device))
            windows.append(_Window(index, start, done, (height, width), cond_t[0], state_t[0, start:start + window],
                                   torch.randn(z_like.shape, generator=gen)))
            done = start + window
        outputs.append(np.zeros((frames, height, width, 3), np.uint8))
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
    return outputs


def window_starts(frames: int, window: int) -> list[int]:
    """First frames of consecutive ``window``-long windows covering ``frames``, the last one end-aligned."""
    starts = list(range(0, frames - window + 1, window))
    if starts[-1] + window < frames:
        starts.append(frames - window)
    return starts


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
