"""carry_share: training samples whose static context is the clip's decided carry, as convert gives it."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from synthetic import push_clip

from worldmodel.config import TrainConfig
from worldmodel.data import ClipDataset, save_clip, to_unit_range
from worldmodel.errors import WorldModelError
from worldmodel.layouts import get_layout
from worldmodel.train import make_batch

FRAMES, H, W = 4, 16, 24
LAYOUT = get_layout("mesh_depth")


def _clip(root, carry: bool) -> dict[str, np.ndarray]:
    streams = push_clip(FRAMES, H, W, row=4, speed=3.0, size=4, robot_x0=2, object_row=4, object_x0=8)
    carry_rgb = streams["static_rgb"].copy()
    carry_rgb[:, 10:14, 2:6] = (250, 20, 20)  # the "carried" object somewhere else
    save_clip(root / "c0.npz", **streams, carry_rgb=carry_rgb if carry else None, split="train", episode="e0")
    return {**streams, "carry_rgb": carry_rgb}


def _static_of_each(data: ClipDataset, share: float, keys: range) -> list[torch.Tensor]:
    batch = make_batch(data, [(k, 0) for k in keys], FRAMES, seed=0, random_crop=False, carry_share=share)
    return list(batch["streams"][:, :3])


def test_the_share_swaps_only_the_static_stream_and_is_a_function_of_the_sample(tmp_path):
    arrays = _clip(tmp_path, carry=True)
    data = ClipDataset(tmp_path, "train", LAYOUT, carry=True)
    static, carry = to_unit_range(arrays["static_rgb"]), to_unit_range(arrays["carry_rgb"])
    assert all(torch.equal(s, static) for s in _static_of_each(data, 0.0, range(8)))
    assert all(torch.equal(s, carry) for s in _static_of_each(data, 1.0, range(8)))
    half = _static_of_each(data, 0.5, range(64))
    took_carry = [torch.equal(s, carry) for s in half]
    assert all(took or torch.equal(s, static) for s, took in zip(half, took_carry))
    assert 16 < sum(took_carry) < 48
    assert [torch.equal(s, carry) for s in _static_of_each(data, 0.5, range(64))] == took_carry
    both = make_batch(data, [(0, 0)], FRAMES, seed=0, random_crop=False, carry_share=1.0)
    plain = make_batch(ClipDataset(tmp_path, "train", LAYOUT), [(0, 0)], FRAMES, seed=0, random_crop=False)
    assert torch.equal(both["streams"][:, 3:], plain["streams"][:, 3:])


def test_clips_without_a_carry_are_refused_and_the_share_is_bounded(tmp_path):
    _clip(tmp_path, carry=False)
    with pytest.raises(WorldModelError, match="no carry_rgb .* carry_share: 0"):
        ClipDataset(tmp_path, "train", LAYOUT, carry=True)
    with pytest.raises(WorldModelError, match=r"carry_share must be in \[0, 1\]"):
        TrainConfig(carry_share=1.5)
