"""The convolutional U-Net backbone: its warp against an exact shift, and that it learns a push by moving pixels."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from synthetic import write_clips

from worldmodel.checkpoint import build_model, load_checkpoint
from worldmodel.config import RunConfig, TrainConfig, UNetModelConfig, model_config_from_dict, to_dict
from worldmodel.data import load_clip
from worldmodel.errors import WorldModelError
from worldmodel.sample import generate
from worldmodel.train import train
from worldmodel.unet import warp

FRAMES, HEIGHT, WIDTH = 8, 24, 32
PUSH_ROW, PASS_ROW = 14, 2
STREAMS = ("static_rgb", "robot_rgb", "eef_depth", "scene_depth")


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    err = (a.astype(np.float64) - b.astype(np.float64)) ** 2
    return float(10 * np.log10(255.0**2 / (err[mask] if mask is not None else err).mean()))


def test_warp_by_whole_pixels_is_a_shift():
    image = torch.rand(2, 3, 10, 12, generator=torch.Generator().manual_seed(0))
    flow = torch.zeros(2, 2, 10, 12)
    flow[:, 0], flow[:, 1] = 3.0, -2.0  # read 3 px to the right and 2 px up
    out = warp(image, flow).numpy()
    expected = np.roll(image.numpy(), shift=(2, -3), axis=(2, 3))
    np.testing.assert_allclose(out[:, :, 2:, :-3], expected[:, :, 2:, :-3], atol=1e-5)


def test_config_round_trips_and_refuses_sizes_the_levels_cannot_halve():
    cfg = UNetModelConfig(frames=FRAMES, height=HEIGHT, width=WIDTH, channels=(8, 16, 16))
    assert model_config_from_dict(json.loads(json.dumps(to_dict(cfg)))) == cfg
    with pytest.raises(WorldModelError, match="multiples of 8"):
        UNetModelConfig(height=20, width=WIDTH, channels=(8, 16, 16))


def test_untrained_model_predicts_the_static_frame_with_the_rendered_robot():
    cfg = UNetModelConfig(frames=2, height=16, width=16, channels=(8, 8))
    model = build_model(cfg)
    static = torch.rand(1, 3, 2, 16, 16) * 2 - 1
    robot = -torch.ones(1, 3, 2, 16, 16)
    robot[..., 4:8, 4:8] = 0.5
    cond = torch.cat([static, robot, -torch.ones(1, 6, 2, 16, 16)], dim=1)
    x0 = model.predict_clean(torch.randn(1, 3, 2, 16, 16), torch.tensor([0.5]), cond)
    inside = torch.zeros(16, 16, dtype=torch.bool)
    inside[4:8, 4:8] = True
    # outside the robot: the static frame, up to the two opacities sigmoid(-4) ~ 0.018 times differences of at most 2
    assert (x0 - static)[..., ~inside].abs().max() < 4 * torch.sigmoid(torch.tensor(-4.0))
    assert (x0 - robot)[..., inside].abs().max() < 4 * torch.sigmoid(torch.tensor(-4.0))  # inside: the robot


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("unet")
    clips = write_clips(root / "clips", FRAMES, HEIGHT, WIDTH, [PUSH_ROW, PASS_ROW], [2.0, 3.0], object_row=PUSH_ROW)
    model = UNetModelConfig(frames=FRAMES, height=HEIGHT, width=WIDTH, channels=(16, 32, 32), max_flow_px=8.0,
                            shift_ref_hw=(HEIGHT, WIDTH))
    cfg = TrainConfig(steps=200, batch_size=2, lr=2e-3, warmup_steps=20, ema_decay=0.99, cond_dropout=0.0,
                      log_every=10, eval_every=10**9, ckpt_every=10**9, sample_every=10**9)
    train(RunConfig(model, cfg), clips, root / "run")
    return load_checkpoint(root / "run"), [load_clip(clips / f"clip_{i:03d}.npz") for i in range(2)]


def test_samples_reconstruct_the_clips_and_move_the_pushed_object(trained):
    model, clips = trained
    for clip in clips:
        video = generate(model, {k: clip[k] for k in STREAMS}, steps=4, seed=0)
        assert psnr(video, clip["video"]) >= 30.0
    push = clips[0]
    moved = (push["video"] != push["static_rgb"]).any(-1) & ~push["robot_rgb"].any(-1)  # the object, where it went
    assert moved.sum() > 50
    video = generate(model, {k: push[k] for k in STREAMS}, steps=4, seed=0)
    assert psnr(video, push["video"], moved) > psnr(push["static_rgb"], push["video"], moved) + 15.0
