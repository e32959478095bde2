"""World-model speed: tiny-config training steps/s and peak memory on this CPU, sampling time for one
clip, and the Wan2.1-Fun-14B-InP adapter's parameter count and estimated memory at 81x480x832.

    python benchmarks/worldmodel_speed.py [--threads 1 2] [--steps 5]

Prints a table (one column per torch thread count, and their ratio) and writes
benchmarks/results/worldmodel_speed.json with the machine's load average, since a shared CPU
changes these numbers several-fold.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import time
from pathlib import Path

import torch

from worldmodel.config import PRESETS
from worldmodel.layouts import get_layout
from worldmodel.model import VideoDiT
from worldmodel.sample import generate
from worldmodel.train import flow_loss, sample_generator

RESULTS = Path(__file__).parent / "results" / "worldmodel_speed.json"


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def tiny_training(steps: int) -> dict:
    run = PRESETS["tiny"]
    cfg, train_cfg = run.model, run.train
    torch.manual_seed(0)
    model = VideoDiT(cfg)
    optimizer = torch.optim.AdamW(model.parameters(), lr=train_cfg.lr, betas=train_cfg.betas)
    channels = 3 * len(get_layout(cfg.layout).required)
    batch_size = train_cfg.batch_size
    times = []
    for step in range(steps + 1):
        batch = {"video": torch.rand(batch_size, 3, cfg.frames, cfg.height, cfg.width) * 2 - 1,
                 "streams": torch.rand(batch_size, channels, cfg.frames, cfg.height, cfg.width) * 2 - 1,
                 "state": torch.zeros(batch_size, cfg.frames, 0),
                 "generators": [sample_generator(0, step * batch_size + j) for j in range(batch_size)]}
        start = time.perf_counter()
        loss = flow_loss(model, model, batch, train_cfg, cfg.shift, torch.device("cpu"), train_cfg.cond_dropout)
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        optimizer.step()
        if step > 0:  # the first step warms up allocators
            times.append(time.perf_counter() - start)
    step_s = sorted(times)[len(times) // 2]
    return {"params": sum(p.numel() for p in model.parameters()), "batch_size": batch_size,
            "clip": [cfg.frames, cfg.height, cfg.width], "median_step_s": step_s, "steps_per_s": 1 / step_s,
            "steps_per_hour": 3600 / step_s, "preset_steps": train_cfg.steps,
            "preset_hours": train_cfg.steps * step_s / 3600, "peak_rss_mib": peak_rss_mib(), "model": model}


def tiny_sampling(model: VideoDiT, steps: int) -> dict:
    cfg = model.config
    model.eval()
    frames = torch.randint(0, 256, (cfg.frames, cfg.height, cfg.width, 3), dtype=torch.uint8).numpy()
    conditions = {name: frames for name in model.layout.required}
    start = time.perf_counter()
    generate(model, conditions, steps=steps, seed=0)
    return {"sampling_steps": steps, "sample_clip_s": time.perf_counter() - start}


def wan_estimate(frames: int = 81, height: int = 480, width: int = 832, streams: int = 3) -> dict:
    """Parameter count (meta-device build) and a memory estimate for LoRA training / 4-step sampling."""
    try:
        from diffusers import WanTransformer3DModel

        from worldmodel.wan import (
            LATENT_CHANNELS,
            WAN_I2V_14B,
            add_lora,
            widen_patch_embedding,
        )
    except ImportError:
        return {"skipped": "diffusers/peft not installed"}
    with torch.device("meta"):
        transformer = WanTransformer3DModel(**WAN_I2V_14B)
        base = sum(p.numel() for p in transformer.parameters())
        widen_patch_embedding(transformer, LATENT_CHANNELS * streams)
        add_lora(transformer, 64, 64)
    total = sum(p.numel() for p in transformer.parameters())
    trainable = sum(p.numel() for p in transformer.parameters() if p.requires_grad)
    cfg = transformer.config
    dim = cfg.num_attention_heads * cfg.attention_head_dim
    tokens = ((frames - 1) // 4 + 1) * (height // 16) * (width // 16)  # VAE 4x8x8, patch 1x2x2
    frozen_gb = (total - trainable) * 2 / 1e9  # bf16
    trainable_gb = trainable * 16 / 1e9  # fp32 weight + grad + two Adam moments
    # Gradient checkpointing keeps each block's bf16 input; recomputing one block needs roughly
    # q, k, v, attention output, two FFN activations and norms: about (8 dim + 2 ffn) values per token.
    checkpoints_gb = cfg.num_layers * tokens * dim * 2 / 1e9
    block_gb = tokens * (8 * dim + 2 * cfg.ffn_dim) * 2 / 1e9
    return {"base_params": base, "adapter_params": total, "trainable_params": trainable, "tokens": tokens,
            "clip": [frames, height, width],
            "train_memory_gb_estimate": frozen_gb + trainable_gb + checkpoints_gb + block_gb,
            "sample_memory_gb_estimate": total * 2 / 1e9 + block_gb,
            "assumptions": "bf16 frozen weights, fp32 trainables+grads+AdamW, grad checkpointing per block, "
                           "batch 1, VAE/text encoder excluded"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--steps", type=int, default=5, help="timed training steps")
    parser.add_argument("--sample-steps", type=int, default=20)
    args = parser.parse_args()
    load_before = os.getloadavg()
    trains, samples = {}, {}
    for threads in args.threads:
        torch.set_num_threads(threads)
        trains[threads] = tiny_training(args.steps)
        samples[threads] = tiny_sampling(trains[threads].pop("model"), args.sample_steps)
    wan = wan_estimate()
    result = {"machine": platform.processor() or platform.machine(), "cpu_count": os.cpu_count(),
              "load_average_1_5_15": {"before": load_before, "after": os.getloadavg()},
              "torch": torch.__version__, "tiny_train": trains, "tiny_sample": samples, "wan14b": wan}
    first, last = args.threads[0], args.threads[-1]
    print(f"{'quantity':40s}" + "".join(f"{f'{t} thread(s)':>14s}" for t in args.threads)
          + f"{f'ratio {first}/{last}':>14s}")
    rows = [("tiny train step, batch 4, 17x64x112 [s]", lambda t: trains[t]["median_step_s"]),
            ("tiny steps/s", lambda t: trains[t]["steps_per_s"]),
            ("tiny preset steps [h]", lambda t: trains[t]["preset_hours"]),
            ("tiny sample one clip, 20 steps [s]", lambda t: samples[t]["sample_clip_s"])]
    for label, value in rows:
        print(f"{label:40s}" + "".join(f"{value(t):>14.3f}" for t in args.threads) + f"{value(first) / value(last):>14.2f}")
    print(f"{'tiny params':40s}{trains[first]['params']:>14,d}")
    print(f"{'peak RSS after all runs [MiB]':40s}{peak_rss_mib():>14.0f}")
    print(f"{'load average before / after':40s}{load_before[0]:>14.1f}{os.getloadavg()[0]:>14.1f}")
    if "adapter_params" in wan:
        print(f"{'wan14b params (adapter total)':40s}{wan['adapter_params']:>14,d}")
        print(f"{'wan14b trainable (patch embed + LoRA)':40s}{wan['trainable_params']:>14,d}")
        print(f"{'wan14b train memory estimate [GB]':40s}{wan['train_memory_gb_estimate']:>14.1f}")
        print(f"{'wan14b 4-step sampling memory est. [GB]':40s}{wan['sample_memory_gb_estimate']:>14.1f}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
