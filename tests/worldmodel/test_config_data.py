"""Configs (presets, files, errors), layouts, and the training-clip format."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from synthetic import push_clip

from worldmodel.config import (
    PRESETS,
    TinyModelConfig,
    load_run_config,
    model_config_from_dict,
    to_dict,
)
from worldmodel.data import ClipDataset, load_clip, save_clip
from worldmodel.errors import WorldModelError
from worldmodel.layouts import LAYOUTS, get_layout


def test_layouts_are_data():
    assert LAYOUTS["mesh"].required == ("static_rgb", "robot_rgb")
    assert LAYOUTS["mesh_depth"].required == ("static_rgb", "robot_rgb", "eef_depth", "scene_depth")
    assert LAYOUTS["state"].required == ("static_rgb",) and LAYOUTS["state"].uses_state
    with pytest.raises(WorldModelError, match="mesh, mesh_depth, state"):
        get_layout("depth_only")


def test_presets_and_file_configs(tmp_path):
    assert set(PRESETS) == {"tiny", "unet", "wan14b"}
    assert model_config_from_dict(to_dict(PRESETS["unet"].model)) == PRESETS["unet"].model
    assert PRESETS["tiny"].model.layout == "mesh_depth"
    assert model_config_from_dict(to_dict(PRESETS["tiny"].model)) == PRESETS["tiny"].model
    (tmp_path / "small.yaml").write_text("preset: tiny\nmodel: {dim: 64, heads: 2, layout: mesh}\ntrain: {steps: 7}\n")
    run = load_run_config(str(tmp_path / "small.yaml"))
    assert (run.model.dim, run.model.layout, run.train.steps, run.train.lr) == (64, "mesh", 7, PRESETS["tiny"].train.lr)
    (tmp_path / "bad.json").write_text(json.dumps({"model": {"width_px": 3}}))
    with pytest.raises(WorldModelError, match="unknown TinyModelConfig fields width_px"):
        load_run_config(str(tmp_path / "bad.json"))
    with pytest.raises(WorldModelError, match="tiny, unet, wan14b"):
        load_run_config("huge")
    with pytest.raises(WorldModelError, match="multiples of patch_hw"):
        TinyModelConfig(height=60)


def test_clip_round_trip_and_dataset(tmp_path):
    streams = push_clip(6, 16, 24, row=4, speed=2.0)
    for i, split in enumerate(["train", "heldout", "train"]):
        save_clip(tmp_path / "clips" / f"c{i}.npz", **streams, text="blocks", split=split, episode=f"e{i}")
    clip = load_clip(tmp_path / "clips" / "c1.npz")
    np.testing.assert_array_equal(clip["video"], streams["video"])
    assert str(clip["split"]) == "heldout" and str(clip["text"]) == "blocks"
    data = ClipDataset(tmp_path / "clips", "train", get_layout("mesh_depth"))
    assert len(data) == 2 and data.state_dim == 2
    item = data[0]
    assert item["video"].shape == (3, 6, 16, 24) and item["streams"].shape == (12, 6, 16, 24)
    assert float(item["video"].min()) >= -1 and float(item["video"].max()) <= 1
    expected = torch.from_numpy(streams["robot_rgb"]).permute(3, 0, 1, 2).float() / 127.5 - 1
    torch.testing.assert_close(item["streams"][3:6], expected)  # static first, then robot RGB
    # embodiments with different state sizes share one dataset: narrower states are zero-padded
    save_clip(tmp_path / "clips" / "c3.npz", **{**streams, "state": streams["state"][:, :1]}, split="train")
    mixed = ClipDataset(tmp_path / "clips", "train", get_layout("state"))
    assert mixed.state_dim == 2 and torch.equal(mixed[2]["state"][:, 1], torch.zeros(6))
    assert torch.equal(mixed[2]["state"][:, 0], torch.from_numpy(streams["state"][:, 0]))
    with pytest.raises(WorldModelError, match="states of up to 2 values, more than the model's 1"):
        ClipDataset(tmp_path / "clips", "train", get_layout("state"), state_dim=1)
    save_clip(tmp_path / "train_only" / "c.npz", **streams)
    with pytest.raises(WorldModelError, match="no 'heldout' clips"):
        ClipDataset(tmp_path / "train_only", "heldout", get_layout("mesh"))
    with pytest.raises(WorldModelError, match="no such clips directory"):
        ClipDataset(tmp_path / "missing", "train", get_layout("mesh"))


def test_bad_clips_are_refused(tmp_path):
    streams = push_clip(4, 8, 8, row=1, speed=1.0, size=3)
    with pytest.raises(WorldModelError, match="robot_rgb must be"):
        save_clip(tmp_path / "a.npz", **{**streams, "robot_rgb": streams["robot_rgb"].astype(np.float32)})
    with pytest.raises(WorldModelError, match="aligned"):
        save_clip(tmp_path / "a.npz", **{**streams, "eef_depth": streams["eef_depth"][:3]})
    with pytest.raises(WorldModelError, match="split"):
        save_clip(tmp_path / "a.npz", **streams, split="test")
    np.savez(tmp_path / "pickled.npz", video=np.array([object()], dtype=object))
    with pytest.raises(WorldModelError, match="not a readable clip"):
        load_clip(tmp_path / "pickled.npz")
    only_static = {k: streams[k] for k in ("video", "static_rgb")}
    save_clip(tmp_path / "mesh_less" / "a.npz", **only_static)
    with pytest.raises(WorldModelError, match="layout 'mesh' needs streams static_rgb, robot_rgb"):
        ClipDataset(tmp_path / "mesh_less", "train", get_layout("mesh"))
