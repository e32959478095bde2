"""Run by test_distributed.py (under torchrun or alone): train, then save this rank's parameters."""

from __future__ import annotations

import sys
from pathlib import Path

import torch
from safetensors.torch import save_file

import worldmodel.train as wm_train
from worldmodel.config import RunConfig, TinyModelConfig, TrainConfig


def main(clips: str, out: str, batch_size: int, fsdp: bool) -> None:
    torch.set_num_threads(1)
    model = TinyModelConfig(frames=4, height=16, width=16, patch_hw=4, dim=32, depth=2, heads=2,
                            shift_ref_hw=(16, 16))
    cfg = TrainConfig(steps=6, batch_size=batch_size, lr=1e-3, warmup_steps=2, ema_decay=0.0, log_every=1,
                      eval_every=10**9, ckpt_every=10**9, sample_every=10**9, cond_dropout=0.3,
                      fsdp=fsdp)
    captured = {}
    original = wm_train.distributed.wrap

    def wrap_and_keep(core, *args):
        captured["core"] = core
        return original(core, *args)

    wm_train.distributed.wrap = wrap_and_keep
    wm_train.train(RunConfig(model, cfg), clips, out)
    rank = torch.distributed.get_rank() if torch.distributed.is_initialized() else 0
    state = {k: (v.full_tensor() if hasattr(v, "full_tensor") else v).detach().contiguous()
             for k, v in captured["core"].state_dict().items()}
    save_file(state, str(Path(out) / f"params_rank{rank}.safetensors"))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:] == ["fsdp"])
