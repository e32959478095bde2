"""A corpus of malformed inputs, made here, for every verb that reads a file: each is refused cleanly.

Clean: exit code 2 (1 for a batch whose clips failed), at most 3 lines on stderr, no traceback, and
nothing left at or beside the output. Run in process through ``h2r.cli.main``.
"""

from __future__ import annotations

import io
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch

from h2r.cli import main
from h2r.formats.hand_clip import hand_clip_arrays
from h2r.formats.streams import STREAMS, StreamsBundle, save_streams
from h2r.formats.trajectory import Trajectory, save_trajectory
from h2r.robots import load_robot
from tests.batch.conftest import tiny_clip
from tests.worldmodel.synthetic import write_clips
from worldmodel.checkpoint import save_checkpoint
from worldmodel.config import TinyModelConfig, TrainConfig
from worldmodel.model import VideoDiT

FRAMES, H, W = 5, 48, 64
MODEL = dict(frames=4, height=16, width=16, patch_hw=4, dim=16, depth=1, heads=2, shift_ref_hw=(16, 16))


def _npz_bytes(arrays: dict) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _file_variants(valid: bytes) -> dict[str, bytes]:
    """Damage that applies to any file: empty, truncated, garbage, text, a flipped byte in the middle."""
    rng = np.random.default_rng(0)
    flipped = bytearray(valid)
    flipped[len(flipped) // 2: len(flipped) // 2 + 64] = bytes(64 * [0xAB])
    return {"empty": b"", "truncated": valid[: len(valid) // 2], "garbage": rng.bytes(4096),
            "text": b"hello, not a file of this kind\n", "zip-garbage": b"PK\x03\x04" + rng.bytes(500),
            "flipped": bytes(flipped)}


def _clip_variants() -> dict[str, bytes]:
    base = {k: v for k, v in hand_clip_arrays(tiny_clip(0)).items() if v is not None}
    kp = base["keypoints"]

    def changed(**kw) -> bytes:
        return _npz_bytes({**{k: v for k, v in base.items() if k not in kw}, **{k: v for k, v in kw.items()
                                                                               if v is not None}})

    behind = kp.copy()
    behind[..., 2] *= -1
    return {**_file_variants(_npz_bytes(base)),
            "no-keypoints": changed(keypoints=None), "keypoints-str": changed(keypoints=np.full((5, 21, 3), "a")),
            "keypoints-nan": changed(keypoints=np.full_like(kp, np.nan)),
            "keypoints-inf": changed(keypoints=np.full_like(kp, np.inf)),
            "keypoints-shape": changed(keypoints=kp[:, :20]), "keypoints-2d": changed(keypoints=kp[0]),
            "keypoints-empty": changed(keypoints=kp[:0]), "keypoints-zero": changed(keypoints=np.zeros_like(kp)),
            "keypoints-behind": changed(keypoints=behind),
            "keypoints-collapsed": changed(keypoints=np.repeat(kp[:, :1], 21, axis=1)),
            "keypoints-complex": changed(keypoints=kp.astype(np.complex128)),
            "fps-nan": changed(fps=np.float64(np.nan)), "fps-zero": changed(fps=np.float64(0)),
            "fps-str": changed(fps=np.array("fast")), "fps-vector": changed(fps=np.ones(3)),
            "K-shape": changed(K=np.eye(2)), "K-nan": changed(K=np.full((3, 3), np.nan)),
            "K-zero-focal": changed(K=np.diag([0.0, 0.0, 1.0])),
            "size-negative": changed(image_size=np.array([-H, W])), "size-3": changed(image_size=np.array([H, W, 3])),
            "size-float": changed(image_size=np.array([H + 0.5, W])),
            "rgb-float": changed(rgb=base["rgb"].astype(np.float32)), "rgb-shape": changed(rgb=base["rgb"][:, :-1]),
            "depth-float16-mm": changed(depth_mm=base["depth_mm"].astype(np.float16)),
            "depth-negative": _npz_bytes({**{k: v for k, v in base.items() if k != "depth_mm"},
                                          "depth": -np.ones((FRAMES, H, W), np.float32)}),
            "mask-int": changed(hand_mask=base["hand_mask"].astype(np.int8)),
            "side-bad": changed(side=np.array("middle")), "side-int": changed(side=np.array(3)),
            "poses-nan": changed(T_world_cam=np.full((FRAMES, 4, 4), np.nan)),
            "object-array": _npz_bytes({**base, "text": np.array([{"a": 1}], dtype=object)}),
            }


def _write_all(folder: Path, variants: dict[str, bytes], suffix: str) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, data in variants.items():
        (folder / f"{name}{suffix}").write_bytes(data)
        paths.append(folder / f"{name}{suffix}")
    return paths


def _clean(capsys, argv: list[str], output: Path, code: int = 2) -> None:
    """``h2r ARGV`` exits ``code`` with <= 3 stderr lines, no traceback, and leaves nothing at or beside ``output``."""
    before = sorted(output.parent.iterdir()) if output.parent.is_dir() else None
    got = main(argv)
    err = capsys.readouterr().err
    assert got == code, (argv, got, err)
    lines = err.strip().splitlines()
    assert 1 <= len(lines) <= 3 and "Traceback" not in err and "internal error" not in err, (argv, err)
    assert not output.exists(), argv
    after = sorted(output.parent.iterdir()) if output.parent.is_dir() else None
    assert after == before, (argv, set(after or []) - set(before or []))


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> dict[str, Path | list[Path]]:
    root = tmp_path_factory.mktemp("fuzz")
    clip = tiny_clip(0)
    good_clip = root / "good_clip.npz"
    good_clip.write_bytes(_npz_bytes({k: v for k, v in hand_clip_arrays(clip).items() if v is not None}))
    robot = load_robot("panda_inspire")
    q = np.zeros((FRAMES, len(robot.joint_names)))
    traj = Trajectory(q=q, joint_names=robot.joint_names, fps=clip.fps, robot="panda_inspire", T_cam_base=np.eye(4))
    save_trajectory(root / "good_traj.npz", traj)
    valid_traj = (root / "good_traj.npz").read_bytes()
    names = np.array(robot.joint_names, dtype=str)
    traj_variants = {**_file_variants(valid_traj),
                     "q-nan": _npz_bytes({"q": np.full_like(q, np.nan), "joint_names": names, "fps": np.float64(16),
                                          "robot": np.array("panda_inspire"), "T_cam_base": np.eye(4)}),
                     "q-frames": _npz_bytes({"q": q[:2], "joint_names": names, "fps": np.float64(16),
                                             "robot": np.array("panda_inspire"), "T_cam_base": np.eye(4)}),
                     "joints-other": _npz_bytes({"q": q[:, :3], "joint_names": names[:3], "fps": np.float64(16),
                                                 "robot": np.array("panda_inspire"), "T_cam_base": np.eye(4)}),
                     "no-q": _npz_bytes({"joint_names": names})}
    # a streams bundle and a checkpoint, then damaged copies of each
    z = np.zeros((FRAMES, 16, 16), np.float32)
    bundle = StreamsBundle(static_rgb=np.zeros((1, 16, 16, 3), np.uint8), scene_depth=z[:1] + 1,
                           robot_rgb=np.zeros((FRAMES, 16, 16, 3), np.uint8), robot_depth=z, eef_depth=z,
                           robot_seg=np.full((FRAMES, 16, 16), -1, np.int16), meta={"fps": 16.0, "provenance": {}})
    streams = []
    for name, damage in [("meta-garbage", lambda d: (d / "meta.json").write_text("{not json")),
                         ("meta-list", lambda d: (d / "meta.json").write_text("[]")),
                         ("meta-missing", lambda d: (d / "meta.json").unlink()),
                         ("stream-empty", lambda d: (d / "robot_rgb.npz").write_bytes(b"")),
                         ("stream-truncated", lambda d: (d / "eef_depth.npz").write_bytes(
                             (d / "eef_depth.npz").read_bytes()[:100])),
                         ("stream-dtype", lambda d: (d / "robot_depth.npz").write_bytes(
                             _npz_bytes({"robot_depth": z.astype(np.float64)}))),
                         ("stream-shape", lambda d: (d / "robot_seg.npz").write_bytes(
                             _npz_bytes({"robot_seg": np.zeros((FRAMES, 3), np.int16)})))]:
        save_streams(root / "streams" / name, bundle)
        damage(root / "streams" / name)
        streams.append(root / "streams" / name)
    torch.manual_seed(0)
    model = VideoDiT(TinyModelConfig(**MODEL))
    checkpoints = []
    for name, damage in [("config-garbage", lambda d: (d / "config.json").write_bytes(b"\x00\xffgarbage")),
                         ("config-list", lambda d: (d / "config.json").write_text("[1, 2]")),
                         ("config-types", lambda d: (d / "config.json").write_text(json.dumps(
                             {**json.loads((d / "config.json").read_text()), "model": {"dim": "wide"}}))),
                         ("config-nan", lambda d: (d / "config.json").write_text(
                             (d / "config.json").read_text().replace('"lr": 0.0005', '"lr": NaN'))),
                         ("weights-truncated", lambda d: (d / "model.safetensors").write_bytes(
                             (d / "model.safetensors").read_bytes()[:64])),
                         ("weights-missing", lambda d: (d / "model.safetensors").unlink())]:
        save_checkpoint(root / "ckpt" / name, model, TrainConfig(), 1, "v")
        damage(root / "ckpt" / name)
        checkpoints.append(root / "ckpt" / name)
    clips = write_clips(root / "clips", 6, 16, 16, [2, 8], [1.0, 2.0], heldout=1)
    bad_clips = root / "bad_clips"
    bad_clips.mkdir()
    for name, data in _file_variants((clips / "clip_000.npz").read_bytes()).items():
        folder = bad_clips / name
        folder.mkdir()
        (folder / "clip_000.npz").write_bytes((clips / "clip_000.npz").read_bytes())
        (folder / "clip_001.npz").write_bytes(data)
    return {"root": root, "good_clip": good_clip, "good_traj": root / "good_traj.npz",
            "clips": _write_all(root / "bad_clip", _clip_variants(), ".npz"),
            "trajs": _write_all(root / "bad_traj", traj_variants, ".npz"),
            "streams": streams, "checkpoints": checkpoints, "good_data": clips,
            "bad_data": sorted(bad_clips.iterdir())}


def test_hands_and_retarget_refuse_every_malformed_clip(corpus, capsys, tmp_path):
    for clip in [*corpus["clips"], corpus["root"]]:  # the last: a folder of no known format
        _clean(capsys, ["hands", str(clip), "-o", str(tmp_path / "out" / "c.npz")], tmp_path / "out" / "c.npz")
        _clean(capsys, ["retarget", str(clip), "-o", str(tmp_path / "t.npz")], tmp_path / "t.npz")


def test_render_refuses_malformed_clips_and_trajectories(corpus, capsys, tmp_path):
    out = tmp_path / "streams"
    for traj in corpus["trajs"]:
        _clean(capsys, ["render", str(traj), "--clip", str(corpus["good_clip"]), "-o", str(out)], out)
    for clip in corpus["clips"][:12]:
        _clean(capsys, ["render", str(corpus["good_traj"]), "--clip", str(clip), "-o", str(out)], out)


def test_generate_refuses_damaged_streams_and_checkpoints(corpus, capsys, tmp_path):
    video = tmp_path / "v.mp4"
    good_ckpt = corpus["root"] / "ckpt_ok"
    save_checkpoint(good_ckpt, VideoDiT(TinyModelConfig(**MODEL)), TrainConfig(), 1, "v")
    for streams in corpus["streams"]:
        _clean(capsys, ["generate", str(streams), "--model", str(good_ckpt), "-o", str(video)], video)
    for ckpt in corpus["checkpoints"]:
        _clean(capsys, ["generate", str(corpus["root"] / "streams" / "meta-missing"), "--model", str(ckpt),
                        "-o", str(video)], video)
    good_streams = corpus["root"] / "streams_ok"
    save_streams(good_streams, StreamsBundle(**{n: np.zeros((1, 16, 16, 3) if n.endswith("rgb") else (1, 16, 16),
                                                              t) for n, t in STREAMS.items()}, meta={"fps": 16.0}))
    for ckpt in corpus["checkpoints"]:
        _clean(capsys, ["generate", str(good_streams), "--model", str(ckpt), "-o", str(video)], video)


def test_eval_refuses_damaged_checkpoints_and_clips(corpus, capsys, tmp_path):
    results = tmp_path / "r.json"
    for ckpt in corpus["checkpoints"]:
        _clean(capsys, ["eval", "--model", str(ckpt), "--data", str(corpus["good_data"]), "-o", str(results)],
               results)
    for data in corpus["bad_data"]:
        _clean(capsys, ["eval", "--baselines-only", "--data", str(data), "-o", str(results)], results)


def test_train_refuses_damaged_configs_data_and_resumes(corpus, capsys, tmp_path):
    run = tmp_path / "run"
    configs = {"syntax.yaml": "train: [1, 2\n", "tag.yaml": "!!python/object/apply:os.system ['true']\n",
               "list.yaml": "- 1\n- 2\n", "model-list.yaml": "model: [1]\n", "steps0.yaml": "train: {steps: 0}\n",
               "steps-str.yaml": "train: {steps: many}\n", "lr-nan.json": '{"train": {"lr": NaN}}',
               "garbage.json": "{,}", "empty.yaml": "", "binary.yaml": "\x00\xff\xfe",
               "preset-list.yaml": "preset: [tiny]\n", "unknown.yaml": "model: {width2: 3}\n"}
    for name, text in configs.items():
        (tmp_path / name).write_bytes(text.encode("latin1"))
        _clean(capsys, ["train", "--data", str(corpus["good_data"]), "--config", str(tmp_path / name), "-o", str(run)],
               run)
    for data in corpus["bad_data"]:
        _clean(capsys, ["train", "--data", str(data), "-o", str(run), "--steps", "1", "--batch-size", "1"], run)
    for steps in ("0", "-5", "x"):
        _clean(capsys, ["train", "--data", str(corpus["good_data"]), "-o", str(run), "--steps", steps], run)


def test_train_resume_refuses_a_damaged_checkpoint(corpus, capsys, tmp_path):
    config = tmp_path / "small.yaml"
    config.write_text(json.dumps({"model": {**MODEL, "shift_ref_hw": [16, 16]},
                                  "train": {"batch_size": 1, "warmup_steps": 1, "log_every": 1, "ckpt_every": 1,
                                            "eval_every": 100, "sample_every": 100}}))
    good = tmp_path / "good_run"
    argv = ["train", "--data", str(corpus["good_data"]), "--config", str(config), "--steps", "1"]
    assert main([*argv, "-o", str(good)]) == 0
    capsys.readouterr()
    damages: dict[str, Callable[[Path], None]] = {
        "state-truncated": lambda d: (d / "train_state.safetensors").write_bytes(
            (d / "train_state.safetensors").read_bytes()[:100]),
        "state-json": lambda d: (d / "train_state.json").write_text("{"),
        "config-garbage": lambda d: (d / "config.json").write_text("garbage"),
        "config-step": lambda d: (d / "config.json").write_text(json.dumps(
            {**json.loads((d / "config.json").read_text()), "step": "one"})),
    }
    for name, damage in damages.items():
        run = tmp_path / name
        shutil.copytree(good, run)
        damage(run / "checkpoint")
        before = sorted(p.name for p in run.rglob("*"))
        assert main([*argv[:-1], "2", "-o", str(run), "--resume"]) == 2, name
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) <= 3 and "Traceback" not in err, err
        assert sorted(p.name for p in run.rglob("*")) == before, name
    assert main([*argv, "-o", str(good), "--resume"]) == 2  # already trained 1 step of 1: nothing to train
    assert "nothing to train" in capsys.readouterr().err


def test_export_lerobot_and_batch_refuse_damaged_inputs(corpus, capsys, tmp_path):
    dataset = tmp_path / "ds"
    converted = tmp_path / "converted" / "clip"
    converted.mkdir(parents=True)
    (converted / "report.json").write_text("{garbage")
    _clean(capsys, ["export-lerobot", str(converted.parent), "-o", str(dataset)], dataset)
    (tmp_path / "file").write_text("")
    _clean(capsys, ["export-lerobot", str(converted.parent), "-o", str(tmp_path / "file" / "ds")],
           tmp_path / "file" / "ds")
    out = tmp_path / "batch"
    bad = corpus["root"] / "bad_clip"
    inputs = [str(bad / f"{name}.npz") for name in ("empty", "garbage", "keypoints-behind", "fps-nan")]
    assert main(["convert-batch", *inputs, "-o", str(out), "--no-generate"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "4 of 4 clips failed" in err
    assert sorted(p.name for p in out.iterdir()) == ["manifest.jsonl"]
    _clean(capsys, ["convert-batch", inputs[0], "-o", str(tmp_path / "file" / "b"), "--no-generate"],
           tmp_path / "file" / "b")


@pytest.mark.parametrize("argv", [["retarget", "C", "-o", "T", "--base-pose=nan,0,0,0,0,0"],
                                  ["retarget", "C", "-o", "T", "--base-pose", "1,2,3"],
                                  ["retarget", "C", "-o", "T", "--base-pose=" + ",".join(["2"] * 16)],
                                  ["render", "T", "--clip", "C", "-o", "S", "--size", "0x0"],
                                  ["render", "T", "--clip", "C", "-o", "S", "--size", "abc"],
                                  ["generate", "S", "--model", "M", "-o", "V", "--steps", "0"],
                                  ["generate", "S", "--model", "M", "-o", "V", "--guidance", "inf"],
                                  ["eval", "--baselines-only", "--data", "D", "-o", "R", "--steps", "-1"],
                                  ["train", "--data", "D", "-o", "R", "--lr", "nan"],
                                  ["convert-batch", "C", "-o", "O", "--workers", "0"],
                                  ["nosuchverb"]])
def test_bad_numbers_and_arguments_are_three_lines_at_most(argv, corpus, capsys, tmp_path):
    paths = {"C": str(corpus["good_clip"]), "T": str(tmp_path / "t.npz"), "S": str(tmp_path / "s"),
             "M": str(tmp_path / "m"), "V": str(tmp_path / "v.mp4"), "D": str(tmp_path / "d"),
             "R": str(tmp_path / "r"), "O": str(tmp_path / "o")}
    _clean(capsys, [paths.get(a, a) for a in argv], tmp_path / "t.npz")
