"""torchrun with 2 CPU processes (gloo; DDP or FSDP2) trains like one process with twice the batch."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file
from synthetic import write_clips

WORKER = Path(__file__).with_name("ddp_worker.py")
# Same samples and noise in both runs; only the order of float reductions differs (per-rank means
# averaged by all-reduce vs one mean), so losses and weights agree to float32 rounding.
TOLERANCE = {"rtol": 1e-4, "atol": 1e-5}


def run(cmd: list[str], cwd: Path) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(WORKER.parent)}
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=400,
                          check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]


def losses(run_dir: Path) -> list[float]:
    return [json.loads(line)["loss"] for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["ddp", "fsdp"])
def test_two_ranks_match_one_process_with_twice_the_batch(tmp_path, mode):
    clips = write_clips(tmp_path / "clips", 6, 16, 16, [1, 4, 7, 9, 3], [2.0, 1.0, 1.5, 0.5, 2.5])
    port = {"ddp": "29617", "fsdp": "29627"}[mode]
    run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", port,
         str(WORKER), str(clips), str(tmp_path / "ddp"), "1", *(["fsdp"] if mode == "fsdp" else [])], tmp_path)
    run([sys.executable, str(WORKER), str(clips), str(tmp_path / "single"), "2"], tmp_path)
    rank0 = load_file(str(tmp_path / "ddp" / "params_rank0.safetensors"))
    rank1 = load_file(str(tmp_path / "ddp" / "params_rank1.safetensors"))
    single = load_file(str(tmp_path / "single" / "params_rank0.safetensors"))
    initial_changed = False
    for name in single:
        torch.testing.assert_close(rank0[name], rank1[name], rtol=0, atol=0)  # identical across ranks
        torch.testing.assert_close(rank0[name], single[name], **TOLERANCE)
        initial_changed |= bool(single[name].abs().max() > 0)
    assert initial_changed
    gathered = load_file(str(tmp_path / "ddp" / "checkpoint" / "model.safetensors"))  # unsharded on save
    for name in single:
        torch.testing.assert_close(gathered[name], single[name], **TOLERANCE)
    ddp_losses, single_losses = losses(tmp_path / "ddp"), losses(tmp_path / "single")
    assert len(ddp_losses) == len(single_losses) == 6
    torch.testing.assert_close(torch.tensor(ddp_losses), torch.tensor(single_losses), **TOLERANCE)
    assert len(set(single_losses)) > 1
