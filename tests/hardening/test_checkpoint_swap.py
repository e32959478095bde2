"""Checkpoint saves: a complete checkpoint exists at every instant, and killed saves leave nothing for long."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch

from worldmodel import checkpoint
from worldmodel.checkpoint import load_checkpoint, read_meta, save_checkpoint
from worldmodel.config import TinyModelConfig, TrainConfig
from worldmodel.model import VideoDiT

SMALL = dict(frames=4, height=16, width=16, patch_hw=4, dim=32, depth=1, heads=2, shift_ref_hw=(16, 16))
SAVER = """
import sys, torch
from worldmodel.checkpoint import save_checkpoint
from worldmodel.config import TinyModelConfig, TrainConfig
from worldmodel.model import VideoDiT
model = VideoDiT(TinyModelConfig(**{SMALL!r}))
state = {{"opt/w": torch.zeros(200_000)}}
print("ready", flush=True)
step = 1
while True:
    save_checkpoint(sys.argv[1], model, TrainConfig(), step, "v", state, {{"param_groups": []}})
    step += 1
"""


def _model() -> VideoDiT:
    torch.manual_seed(0)
    return VideoDiT(TinyModelConfig(**SMALL))


def _save(directory: Path, step: int) -> None:
    save_checkpoint(directory, _model(), TrainConfig(), step, "v", {"opt/w": torch.zeros(1000)}, {"param_groups": []})


def _dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_a_reader_always_finds_a_complete_checkpoint(tmp_path):
    directory = tmp_path / "run" / "checkpoint"
    _save(directory, 1)
    failures, stop = [], threading.Event()

    def read() -> None:
        while not stop.is_set():
            try:
                read_meta(tmp_path / "run")
            except Exception as exc:  # noqa: BLE001 - any failure is what the test looks for
                failures.append(exc)

    reader = threading.Thread(target=read)
    reader.start()
    try:
        for step in range(2, 30):
            _save(directory, step)
    finally:
        stop.set()
        reader.join()
    assert not failures, failures[:3]
    assert read_meta(directory)["step"] == 29
    assert sorted(p.name for p in directory.parent.iterdir()) == ["checkpoint"]


def test_kill_at_any_moment_leaves_a_loadable_checkpoint_and_the_next_save_cleans_up(tmp_path):
    directory = tmp_path / "run" / "checkpoint"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    for delay in (0.05, 0.13, 0.29, 0.41):
        saver = subprocess.Popen([sys.executable, "-c", SAVER.format(SMALL=SMALL), str(directory)], env=env,
                                 stdout=subprocess.PIPE, text=True)
        assert saver.stdout.readline().strip() == "ready"
        time.sleep(delay + (0.3 if not directory.exists() else 0.0))
        saver.send_signal(signal.SIGKILL)
        saver.wait()
        model = load_checkpoint(tmp_path / "run")  # whatever the moment of the kill
        assert model.step >= 1
    _save(directory, 1000)
    assert read_meta(directory)["step"] == 1000
    assert sorted(p.name for p in directory.parent.iterdir()) == ["checkpoint"]  # killed saves' leftovers gone


@pytest.mark.skipif(sys.platform != "linux", reason="renameat2 is Linux's")
def test_a_save_over_a_checkpoint_is_one_rename_exchange(tmp_path, monkeypatch):
    results, exchange = [], checkpoint._exchange
    monkeypatch.setattr(checkpoint, "_exchange", lambda a, b: results.append(exchange(a, b)) or results[-1])
    _save(tmp_path / "checkpoint", 1)
    _save(tmp_path / "checkpoint", 2)
    assert results == [True] and read_meta(tmp_path / "checkpoint")["step"] == 2


def test_killed_fallback_swap_is_put_back_by_the_next_save(tmp_path, monkeypatch):
    monkeypatch.setattr(checkpoint, "_exchange", lambda a, b: False)  # file systems without RENAME_EXCHANGE
    directory = tmp_path / "checkpoint"
    _save(directory, 1)
    _save(directory, 2)  # the two-rename fallback
    assert read_meta(directory)["step"] == 2
    old = tmp_path / f".checkpoint.old-{_dead_pid()}"
    os.replace(directory, old)  # as a fallback swap killed between its two renames leaves it
    (tmp_path / f".checkpoint.{_dead_pid()}.abcd.tmp").mkdir()  # and a killed save's temporary
    assert load_checkpoint(directory).step == 2  # readers find the old copy
    _save(directory, 3)
    assert read_meta(directory)["step"] == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]


def test_a_live_process_temporary_is_kept(tmp_path):
    directory = tmp_path / "checkpoint"
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        held = tmp_path / f".checkpoint.{live.pid}.abcd.tmp"
        held.mkdir()
        _save(directory, 1)
        assert held.is_dir()
    finally:
        live.kill()
        live.wait()
