"""Rectified-flow conventions, the Euler sampler and the learning-rate schedule."""

from __future__ import annotations

import math

import pytest
import torch

from worldmodel.config import TrainConfig
from worldmodel.flow import (
    euler_sample,
    noisy_and_target,
    sample_training_sigma,
    sampling_sigmas,
    shift_sigma,
)
from worldmodel.train import lr_at


def test_interpolant_and_target_follow_the_paper():
    z0, eps = torch.randn(2, 3, 4, 5, 6), torch.randn(2, 3, 4, 5, 6)
    sigma = torch.tensor([0.25, 0.8])
    z_s, target = noisy_and_target(z0, eps, sigma)
    torch.testing.assert_close(z_s[1], 0.2 * z0[1] + 0.8 * eps[1])
    torch.testing.assert_close(target, eps - z0)
    torch.testing.assert_close(z_s - sigma.view(-1, 1, 1, 1, 1) * target, z0)  # one exact step recovers data


class ExactVelocity(torch.nn.Module):
    """The true flow velocity when all data is the single point ``z0``: v(z, s) = (z - z0) / s."""

    def __init__(self, z0: torch.Tensor):
        super().__init__()
        self.z0 = z0

    def forward(self, z, sigma, cond, state):
        return (z - self.z0) / sigma.view(-1, 1, 1, 1, 1)

    def drop_conditions(self, cond, state, keep):
        return cond, state


@pytest.mark.parametrize("steps,shift", [(1, 1.0), (4, 3.0), (25, 1.0)])
def test_euler_sampler_lands_on_the_data_for_the_exact_velocity(steps, shift):
    z0 = torch.randn(1, 3, 2, 4, 4)
    noise = torch.randn(1, 3, 2, 4, 4)
    out = euler_sample(ExactVelocity(z0), torch.zeros(1, 3, 2, 4, 4), torch.zeros(1, 2, 0), noise,
                       sampling_sigmas(steps, shift))
    torch.testing.assert_close(out, z0, rtol=1e-5, atol=1e-5)


def test_guidance_one_equals_plain_conditional_sampling():
    z0, noise = torch.randn(1, 3, 2, 4, 4), torch.randn(1, 3, 2, 4, 4)
    model, sigmas = ExactVelocity(z0), sampling_sigmas(3, 1.0)
    cond, state = torch.zeros(1, 3, 2, 4, 4), torch.zeros(1, 2, 0)
    torch.testing.assert_close(euler_sample(model, cond, state, noise, sigmas, 1.0),
                               euler_sample(model, cond, state, noise, sigmas, 3.0))  # cond == uncond here


def test_sigma_schedules():
    sigmas = sampling_sigmas(4, 1.0)
    torch.testing.assert_close(sigmas, torch.tensor([1.0, 0.75, 0.5, 0.25, 0.0]))
    shifted = sampling_sigmas(4, 3.0)
    assert shifted[0] == 1.0 and shifted[-1] == 0.0 and bool((shifted[1:-1] > sigmas[1:-1]).all())
    assert float(shift_sigma(torch.tensor(0.5), 3.0)) == pytest.approx(0.75)
    gen = torch.Generator().manual_seed(0)
    draws = torch.stack([sample_training_sigma(gen, 0.0, 1.0, 1.0) for _ in range(4000)])
    assert 0 < float(draws.min()) and float(draws.max()) < 1
    logits = torch.log(draws / (1 - draws))
    assert abs(float(logits.mean())) < 0.06 and abs(float(logits.std()) - 1.0) < 0.05  # logit-normal(0, 1)


def test_learning_rate_warms_up_then_follows_a_cosine():
    cfg = TrainConfig(steps=110, lr=1.0, warmup_steps=10, min_lr_ratio=0.1)
    assert lr_at(0, cfg) == pytest.approx(0.1) and lr_at(9, cfg) == pytest.approx(1.0)
    assert lr_at(10, cfg) == pytest.approx(1.0)
    assert lr_at(60, cfg) == pytest.approx(0.1 + 0.45 * (1 + math.cos(math.pi * 0.5)))
    assert lr_at(110, cfg) == pytest.approx(0.1)
