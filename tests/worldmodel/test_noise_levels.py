"""Training noise levels: the logit-normal draw, a single level near pure noise, and bad settings."""

from __future__ import annotations

import math

import pytest
import torch

from worldmodel.config import TrainConfig
from worldmodel.errors import WorldModelError
from worldmodel.flow import sample_training_sigma


def test_logit_normal_levels_and_a_single_level():
    g = torch.Generator().manual_seed(0)
    levels = torch.stack([sample_training_sigma(g, 0.0, 1.0, 1.0) for _ in range(4000)])
    logits = torch.log(levels / (1 - levels))
    assert abs(float(logits.mean())) < 0.05 and abs(float(logits.std()) - 1.0) < 0.05
    fixed = [float(sample_training_sigma(g, 8.0, 0.0, 1.0)) for _ in range(5)]
    assert fixed == pytest.approx([1 / (1 + math.exp(-8.0))] * 5)  # one level, where the noise hides the video


def test_a_negative_logit_std_is_refused():
    with pytest.raises(WorldModelError, match="logit_std must be >= 0"):
        TrainConfig(logit_std=-0.5)
