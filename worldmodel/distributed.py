"""torchrun support: process-group setup, DDP / FSDP2 wrapping, and gathered training state."""

from __future__ import annotations

import os
from typing import Any

import torch
import torch.distributed as dist
from torch import nn
from torch.distributed.checkpoint.state_dict import (
    StateDictOptions,
    get_optimizer_state_dict,
    set_model_state_dict,
    set_optimizer_state_dict,
)

from worldmodel.checkpoint import trained_names

_FULL = StateDictOptions(full_state_dict=True, cpu_offload=True)


def setup() -> tuple[int, int, torch.device]:
    """(rank, world size, device); joins the process group when launched by torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    cuda = torch.cuda.is_available()
    if world > 1 and not dist.is_initialized():
        if cuda:
            torch.cuda.set_device(local_rank)
        dist.init_process_group("nccl" if cuda else "gloo")
    device = torch.device("cuda", local_rank) if cuda else torch.device("cpu")
    return (dist.get_rank() if world > 1 else 0), world, device


def wrap(core: nn.Module, fsdp: bool, world: int, device: torch.device) -> nn.Module:
    """The module to train: ``core`` itself, DDP around it, or ``core`` sharded in place by FSDP2."""
    if world == 1:
        return core
    if fsdp:
        from torch.distributed.fsdp import fully_shard

        for unit in getattr(core, "shard_units", lambda: list(core.blocks))():
            fully_shard(unit)
        fully_shard(core)
        return core
    return nn.parallel.DistributedDataParallel(core, device_ids=[device.index] if device.type == "cuda" else None)


def mean(value: torch.Tensor) -> float:
    """The mean of a scalar over all ranks."""
    if dist.is_initialized():
        value = value.detach().clone()
        dist.all_reduce(value)
        value /= dist.get_world_size()
    return float(value)


def local_float(value: torch.Tensor) -> float:
    """A Python float of a scalar tensor, gathering it first when FSDP made it a DTensor."""
    return float(value.full_tensor() if hasattr(value, "full_tensor") else value)


def barrier() -> None:
    if dist.is_initialized():
        dist.barrier()


def full_train_state(core: nn.Module, model: nn.Module, optimizer: torch.optim.Optimizer
                     ) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor], dict[str, Any]]:
    """Unsharded stored weights (`worldmodel.checkpoint.trained_names`: frozen ones too, unless the model names
    what it trains), optimizer tensors (``opt/<param>/<key>``) and optimizer metadata.

    Every rank must call it (it gathers); the optimizer part is complete on rank 0 only.
    """
    stored = trained_names(core)
    weights = {}
    for name, param in core.named_parameters():
        if name in stored:
            full = param.full_tensor() if hasattr(param, "full_tensor") else param
            weights[name] = full.detach().cpu().contiguous()
    optim = get_optimizer_state_dict(core, optimizer, options=_FULL)
    tensors = {f"opt/{name}/{key}": torch.as_tensor(value).detach().cpu().contiguous()
               for name, entry in optim.get("state", {}).items() for key, value in entry.items()}
    return weights, tensors, {"param_groups": optim.get("param_groups", [])}


def load_train_state(core: nn.Module, model: nn.Module, optimizer: torch.optim.Optimizer,
                     tensors: dict[str, torch.Tensor], meta: dict[str, Any]) -> None:
    """Inverse of ``full_train_state``: load weights and optimizer state on every rank."""
    weights = {k[len("model/"):]: v for k, v in tensors.items() if k.startswith("model/")}
    set_model_state_dict(core, weights, options=StateDictOptions(full_state_dict=True, strict=False))
    state: dict[str, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        if key.startswith("opt/"):
            name, field = key[len("opt/"):].rsplit("/", 1)
            state.setdefault(name, {})[field] = value
    groups = [{**g, "betas": tuple(g["betas"])} if "betas" in g else g for g in meta["param_groups"]]
    set_optimizer_state_dict(core, optimizer, {"state": state, "param_groups": groups},
                             options=StateDictOptions(full_state_dict=True))
