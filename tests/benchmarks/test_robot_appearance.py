"""benchmarks/robot_appearance: an untrained U-Net (zero head) reads as the render pasted unchanged: gain 1, offset 0,
the initial opacity, and the render's contrast."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import torch

from worldmodel.checkpoint import build_model
from worldmodel.config import UNetModelConfig
from worldmodel.unet import ROBOT_LOGIT

REPO = Path(__file__).resolve().parents[2]
FRAMES, SIZE = 2, 16


def _load():
    spec = importlib.util.spec_from_file_location("robot_appearance", REPO / "benchmarks" / "robot_appearance.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_an_untrained_unet_draws_the_render_as_it_is(tmp_path):
    rng = np.random.default_rng(0)
    robot = np.zeros((FRAMES, SIZE, SIZE, 3), np.uint8)
    robot[:, 3:12, 4:12] = rng.integers(40, 250, (FRAMES, 9, 8, 3))
    scene = rng.integers(60, 120, (FRAMES, SIZE, SIZE, 3), dtype=np.uint8)
    clip = {"video": scene, "robot_rgb": robot, "eef_depth": np.zeros_like(robot), "scene_depth": np.zeros_like(robot),
            "carry_rgb": scene}
    np.savez(tmp_path / "clip.npz", **clip)
    np.savez(tmp_path / "logged.npz", robot_rgb=robot)
    torch.manual_seed(0)
    model = build_model(UNetModelConfig(frames=FRAMES, height=SIZE, width=SIZE, channels=(8, 8))).eval()
    row = _load().clip_appearance(model, tmp_path / "clip.npz", tmp_path / "logged.npz", FRAMES)
    assert abs(row["gain"] - 1) < 1e-6 and abs(row["offset"]) < 1e-6
    assert abs(row["opacity"] - torch.sigmoid(torch.tensor(ROBOT_LOGIT)).item()) < 1e-5
    assert abs(row["contrast_model"] - row["contrast_render"]) < 0.05 * row["contrast_render"]
    assert row["contrast_truth"] < row["contrast_render"]  # the scene's grey levels vary less than the render's
