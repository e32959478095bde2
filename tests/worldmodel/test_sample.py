"""Batched sampling gives each video what sampling it alone gives, windows included."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from worldmodel.checkpoint import build_model
from worldmodel.config import TinyModelConfig
from worldmodel.model import pointwise, rms_norm
from worldmodel.sample import generate, generate_batch


@pytest.mark.parametrize("layout", ["mesh_depth", "state"])
def test_generate_batch_matches_generate_per_video(layout):
    torch.manual_seed(0)
    cfg = TinyModelConfig(layout=layout, frames=8, height=16, width=24, patch_hw=4, dim=32, depth=1, heads=2,
                          state_dim=3 if layout == "state" else 0)
    model = build_model(cfg).eval()
    for param in model.parameters():  # zero-initialised heads would make every output the static frame
        param.data.normal_(0.0, 0.05)
    rng = np.random.default_rng(0)
    lengths = (8, 19, 5)  # one window, two windows plus an end-aligned one, shorter than a window
    conditions = [{k: rng.integers(0, 255, (t, 16, 24, 3), dtype=np.uint8) for k in model.layout.required}
                  for t in lengths]
    states = [rng.normal(size=(t, 3)).astype(np.float32) if model.layout.uses_state else None for t in lengths]
    batched = generate_batch(model, conditions, states, steps=3, seeds=[0, 1, 2], max_batch=2)
    for seed, (cond, state, video) in enumerate(zip(conditions, states, batched)):
        alone = generate(model, cond, state, steps=3, seed=seed)
        assert video.shape == alone.shape == (len(cond["static_rgb"]), 16, 24, 3)
        assert np.abs(video.astype(int) - alone).max() <= 1  # batched matmuls may round differently


def test_written_out_layers_equal_the_torch_modules():
    torch.manual_seed(1)
    norm = torch.nn.RMSNorm(8, eps=1e-6)
    norm.weight.data.uniform_(0.5, 2.0)
    x = torch.randn(6, 5, 3, 2, 8).permute(2, 0, 3, 1, 4)[0]  # a strided view, as in attention
    torch.testing.assert_close(rms_norm(x, norm), norm(x))
    conv = torch.nn.Conv3d(7, 4, 1)
    video = torch.randn(2, 7, 3, 5, 6)
    torch.testing.assert_close(pointwise(video.movedim(1, -1), conv).movedim(-1, 1), conv(video))
