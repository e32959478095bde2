"""Training loop: rectified flow with AdamW, warm-up + cosine, clipping, EMA, DDP/FSDP2, resume.

Every random choice for one training sample (clip, temporal crop, noise level, noise, condition
dropout) comes from a generator seeded by ``(seed, global sample index)``. The data order is
therefore a function of the step alone, a resumed run repeats the uninterrupted one, and N ranks
with batch B see exactly the samples one process with batch N*B sees.
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from worldmodel import distributed
from worldmodel.checkpoint import (
    CHECKPOINT_DIR,
    build_model,
    load_trained_state,
    read_json,
    read_meta,
    read_weights,
    resolve,
    save_checkpoint,
)
from worldmodel.config import (
    RunConfig,
    TrainConfig,
    model_config_from_dict,
    replace,
    resolution_shift,
    static_at_window_start,
    to_dict,
    train_config_from_dict,
)
from worldmodel.data import ClipDataset, to_uint8
from worldmodel.errors import WorldModelError
from worldmodel.flow import (
    euler_sample,
    noisy_and_target,
    sample_training_sigma,
    sampling_sigmas,
)
from worldmodel.layouts import get_layout

METRICS_FILE = "metrics.jsonl"
RESUMABLE_FIELDS = ("steps", "log_every", "eval_every", "ckpt_every", "sample_every", "sample_steps")  # may change on --resume
_HELDOUT_KEY = 1 << 40  # sample-index offset so held-out noise never coincides with training noise


@dataclass(frozen=True)
class Callbacks:
    """Hooks for the caller (progress, sample videos); called on rank 0 only."""

    on_log: Callable[[dict[str, Any]], None] | None = None
    on_sample: Callable[[int, np.ndarray, np.ndarray], None] | None = None  # step, generated, target


def lr_at(step: int, cfg: TrainConfig) -> float:
    """Linear warm-up to ``lr``, then cosine decay to ``min_lr_ratio * lr`` at ``steps``."""
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    progress = min(1.0, (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps))
    floor = cfg.min_lr_ratio * cfg.lr
    return floor + 0.5 * (cfg.lr - floor) * (1 + math.cos(math.pi * progress))


def sample_generator(seed: int, index: int) -> torch.Generator:
    return torch.Generator().manual_seed((seed * 1_000_003 + index) % (1 << 63))


def make_batch(dataset: ClipDataset, samples: list[tuple[int, int]], frames: int, seed: int,
               random_crop: bool, crop_hw: tuple[int, int] = (0, 0), crop_focus: float = 0.0,
               carry_share: float = 0.0) -> dict[str, Any]:
    """Load and crop ``(sample key, clip index)`` pairs; attach each sample's generator.

    With ``random_crop`` a random window of ``frames`` frames is taken; with ``crop_hw`` also a spatial
    crop, centred (with probability ``crop_focus``) on a random robot or moving-object pixel. With
    probability ``carry_share`` a sample's static context is its clip's decided carry (a dataset with
    ``carry``)."""
    videos, streams, states, moving, gens = [], [], [], [], []
    for key, clip_index in samples:
        gen = sample_generator(seed, key)
        item = dataset[clip_index]
        t_total = item["video"].shape[1]
        start = int(torch.randint(t_total - frames + 1, (), generator=gen)) if random_crop else 0
        rows, cols = (_crop_window(item["focus"][start:start + frames], crop_hw, crop_focus, gen)
                      if max(crop_hw) > 0 else (slice(None), slice(None)))
        videos.append(item["video"][:, start:start + frames, rows, cols])
        clip_streams = item["streams"]
        if carry_share > 0 and float(torch.rand((), generator=gen)) < carry_share:
            clip_streams = torch.cat([item["carry"], clip_streams[3:]])  # static RGB is the first stream
        streams.append(clip_streams[:, start:start + frames, rows, cols])
        states.append(item["state"][start:start + frames])
        if "moving" in item:
            moving.append(item["moving"][start:start + frames, rows, cols])
        gens.append(gen)
    batch = {"video": torch.stack(videos), "streams": torch.stack(streams), "state": torch.stack(states),
             "generators": gens}
    if moving:
        batch["moving"] = torch.stack(moving)  # (B, T, H, W) bool
    return batch


def _crop_window(focus: torch.Tensor, crop_hw: tuple[int, int], crop_focus: float, gen: torch.Generator
                 ) -> tuple[slice, slice]:
    """Row and column slices of one ``crop_hw`` crop of ``focus`` (T, H, W) bool frames."""
    height, width = focus.shape[1:]
    crop_h, crop_w = crop_hw
    points = focus.any(dim=0).nonzero()  # (N, 2) row, col
    if len(points) and float(torch.rand((), generator=gen)) < crop_focus:
        row, col = points[int(torch.randint(len(points), (), generator=gen))].tolist()
        top = min(max(row - crop_h // 2, 0), height - crop_h)
        left = min(max(col - crop_w // 2, 0), width - crop_w)
    else:
        top = int(torch.randint(height - crop_h + 1, (), generator=gen))
        left = int(torch.randint(width - crop_w + 1, (), generator=gen))
    return slice(top, top + crop_h), slice(left, left + crop_w)


def training_samples(seed: int, first: int, count: int, n_clips: int) -> list[tuple[int, int]]:
    """Global sample indices ``first .. first+count-1`` and their clips: a fresh permutation per epoch."""
    return [(k, int(_permutation(seed, k // n_clips, n_clips)[k % n_clips])) for k in range(first, first + count)]


def _permutation(seed: int, epoch: int, n: int) -> torch.Tensor:
    return torch.randperm(n, generator=torch.Generator().manual_seed(seed * 7919 + epoch))


def flow_loss(model: nn.Module, core: nn.Module, batch: dict[str, Any], cfg: TrainConfig,
              shift: float, device: torch.device, dropout: float) -> torch.Tensor:
    """Mean squared velocity error of one batch (noise and dropout from the per-sample generators);
    latent cells over the batch's ``moving`` pixels, when it has them, weigh ``cfg.moving_weight``. In
    training, a model with a carry gate adds ``cfg.carry_gate_weight`` times its ``carry_gate_loss``."""
    with torch.no_grad():
        z0, cond = core.encode(batch["video"].to(device), batch["streams"].to(device))
    gens = batch["generators"]
    sigma = torch.stack([sample_training_sigma(g, cfg.logit_mean, cfg.logit_std, shift) for g in gens])
    noise = torch.stack([torch.randn(z0.shape[1:], generator=g) for g in gens]).to(device, z0.dtype)
    keep = torch.stack([torch.rand((), generator=g) >= dropout for g in gens]).to(device)
    cond, state = core.drop_conditions(cond, batch["state"].to(device), keep)
    sigma = sigma.to(device)
    z_s, target = noisy_and_target(z0, noise, sigma)
    with torch.autocast("cuda", torch.bfloat16, enabled=device.type == "cuda" and cfg.bf16):
        v = model(z_s, sigma, cond, state)
    error = (v.float() - target.float()) ** 2
    if "moving" in batch:
        moving = F.adaptive_max_pool3d(batch["moving"].to(device, torch.float32)[:, None], z0.shape[2:])  # (B,1,T',h,w)
        error = error * (1 + (cfg.moving_weight - 1) * moving)
    if model.training and cfg.carry_gate_weight > 0 and getattr(core, "carry_parts", None) is not None:
        return error.mean() + cfg.carry_gate_weight * core.carry_gate_loss(z0)
    return error.mean()


class EMA:
    """An exponential moving average of a model's floating-point parameters (a full copy)."""

    def __init__(self, model: nn.Module, decay: float):
        self.decay = decay
        self.model = copy.deepcopy(model).eval().requires_grad_(False)

    @torch.no_grad()
    def update(self, model: nn.Module, step: int) -> None:
        decay = min(self.decay, (1 + step) / (10 + step))
        for ema_p, p in zip(self.model.parameters(), model.parameters()):
            ema_p.lerp_(p.detach(), 1 - decay)


def train(run: RunConfig, data_dir: str | os.PathLike, out_dir: str | os.PathLike, resume: bool = False,
          callbacks: Callbacks = Callbacks(), code_version: str = "") -> Path:
    """Train ``run`` on the clips in ``data_dir``; checkpoints and metrics go to ``out_dir``.

    Launch under ``torchrun`` for data parallelism (DDP; FSDP2 when ``run.train.fsdp``).
    Returns the final checkpoint directory.
    """
    cfg = run.train
    out_dir = Path(out_dir)
    if resume:
        _check_resumable(out_dir, run)
    rank, world, device = distributed.setup()
    layout = get_layout(run.model.layout)
    cropped = max(cfg.crop_hw) > 0
    train_set = ClipDataset(data_dir, "train", layout, moving=cfg.moving_weight != 1, focus=cropped,
                            carry=cfg.carry_share > 0)
    heldout = _optional_split(data_dir, "heldout", layout, train_set.state_dim)
    model_cfg = _fit_to_data(run.model, train_set)
    if cropped:
        _check_crop(model_cfg, cfg.crop_hw)
    torch.manual_seed(cfg.seed)
    core = build_model(model_cfg).to(device)
    if cfg.init_from and not resume:
        init_from_checkpoint(core, cfg.init_from)
    freeze_all_but(core, cfg.train_only)
    core.grad_checkpointing = cfg.grad_checkpointing
    ema = EMA(core, cfg.ema_decay) if cfg.ema_decay > 0 else None
    if ema is not None and cfg.fsdp and world > 1:
        raise WorldModelError("EMA is not supported with FSDP; set train.ema_decay: 0 for sharded runs")
    model = distributed.wrap(core, cfg.fsdp, world, device)
    trainable = [p for p in core.parameters() if p.requires_grad]  # after wrapping: FSDP2 swaps them
    optimizer = torch.optim.AdamW(trainable, lr=cfg.lr, betas=cfg.betas, weight_decay=cfg.weight_decay)
    start, earlier_s = _restore(out_dir, core, model, optimizer, ema, cfg) if resume else (0, 0.0)
    started = time.monotonic()
    if rank == 0:
        _trim_metrics(out_dir / METRICS_FILE, start)
    shift = resolution_shift(model_cfg, model_cfg.height, model_cfg.width)
    global_batch = cfg.batch_size * world
    model.train()
    for step in range(start, cfg.steps):
        for group in optimizer.param_groups:
            group["lr"] = lr_at(step, cfg)
        optimizer.zero_grad(set_to_none=True)
        loss = torch.zeros((), device=device)
        for micro in range(cfg.grad_accum):
            first = (step * cfg.grad_accum + micro) * global_batch + rank * cfg.batch_size
            batch = make_batch(train_set, training_samples(cfg.seed, first, cfg.batch_size, len(train_set)),
                               model_cfg.frames, cfg.seed, random_crop=not static_at_window_start(model_cfg),
                               crop_hw=cfg.crop_hw, crop_focus=cfg.crop_focus, carry_share=cfg.carry_share)
            micro_loss = flow_loss(model, core, batch, cfg, shift, device, cfg.cond_dropout) / cfg.grad_accum
            micro_loss.backward()
            loss += micro_loss.detach()
        grad_norm = torch.nn.utils.clip_grad_norm_(trainable, cfg.grad_clip)
        optimizer.step()
        if ema is not None:
            ema.update(core, step)
        done = step + 1
        record: dict[str, Any] = {"step": done, "loss": distributed.mean(loss.detach()),
                                  "lr": optimizer.param_groups[0]["lr"], "grad_norm": distributed.local_float(grad_norm)}
        if heldout is not None and (done % cfg.eval_every == 0 or done == cfg.steps):
            record["heldout_loss"] = heldout_loss(ema.model if ema else model, core, heldout, model_cfg.frames,
                                                  cfg, shift, device)
        if rank == 0 and (done % cfg.log_every == 0 or "heldout_loss" in record or done == cfg.steps):
            _append_metrics(out_dir / METRICS_FILE, record)
        if rank == 0 and callbacks.on_log:
            callbacks.on_log(record)
        if callbacks.on_sample and done % cfg.sample_every == 0 and (heldout or train_set):
            _sample_preview(ema.model if ema else model, core, heldout or train_set, cfg, shift, device,
                            done, callbacks.on_sample if rank == 0 else None)
        if done % cfg.ckpt_every == 0 or done == cfg.steps:
            _save(out_dir, core, model, optimizer, ema, cfg, done, code_version, rank,
                  None if earlier_s is None else earlier_s + time.monotonic() - started)
    distributed.barrier()
    return out_dir / CHECKPOINT_DIR


def freeze_all_but(model: nn.Module, parts: tuple[str, ...]) -> None:
    """Freeze every parameter of ``model`` outside its submodules named ``parts`` (none frozen when empty)."""
    if not parts:
        return
    weighted = {name for name, child in model.named_children() if any(True for _ in child.parameters())}
    unknown = [p for p in parts if p not in weighted]
    if unknown:
        raise WorldModelError(f"train_only names {unknown}, not parts of this model with weights; valid: "
                              f"{sorted(weighted)}")
    for name, child in model.named_children():
        child.requires_grad_(name in parts)
    for param in model.parameters(recurse=False):
        param.requires_grad_(False)


def init_from_checkpoint(model: nn.Module, path: str | os.PathLike) -> None:
    """Start ``model`` from a checkpoint's weights: each stored tensor must match a parameter of the same name
    and shape; parameters the checkpoint lacks (a part the new config adds) keep their initialisation."""
    directory = resolve(path)
    state = read_weights(directory / "model.safetensors")
    own = dict(model.named_parameters())
    misfit = [k for k, v in state.items() if k not in own or own[k].shape != v.shape]
    if misfit:
        raise WorldModelError(f"{directory}: weights do not fit this model ({len(misfit)} tensors, e.g. "
                              f"{misfit[0]!r}); init_from takes a checkpoint of the same backbone and widths")
    model.load_state_dict(state, strict=False)


def _fit_to_data(model_cfg: Any, data: ClipDataset) -> Any:
    t, h, w, _ = data.shape
    if (h, w) != (model_cfg.height, model_cfg.width) or t < model_cfg.frames:
        raise WorldModelError(f"clips are {t}x{h}x{w} (frames x height x width) but the model expects at least "
                              f"{model_cfg.frames}x{model_cfg.height}x{model_cfg.width}; prepare clips at "
                              "that size or set model height/width/frames in a config file")
    if not get_layout(model_cfg.layout).uses_state:
        return model_cfg
    if data.state_dim == 0:
        raise WorldModelError("layout 'state' needs clips with a (T, D > 0) state array; "
                              "prepare them with `h2r prepare` or pick --layout mesh_depth")
    return replace(model_cfg, state_dim=data.state_dim)


def _check_crop(model_cfg: Any, crop_hw: tuple[int, int]) -> None:
    """Crops must fit in the frame, and the model must accept them (only convolutional models do)."""
    if model_cfg.backbone != "unet":
        raise WorldModelError(f"crop_hw {crop_hw} needs a fully convolutional backbone (unet), not "
                              f"{model_cfg.backbone!r}; set train.crop_hw: [0, 0] or use --config unet")
    if crop_hw[0] > model_cfg.height or crop_hw[1] > model_cfg.width:
        raise WorldModelError(f"crop_hw {crop_hw} is larger than the {model_cfg.height}x{model_cfg.width} clips")
    try:
        replace(model_cfg, height=crop_hw[0], width=crop_hw[1])
    except WorldModelError as exc:
        raise WorldModelError(f"crop_hw {crop_hw}: {exc}") from None


def _optional_split(root: str | os.PathLike, split: str, layout: Any, state_dim: int) -> ClipDataset | None:
    try:
        return ClipDataset(root, split, layout, state_dim=state_dim)
    except WorldModelError as exc:
        if f"no {split!r} clips" in str(exc):
            return None
        raise


@torch.no_grad()
def heldout_loss(model: nn.Module, core: nn.Module, data: ClipDataset, frames: int, cfg: TrainConfig,
                 shift: float, device: torch.device) -> float:
    """Plain (unweighted) flow loss over every held-out clip with fixed noise, comparable over time and runs."""
    was_training = model.training
    model.eval()
    losses = []
    for start in range(0, len(data), cfg.batch_size):
        samples = [(_HELDOUT_KEY + i, i) for i in range(start, min(len(data), start + cfg.batch_size))]
        batch = make_batch(data, samples, frames, cfg.seed, random_crop=False)
        losses.append(float(flow_loss(model, core, batch, cfg, shift, device, 0.0)) * len(samples))
    model.train(was_training)
    return sum(losses) / len(data)


def _sample_preview(model: nn.Module, core: nn.Module, data: ClipDataset, cfg: TrainConfig, shift: float,
                    device: torch.device, step: int, report: Callable | None) -> None:
    batch = make_batch(data, [(_HELDOUT_KEY, 0)], core.config.frames, cfg.seed, random_crop=False)
    z0, cond = core.encode(batch["video"].to(device), batch["streams"].to(device))
    noise = torch.randn(z0.shape, generator=torch.Generator().manual_seed(cfg.seed)).to(device, z0.dtype)
    was_training = model.training
    model.eval()
    z = euler_sample(model, cond, batch["state"].to(device), noise, sampling_sigmas(cfg.sample_steps, shift))
    model.train(was_training)
    if report:
        report(step, to_uint8(core.decode(z)[0]), to_uint8(batch["video"][0]))


def _append_metrics(path: Path, record: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as f:
        f.write(json.dumps(record) + "\n")


def _trim_metrics(path: Path, last_step: int) -> None:
    """Drop records after ``last_step`` (left by a run that died after its last checkpoint)."""
    if not path.is_file():
        return
    kept = [line for line in path.read_text().splitlines()
            if (step := _record_step(line)) is not None and step <= last_step]
    path.write_text("".join(line + "\n" for line in kept))


def _record_step(line: str) -> int | None:
    """The step of one metrics line; None for a torn or foreign line (a run killed while appending)."""
    try:
        record = json.loads(line)
    except ValueError:
        return None
    return record.get("step") if isinstance(record, dict) and type(record.get("step")) is int else None


def _save(out_dir: Path, core: nn.Module, model: nn.Module, optimizer: torch.optim.Optimizer, ema: EMA | None,
          cfg: TrainConfig, step: int, code_version: str, rank: int, train_s: float | None) -> None:
    weights, opt_tensors, opt_meta = distributed.full_train_state(core, model, optimizer)
    if rank == 0:
        state = {**{f"model/{k}": v for k, v in weights.items()}, **opt_tensors}
        save_checkpoint(out_dir / CHECKPOINT_DIR, ema.model if ema else core, cfg, step, code_version,
                        state, opt_meta, weights=None if ema else weights, train_s=train_s)
    distributed.barrier()


def _changed(earlier: Any, now: Any, allowed: tuple[str, ...] = ()) -> tuple[dict[str, Any], list[str]]:
    """The earlier config as a dict, and the fields other than ``allowed`` where ``now`` differs from it."""
    before, after = to_dict(earlier), to_dict(now)
    return before, sorted(k for k in after if k not in allowed and before.get(k) != after[k])


def _check_resumable(out_dir: Path, run: RunConfig) -> None:
    """Refuse, before any work, a resume with no checkpoint, other configs, or nothing left to train."""
    directory = out_dir / CHECKPOINT_DIR
    if not (directory / "train_state.safetensors").is_file():
        raise WorldModelError(f"{out_dir}: nothing to resume (no {CHECKPOINT_DIR}/train_state.safetensors); "
                              "drop --resume to start a new run")
    meta = read_meta(directory)
    _check_same_configs(directory, meta, replace(run.model, state_dim=meta["model"].get("state_dim")), run.train)
    if meta["step"] >= run.train.steps:
        raise WorldModelError(f"{directory}: already trained {meta['step']} steps, and steps is {run.train.steps}: "
                              f"nothing to train; pass --steps above {meta['step']} to train further")


def _check_same_configs(directory: Path, meta: dict[str, Any], model_cfg: Any, cfg: TrainConfig) -> None:
    """Refuse a model config or a training config that changes the objective or the optimisation (anything
    but the length and the logging/checkpoint cadence) against the checkpoint's."""
    earlier, changed = _changed(model_config_from_dict(meta["model"]), model_cfg)
    if changed:
        raise WorldModelError(f"{directory}: was trained with a different model config ({', '.join(changed)}: "
                              f"{', '.join(str(earlier.get(k)) for k in changed)}); resume with the same "
                              "--config/--layout or start a new RUN_DIR")
    earlier, changed = _changed(train_config_from_dict(meta["train"]), cfg, RESUMABLE_FIELDS)
    now = to_dict(cfg)
    if changed:
        raise WorldModelError(f"{directory}: was trained with {', '.join(f'{k} {earlier[k]}' for k in changed)}, "
                              f"not {', '.join(f'{k} {now[k]}' for k in changed)}; resume with the same training "
                              "options or start a new RUN_DIR")


def _restore(out_dir: Path, core: nn.Module, model: nn.Module, optimizer: torch.optim.Optimizer,
             ema: EMA | None, cfg: TrainConfig) -> tuple[int, float | None]:
    """Load the run's last checkpoint (configs checked again, now with the data's state size); returns its step
    and the training wall seconds up to it (None when a checkpoint of an older version did not record them)."""
    directory = out_dir / CHECKPOINT_DIR
    meta = read_meta(directory)
    _check_same_configs(directory, meta, core.config, cfg)
    state = read_weights(directory / "train_state.safetensors")
    opt_meta = read_json(directory / "train_state.json")
    try:
        distributed.load_train_state(core, model, optimizer, state, opt_meta)
    except (KeyError, ValueError, TypeError, RuntimeError) as exc:
        raise WorldModelError(f"{directory}: train_state does not fit the model and optimizer ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''}); restore the checkpoint from a copy "
                              "or start a new RUN_DIR") from None
    if ema is not None:
        load_trained_state(ema.model, read_weights(directory / "model.safetensors"), directory)
    return int(meta["step"]), (float(meta["train_s"]) if "train_s" in meta else None)
