"""`h2r generate`: a streams bundle and a checkpoint in, an mp4 out; bad input is a one-line error."""

from __future__ import annotations

import numpy as np
import torch
from synthetic import push_clip

from h2r.cli import main
from h2r.formats.streams import StreamsBundle, save_streams
from h2r.formats.video import read_mp4
from worldmodel.checkpoint import save_checkpoint
from worldmodel.config import TinyModelConfig, TrainConfig
from worldmodel.model import VideoDiT


def bundle(frames: int, height: int, width: int) -> StreamsBundle:
    clip = push_clip(frames, height, width, row=10, speed=3.0, size=8)
    robot = clip["robot_rgb"].any(axis=-1)
    depth = np.where(robot, 0.8, 0.0).astype(np.float32)
    return StreamsBundle(static_rgb=clip["static_rgb"], scene_depth=np.full((frames, height, width), 1.5, np.float32),
                         robot_rgb=clip["robot_rgb"], robot_depth=depth, eef_depth=depth,
                         robot_seg=np.where(robot, 0, -1).astype(np.int16),
                         meta={"K": np.eye(3).tolist(), "fps": 8.0, "robot": "test", "provenance": {}})


def test_generate_writes_a_video_at_the_bundle_size(tmp_path, capsys):
    torch.manual_seed(0)
    model = VideoDiT(TinyModelConfig(frames=4, height=16, width=32, patch_hw=4, dim=32, depth=1, heads=2))
    save_checkpoint(tmp_path / "ckpt", model, TrainConfig(), 1, "test")
    save_streams(tmp_path / "streams", bundle(4, 40, 64))
    out = tmp_path / "robot.mp4"
    assert main(["generate", str(tmp_path / "streams"), "--model", str(tmp_path / "ckpt"), "-o", str(out),
                 "--steps", "2", "--seed", "1"]) == 0
    frames, fps = read_mp4(out)
    assert frames.shape == (4, 40, 64, 3) and fps == 8.0
    assert "wrote 4 frames at 40x64" in capsys.readouterr().out


def test_generate_with_a_non_checkpoint_is_a_one_line_error(tmp_path, capsys):
    save_streams(tmp_path / "streams", bundle(4, 16, 32))
    code = main(["generate", str(tmp_path / "streams"), "--model", str(tmp_path), "-o", str(tmp_path / "x.mp4")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("h2r generate: error:") and "not a world-model checkpoint" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "x.mp4").exists()
