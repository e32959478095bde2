"""Rectified flow: z_s = (1 - s) z0 + s eps, velocity target eps - z0, and an Euler sampler.

Noise levels run from s = 1 (pure noise) to s = 0 (data). Training draws s from a logit-normal
distribution and shifts it toward noise at higher resolutions; sampling integrates the predicted
velocity with Euler steps over the same shifted schedule. Optional classifier-free guidance mixes
the conditional velocity with one whose rendered streams and state were dropped.
"""

from __future__ import annotations

from typing import Protocol

import torch


class FlowModel(Protocol):
    def __call__(self, z: torch.Tensor, sigma: torch.Tensor, cond: torch.Tensor,
                 state: torch.Tensor | None) -> torch.Tensor: ...

    def drop_conditions(self, cond: torch.Tensor, state: torch.Tensor, keep: torch.Tensor
                        ) -> tuple[torch.Tensor, torch.Tensor]: ...


def shift_sigma(sigma: torch.Tensor, shift: float) -> torch.Tensor:
    """Shift noise levels toward 1: shift * s / (1 + (shift - 1) s)."""
    return shift * sigma / (1 + (shift - 1) * sigma)


def sample_training_sigma(generator: torch.Generator, mean: float, std: float, shift: float) -> torch.Tensor:
    """One logit-normal noise level, shifted; a 0-d tensor in (0, 1)."""
    u = torch.randn((), generator=generator) * std + mean
    return shift_sigma(torch.sigmoid(u), shift)


def noisy_and_target(z0: torch.Tensor, noise: torch.Tensor, sigma: torch.Tensor
                     ) -> tuple[torch.Tensor, torch.Tensor]:
    """The interpolant z_s and the velocity target eps - z0; ``sigma`` is (B,)."""
    s = sigma.view(-1, *([1] * (z0.ndim - 1))).to(z0.dtype)
    return (1 - s) * z0 + s * noise, noise - z0


def sampling_sigmas(steps: int, shift: float) -> torch.Tensor:
    """(steps + 1,) decreasing noise levels from 1 to 0, uniformly spaced then shifted."""
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    return shift_sigma(torch.linspace(1.0, 0.0, steps + 1, dtype=torch.float64), shift).float()


@torch.no_grad()
def euler_sample(model: FlowModel, cond: torch.Tensor, state: torch.Tensor, noise: torch.Tensor,
                 sigmas: torch.Tensor, guidance: float = 1.0) -> torch.Tensor:
    """Integrate dz/ds = v from ``noise`` at sigmas[0] to sigmas[-1] (normally 0) with Euler steps."""
    z = noise
    batch = z.shape[0]
    if guidance != 1.0:
        cond_u, state_u = model.drop_conditions(cond, state, torch.zeros(batch, dtype=torch.bool))
    for s, s_next in zip(sigmas[:-1].tolist(), sigmas[1:].tolist()):
        sigma = torch.full((batch,), s, dtype=torch.float32, device=z.device)
        v = model(z, sigma, cond, state)
        if guidance != 1.0:
            v_u = model(z, sigma, cond_u, state_u)
            v = v_u + guidance * (v - v_u)
        z = z + (s_next - s) * v
    return z
