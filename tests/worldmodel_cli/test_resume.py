"""`h2r train` killed mid-run and resumed reproduces the uninterrupted run's losses."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from synthetic import write_clips

from h2r.io import one_writer

CONFIG = {"preset": "tiny",
          "model": {"frames": 4, "height": 16, "width": 16, "patch_hw": 4, "dim": 32, "depth": 1, "heads": 2,
                    "shift_ref_hw": [16, 16]},
          "train": {"steps": 24, "batch_size": 2, "warmup_steps": 4, "log_every": 1, "eval_every": 8,
                    "ckpt_every": 8, "sample_every": 12, "sample_steps": 2, "ema_decay": 0.9,
                    "cond_dropout": 0.3}}


def h2r_train(clips: Path, config: Path, run: Path, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-m", "h2r", "train", "--data", str(clips), "--config", str(config),
                             "-o", str(run), "--threads", "1", *extra], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def metrics(run: Path) -> dict[int, dict]:
    path = run / "metrics.jsonl"
    lines = path.read_text().splitlines() if path.is_file() else []
    return {r["step"]: r for r in map(json.loads, lines)}


def train_s(run: Path) -> float:
    return json.loads((run / "checkpoint" / "config.json").read_text())["train_s"]


@pytest.mark.slow
def test_kill_and_resume_reproduces_losses(tmp_path):
    clips = write_clips(tmp_path / "clips", 6, 16, 16, [2, 6, 9], [2.0, 1.0, 1.5], heldout=1)
    config = tmp_path / "config.json"
    config.write_text(json.dumps(CONFIG))
    full = h2r_train(clips, config, tmp_path / "full")
    interrupted = h2r_train(clips, config, tmp_path / "interrupted")
    deadline = time.time() + 240
    while max(metrics(tmp_path / "interrupted"), default=0) < 13:
        assert interrupted.poll() is None and time.time() < deadline, interrupted.communicate()
        time.sleep(0.05)
    interrupted.send_signal(signal.SIGKILL)
    interrupted.wait()
    killed_at = max(metrics(tmp_path / "interrupted"))
    assert killed_at < CONFIG["train"]["steps"]
    _, err = full.communicate(timeout=240)
    assert full.returncode == 0, err
    before_s = train_s(tmp_path / "interrupted")  # wall time up to the last checkpoint before the kill
    resumed = h2r_train(clips, config, tmp_path / "interrupted", "--resume")
    _, err = resumed.communicate(timeout=240)
    assert resumed.returncode == 0, err
    assert 0 < before_s < train_s(tmp_path / "interrupted"), "resuming must add to the recorded training time"
    expected, got = metrics(tmp_path / "full"), metrics(tmp_path / "interrupted")
    assert sorted(got) == sorted(expected) == list(range(1, 25))
    for step in expected:
        assert got[step]["loss"] == pytest.approx(expected[step]["loss"], rel=1e-6, abs=1e-7), step
        if "heldout_loss" in expected[step]:
            assert got[step]["heldout_loss"] == pytest.approx(expected[step]["heldout_loss"], rel=1e-6), step
    assert (tmp_path / "full" / "loss_curve.png").stat().st_size > 1000
    assert len((tmp_path / "interrupted" / "commands.txt").read_text().splitlines()) == 2  # start, resume
    assert sorted(p.name for p in (tmp_path / "full" / "samples").iterdir()) == ["step_0000012.mp4",
                                                                               "step_0000024.mp4"]


def test_train_refuses_a_used_run_dir_and_bad_resume(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "notes.txt").write_text("x")
    clips = write_clips(tmp_path / "clips", 6, 16, 16, [2], [2.0])
    config = tmp_path / "config.json"
    config.write_text(json.dumps(CONFIG))
    proc = h2r_train(clips, config, run)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and err.strip().startswith("h2r train: error:") and "--resume" in err
    proc = h2r_train(clips, config, run, "--resume")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "nothing to resume" in err and len(err.strip().splitlines()) == 1


def test_train_refuses_a_run_dir_another_process_is_training(tmp_path):
    clips = write_clips(tmp_path / "clips", 6, 16, 16, [2], [2.0])
    config = tmp_path / "config.json"
    config.write_text(json.dumps(CONFIG))
    with one_writer(tmp_path / "run", "a training run"):  # as a first `h2r train` into the folder holds it
        proc = h2r_train(clips, config, tmp_path / "run", "--resume")
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and len(err.strip().splitlines()) == 1
    assert f"another process (pid {os.getpid()}) is writing a training run" in err
    assert not (tmp_path / "run").exists()
    with one_writer(tmp_path / "run", "a training run"):  # released: taken again
        pass


def test_gradient_accumulation_equals_the_larger_batch(tmp_path):
    import torch

    from worldmodel.checkpoint import load_checkpoint
    from worldmodel.config import RunConfig, TinyModelConfig, TrainConfig
    from worldmodel.train import train

    torch.set_num_threads(1)
    clips = write_clips(tmp_path / "clips", 6, 16, 16, [2, 6, 9], [2.0, 1.0, 1.5])
    model = TinyModelConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in CONFIG["model"].items()})
    common = {"steps": 4, "warmup_steps": 1, "log_every": 1, "ema_decay": 0.0, "cond_dropout": 0.3}
    train(RunConfig(model, TrainConfig(batch_size=2, **common)), clips, tmp_path / "batch")
    train(RunConfig(model, TrainConfig(batch_size=1, grad_accum=2, **common)), clips, tmp_path / "accum")
    for a, b in zip(metrics(tmp_path / "batch").values(), metrics(tmp_path / "accum").values()):
        assert a["loss"] == pytest.approx(b["loss"], rel=1e-5)
    big, small = load_checkpoint(tmp_path / "batch"), load_checkpoint(tmp_path / "accum")
    for (name, p), q in zip(big.named_parameters(), small.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-6, msg=name)
