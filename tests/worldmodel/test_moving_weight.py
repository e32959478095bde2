"""The moving-object loss weight: the mask the trainer weights is the metric's, and the loss is affine in it."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from synthetic import push_clip

from worldmodel.checkpoint import build_model
from worldmodel.config import TinyModelConfig, TrainConfig
from worldmodel.data import ClipDataset, load_clip, save_clip
from worldmodel.errors import WorldModelError
from worldmodel.layouts import get_layout
from worldmodel.metrics import clip_moving_mask
from worldmodel.train import flow_loss, make_batch

FRAMES, H, W = 4, 16, 24


def _clips(root, contact: bool) -> ClipDataset:
    # The robot slides along row 4; the object sits on its row (pushed) or far below it (never touched).
    streams = push_clip(FRAMES, H, W, row=4, speed=3.0, size=4, robot_x0=2, object_row=4 if contact else 12,
                        object_x0=8)
    save_clip(root / "c0.npz", **streams, split="train", episode="e0")
    return ClipDataset(root, "train", get_layout("mesh_depth"), moving=True)


def _loss(model, data: ClipDataset, weight: float) -> float:
    torch.manual_seed(0)
    batch = make_batch(data, [(0, 0), (1, 0)], FRAMES, seed=0, random_crop=False)  # same noise on every call
    cfg = TrainConfig(moving_weight=weight)
    with torch.no_grad():
        return float(flow_loss(model, model, batch, cfg, 1.0, torch.device("cpu"), 0.0))


def test_the_weighted_pixels_are_the_metric_moving_mask(tmp_path):
    data = _clips(tmp_path, contact=True)
    moving = data[0]["moving"]
    assert moving.dtype == torch.bool and moving.shape == (FRAMES, H, W) and moving.any()
    np.testing.assert_array_equal(moving.numpy(), clip_moving_mask(load_clip(data.paths[0])))
    assert "moving" not in ClipDataset(tmp_path, "train", get_layout("mesh_depth"))[0]


def test_the_loss_is_affine_in_the_weight_and_untouched_without_motion(tmp_path):
    torch.manual_seed(0)
    model = build_model(TinyModelConfig(frames=FRAMES, height=H, width=W, patch_hw=4, dim=16, depth=1, heads=2)).eval()
    pushed = _clips(tmp_path / "pushed", contact=True)
    plain, doubled, tripled = (_loss(model, pushed, w) for w in (1.0, 2.0, 3.0))
    assert doubled > plain
    assert tripled - plain == pytest.approx(2 * (doubled - plain), rel=1e-4)
    untouched = _clips(tmp_path / "untouched", contact=False)
    assert not untouched[0]["moving"].any()
    assert _loss(model, untouched, 100.0) == pytest.approx(_loss(model, untouched, 1.0), rel=1e-6)


def test_a_bad_weight_is_refused():
    with pytest.raises(WorldModelError, match="moving_weight must be > 0"):
        TrainConfig(moving_weight=-1.0)
