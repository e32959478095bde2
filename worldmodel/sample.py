"""Generating a robot video from conditioning streams with a trained model."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from worldmodel.config import resolution_shift
from worldmodel.data import to_uint8, to_unit_range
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
    ``state`` (T, D) is required by layouts that use it. Deterministic for a given ``seed``.
    """
    layout = model.layout
    check_streams(layout, set(conditions), "the given conditions")
    shapes = {name: np.shape(conditions[name]) for name in layout.required}
    if len(set(shapes.values())) != 1 or len(shapes[layout.required[0]]) != 4:
        raise WorldModelError(f"condition streams must share one (T, H, W, 3) shape, got {shapes}")
    frames, height, width, _ = shapes[layout.required[0]]
    device = next(model.parameters()).device
    streams = torch.cat([to_unit_range(np.asarray(conditions[n], np.uint8)) for n in layout.required])[None]
    state_t = _state_tensor(model, state, frames)
    placeholder = torch.zeros(1, 3, frames, height, width)
    z_shape, cond = model.encode(placeholder.to(device), streams.to(device))
    gen = torch.Generator().manual_seed(seed)
    noise = torch.randn(z_shape.shape, generator=gen).to(device, z_shape.dtype)
    if steps is None and hasattr(model, "schedule_sigmas"):
        sigmas = torch.tensor([*model.schedule_sigmas, 0.0])
    else:
        sigmas = sampling_sigmas(steps or default_steps(model), resolution_shift(model.config, height, width))
    z = euler_sample(model, cond, state_t.to(device), noise, sigmas, guidance)
    return to_uint8(model.decode(z)[0])


def _state_tensor(model: nn.Module, state: np.ndarray | None, frames: int) -> torch.Tensor:
    dim = model.config.state_dim
    if not model.layout.uses_state:
        return torch.zeros(1, frames, 0)
    if state is None or np.shape(state) != (frames, dim):
        raise WorldModelError(f"layout {model.layout.name!r} needs a ({frames}, {dim}) state array, "
                              f"got {None if state is None else np.shape(state)}")
    return torch.as_tensor(np.asarray(state, np.float32))[None]
