"""Checkpoints rebuild their model from safetensors + JSON; mismatches give one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from synthetic import push_clip

from worldmodel.checkpoint import (
    check_checkpoint_streams,
    load_checkpoint,
    save_checkpoint,
)
from worldmodel.config import TinyModelConfig, TrainConfig, replace
from worldmodel.errors import WorldModelError
from worldmodel.model import VideoDiT
from worldmodel.sample import generate

SMALL = {"frames": 4, "height": 16, "width": 16, "patch_hw": 4, "dim": 32, "depth": 1, "heads": 2,
         "shift_ref_hw": (16, 16)}


def randomised(layout: str, **changes) -> VideoDiT:
    torch.manual_seed(0)
    model = VideoDiT(TinyModelConfig(layout=layout, **{**SMALL, **changes}))
    with torch.no_grad():
        for p in model.parameters():
            p.add_(torch.randn_like(p) * 0.05)  # leave the zero init so outputs are not trivially 0
    return model.eval()


def test_round_trip_gives_identical_outputs(tmp_path):
    model = randomised("mesh_depth")
    save_checkpoint(tmp_path / "ckpt", model, TrainConfig(steps=3), 3, "test-version")
    meta = json.loads((tmp_path / "ckpt" / "config.json").read_text())
    assert meta["layout"] == "mesh_depth" and meta["code_version"] == "test-version" and meta["step"] == 3
    assert meta["versions"]["torch"] == torch.__version__
    assert not any(p.suffix in (".pt", ".pth", ".bin", ".pkl") for p in (tmp_path / "ckpt").iterdir())
    loaded = load_checkpoint(tmp_path / "ckpt")
    z, cond, sigma = torch.randn(1, 3, 4, 16, 16), torch.randn(1, 12, 4, 16, 16), torch.tensor([0.3])
    with torch.no_grad():
        torch.testing.assert_close(loaded(z, sigma, cond), model(z, sigma, cond), rtol=0, atol=0)
    assert loaded.step == 3 and loaded.train_config.steps == 3


def test_layout_mismatch_names_both(tmp_path):
    save_checkpoint(tmp_path / "ckpt", randomised("mesh_depth"), TrainConfig(), 1, "")
    model = load_checkpoint(tmp_path / "ckpt")
    clip = push_clip(4, 16, 16, row=2, speed=2.0, size=4)
    mesh_only = {k: clip[k] for k in ("static_rgb", "robot_rgb")}
    with pytest.raises(WorldModelError) as info:
        generate(model, mesh_only, steps=2)
    message = str(info.value)
    assert "'mesh_depth'" in message and "robot_rgb, static_rgb" in message and "eef_depth" in message
    assert "\n" not in message
    with pytest.raises(WorldModelError, match="layout 'mesh_depth' needs .* clips in x has robot_rgb, static_rgb"):
        check_checkpoint_streams(tmp_path / "ckpt", set(mesh_only), "clips in x")


def test_state_layout_needs_state(tmp_path):
    save_checkpoint(tmp_path / "ckpt", randomised("state", state_dim=2), TrainConfig(), 1, "")
    model = load_checkpoint(tmp_path / "ckpt")
    clip = push_clip(4, 16, 16, row=2, speed=2.0, size=4)
    with pytest.raises(WorldModelError, match=r"needs a \(4, D <= 2\) state array"):
        generate(model, {"static_rgb": clip["static_rgb"]}, steps=2)
    with pytest.raises(WorldModelError, match=r"got \(4, 3\)"):
        generate(model, {"static_rgb": clip["static_rgb"]}, state=np.zeros((4, 3), np.float32), steps=2)
    video = generate(model, {"static_rgb": clip["static_rgb"]}, state=clip["state"], steps=2)
    assert video.shape == (4, 16, 16, 3) and video.dtype == np.uint8
    # a narrower state (an embodiment with fewer hand joints) samples as its zero-padded form
    narrow = generate(model, {"static_rgb": clip["static_rgb"]}, state=clip["state"][:, :1], steps=2)
    padded = np.concatenate([clip["state"][:, :1], np.zeros((4, 1), np.float32)], axis=1)
    np.testing.assert_array_equal(narrow, generate(model, {"static_rgb": clip["static_rgb"]}, state=padded, steps=2))


def test_corrupt_or_mismatched_checkpoints_are_clear_errors(tmp_path):
    save_checkpoint(tmp_path / "ckpt", randomised("mesh"), TrainConfig(), 1, "")
    meta_path = tmp_path / "ckpt" / "config.json"
    meta = json.loads(meta_path.read_text())
    meta["model"]["dim"] = 64
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(WorldModelError, match="weights do not fit"):
        load_checkpoint(tmp_path / "ckpt")
    (tmp_path / "ckpt" / "model.safetensors").write_bytes(b"\x80\x04not a tensor file")
    with pytest.raises(WorldModelError, match="not a readable safetensors file"):
        load_checkpoint(tmp_path / "ckpt")
    with pytest.raises(WorldModelError, match="not a world-model checkpoint"):
        load_checkpoint(tmp_path)


def test_resume_with_another_layout_or_objective_names_the_difference(tmp_path):
    from synthetic import write_clips

    from worldmodel.config import RunConfig
    from worldmodel.train import train

    clips = write_clips(tmp_path / "clips", 4, 16, 16, [2], [2.0])
    cfg = TrainConfig(steps=1, batch_size=1, warmup_steps=1, log_every=1)
    train(RunConfig(TinyModelConfig(layout="mesh_depth", **SMALL), cfg), clips, tmp_path / "run")
    with pytest.raises(WorldModelError, match=r"different model config \(layout: mesh_depth\)"):
        train(RunConfig(TinyModelConfig(layout="mesh", **SMALL), cfg), clips, tmp_path / "run", resume=True)
    with pytest.raises(WorldModelError, match=r"was trained with moving_weight 1.0, not moving_weight 100.0"):
        train(RunConfig(TinyModelConfig(layout="mesh_depth", **SMALL), replace(cfg, moving_weight=100.0)), clips,
              tmp_path / "run", resume=True)
    train(RunConfig(TinyModelConfig(layout="mesh_depth", **SMALL), replace(cfg, steps=2, ckpt_every=5)), clips,
          tmp_path / "run", resume=True)  # a longer run, another checkpoint cadence: allowed
