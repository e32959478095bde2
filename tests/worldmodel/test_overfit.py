"""The tiny model memorises two clips, and its output follows the robot stream it is given."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from synthetic import push_clip, write_clips

from worldmodel.checkpoint import load_checkpoint
from worldmodel.config import RunConfig, TinyModelConfig, TrainConfig
from worldmodel.data import load_clip
from worldmodel.sample import generate, window_starts
from worldmodel.train import train

FRAMES, HEIGHT, WIDTH, SIZE = 8, 24, 32, 6
PUSH_ROW, PASS_ROW = 14, 2  # the object sits at PUSH_ROW: one clip pushes it, the other passes by
STREAMS = ("static_rgb", "robot_rgb", "eef_depth", "scene_depth")


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0**2 / mse))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("overfit")
    clips = write_clips(root / "clips", FRAMES, HEIGHT, WIDTH, [PUSH_ROW, PASS_ROW], [2.0, 3.0],
                        object_row=PUSH_ROW)
    model = TinyModelConfig(frames=FRAMES, height=HEIGHT, width=WIDTH, patch_hw=4, dim=64, depth=2, heads=2,
                            shift_ref_hw=(HEIGHT, WIDTH))
    cfg = TrainConfig(steps=500, batch_size=2, lr=1e-3, warmup_steps=20, ema_decay=0.99, cond_dropout=0.0,
                      log_every=10, eval_every=10**9, ckpt_every=10**9, sample_every=10**9)
    train(RunConfig(model, cfg), clips, root / "run")
    losses = [json.loads(line)["loss"] for line in (root / "run" / "metrics.jsonl").read_text().splitlines()]
    clip_data = [load_clip(clips / f"clip_{i:03d}.npz") for i in range(2)]
    return load_checkpoint(root / "run"), losses, clip_data


def test_training_loss_falls_below_a_tenth(trained):
    _, losses, _ = trained
    assert np.mean(losses[-5:]) < 0.1 * losses[0], losses


def test_samples_reconstruct_the_training_clips(trained):
    model, _, clips = trained
    for clip in clips:
        video = generate(model, {k: clip[k] for k in STREAMS}, steps=10, seed=0)
        assert video.shape == clip["video"].shape and video.dtype == np.uint8
        assert psnr(video, clip["video"]) >= 25.0


def test_generation_is_deterministic_for_a_seed(trained):
    model, _, clips = trained
    conditions = {k: clips[0][k] for k in STREAMS}
    first = generate(model, conditions, steps=4, seed=3)
    np.testing.assert_array_equal(first, generate(model, conditions, steps=4, seed=3))
    assert not np.array_equal(first, generate(model, conditions, steps=4, seed=4))


def test_swapping_the_robot_stream_moves_the_robot_and_keeps_far_pixels(trained):
    model, _, clips = trained
    pushing = {k: clips[0][k] for k in STREAMS}
    swapped = {**pushing, "robot_rgb": clips[1]["robot_rgb"], "eef_depth": clips[1]["eef_depth"]}
    video_push = generate(model, pushing, steps=10, seed=0).astype(np.float64)
    video_swap = generate(model, swapped, steps=10, seed=0).astype(np.float64)
    change = np.abs(video_push - video_swap).mean(axis=-1)  # (T, H, W)
    new_robot = clips[1]["robot_rgb"].any(axis=-1)
    rows = np.arange(HEIGHT)
    far_rows = np.array([min(abs(r - PUSH_ROW), abs(r - (PUSH_ROW + SIZE - 1)),
                             abs(r - PASS_ROW), abs(r - (PASS_ROW + SIZE - 1))) >= 3 for r in rows])
    far_rows &= (rows < PASS_ROW) | (rows > PASS_ROW + SIZE - 1)
    far_rows &= (rows < PUSH_ROW) | (rows > PUSH_ROW + SIZE - 1)
    assert far_rows.sum() >= 4
    assert change[new_robot].mean() > 60.0  # the robot appears where the new stream puts it
    assert change[:, far_rows].mean() < 3.0  # far static pixels barely change
    robot_pixels = video_swap[new_robot]
    assert np.abs(robot_pixels - np.array(push_clip(FRAMES, HEIGHT, WIDTH, PASS_ROW, 3.0)["robot_rgb"][new_robot])
                  ).mean() < 20.0


def test_window_starts_cover_the_video_with_an_end_aligned_last_window():
    assert window_starts(17, 17) == [0]
    assert window_starts(34, 17) == [0, 17]
    assert window_starts(40, 17) == [0, 17, 23]


def test_long_videos_are_sampled_window_by_window(trained):
    model, _, clips = trained
    conditions = {k: clips[0][k] for k in STREAMS}
    longer = {k: np.concatenate([v, v[:FRAMES - 3]]) for k, v in conditions.items()}
    video = generate(model, longer, steps=4, seed=5)
    assert video.shape[0] == 2 * FRAMES - 3
    np.testing.assert_array_equal(video[:FRAMES], generate(model, conditions, steps=4, seed=5))
    assert psnr(video[FRAMES:], clips[0]["video"][:FRAMES - 3]) > 15.0  # the end-aligned window is filled
