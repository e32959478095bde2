"""Checkpoints: safetensors weights plus a JSON that lets a checkpoint rebuild its own model.

A checkpoint is a directory::

    config.json              model config, layout, training config, code version, step, torch/Python versions
    model.safetensors        inference weights (the EMA when training keeps one); for the Wan
                             backbone only the trained part (widened patch embedding + LoRA)
    train_state.safetensors  raw weights and optimizer moments, for --resume
    train_state.json         optimizer hyper-parameters

Nothing is unpickled: tensors come from safetensors, everything else from JSON.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from worldmodel.config import (
    ModelConfig,
    TrainConfig,
    model_config_from_dict,
    to_dict,
    train_config_from_dict,
)
from worldmodel.errors import WorldModelError
from worldmodel.layouts import Layout, check_streams, get_layout

CHECKPOINT_DIR = "checkpoint"
FORMAT_VERSION = 1


def build_model(config: ModelConfig) -> nn.Module:
    """A freshly initialised model for ``config`` (the Wan backbone loads its base weights)."""
    if config.backbone == "tiny":
        from worldmodel.model import VideoDiT

        return VideoDiT(config)
    from worldmodel.wan import WanWorldModel

    return WanWorldModel(config)


def trained_names(model: nn.Module) -> set[str]:
    """Names of the parameters a checkpoint stores: all of them, or the ones the model trains
    (``model.trained_parameter_names()``, e.g. the Wan adapter's patch embedding and LoRA)."""
    getter = getattr(model, "trained_parameter_names", None)
    return set(getter()) if getter else {name for name, _ in model.named_parameters()}


def trained_state_dict(model: nn.Module) -> dict[str, torch.Tensor]:
    """The tensors a checkpoint stores for ``model`` (an unsharded module)."""
    names = trained_names(model)
    return {k: v.detach().cpu().contiguous() for k, v in model.named_parameters() if k in names}


def save_checkpoint(directory: str | os.PathLike, model: nn.Module, train_config: TrainConfig, step: int,
                    code_version: str, train_state: dict[str, torch.Tensor] | None = None,
                    optimizer_meta: dict[str, Any] | None = None,
                    weights: dict[str, torch.Tensor] | None = None, train_s: float | None = None) -> Path:
    """Write a checkpoint directory atomically (replacing an existing one) and return its path.

    ``weights`` (already gathered, e.g. from a sharded model) replaces ``trained_state_dict(model)``;
    ``train_s`` is the wall time spent training up to ``step``, over all resumed segments.
    """
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", suffix=".tmp", dir=directory.parent))
    try:
        save_file(trained_state_dict(model) if weights is None else weights, str(tmp / "model.safetensors"))
        meta = {"format": FORMAT_VERSION, "model": to_dict(model.config), "layout": model.config.layout,
                "train": to_dict(train_config), "code_version": code_version, "step": step,
                "versions": {"torch": torch.__version__, "python": platform.python_version()}}
        if train_s is not None:
            meta["train_s"] = round(train_s, 1)
        (tmp / "config.json").write_text(json.dumps(meta, indent=2) + "\n")
        if train_state is not None:
            save_file(train_state, str(tmp / "train_state.safetensors"))
            (tmp / "train_state.json").write_text(json.dumps(optimizer_meta or {}, indent=2) + "\n")
        old = directory.with_name(f".{directory.name}.old-{os.getpid()}")
        if directory.exists():
            os.replace(directory, old)
        os.replace(tmp, directory)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return directory


def resolve(path: str | os.PathLike) -> Path:
    """The checkpoint directory for a checkpoint dir, its model.safetensors, or a training run dir."""
    path = Path(path)
    if path.is_file() and path.name == "model.safetensors":
        path = path.parent
    if (path / CHECKPOINT_DIR / "config.json").is_file():
        path = path / CHECKPOINT_DIR
    if not (path / "config.json").is_file() or not (path / "model.safetensors").is_file():
        raise WorldModelError(f"{path}: not a world-model checkpoint (expected config.json and "
                              "model.safetensors, or a run directory made by `h2r train`)")
    return path


def read_meta(path: str | os.PathLike) -> dict[str, Any]:
    """The parsed config.json of a checkpoint."""
    return json.loads((resolve(path) / "config.json").read_text())


def load_checkpoint(path: str | os.PathLike) -> nn.Module:
    """Rebuild the model a checkpoint describes, load its weights, and return it in eval mode.

    The model carries ``.config`` (its model config, including the layout name) and ``.layout``.
    """
    directory = resolve(path)
    meta = read_meta(directory)
    model = build_model(model_config_from_dict(meta["model"]))
    load_trained_state(model, read_weights(directory / "model.safetensors"), directory)
    model.train_config = train_config_from_dict(meta["train"])
    model.step = int(meta["step"])
    return model.eval()


def read_weights(path: Path) -> dict[str, torch.Tensor]:
    """Tensors of a safetensors file, with a one-line error for anything else."""
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise WorldModelError(f"{path}: not a readable safetensors file ({type(exc).__name__}); "
                              "re-save the checkpoint with `h2r train`") from None


def load_trained_state(model: nn.Module, state: dict[str, torch.Tensor], source: Path) -> None:
    """Load stored weights, with a one-line error when they do not fit the model."""
    missing = sorted(trained_names(model) - set(state))
    unexpected = sorted(set(state) - trained_names(model))
    try:
        if missing or unexpected:
            raise RuntimeError(f"missing {missing[:2]}, unexpected {unexpected[:2]}")
        model.load_state_dict(state, strict=False)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0]
        raise WorldModelError(f"{source}: weights do not fit the model its config.json describes ({first})") from None


def checkpoint_layout(path: str | os.PathLike) -> Layout:
    """The conditioning layout a checkpoint was trained with."""
    return get_layout(read_meta(path)["layout"])


def check_checkpoint_streams(path: str | os.PathLike, available: set[str], source: str) -> None:
    """Error naming the checkpoint's layout and ``source``'s streams when they do not match."""
    check_streams(checkpoint_layout(path), available, source)
