"""Checkpoints: safetensors weights plus a JSON that lets a checkpoint rebuild its own model.

A checkpoint is a directory::

    config.json              model config, layout, training config, code version, step, torch/Python versions
    model.safetensors        inference weights (the EMA when training keeps one); for the Wan
                             backbone only the trained part (widened patch embedding + LoRA)
    train_state.safetensors  raw weights and optimizer moments, for --resume
    train_state.json         optimizer hyper-parameters

Nothing is unpickled: tensors come from safetensors, everything else from JSON. A damaged file is a
one-line `WorldModelError` naming it. Saving replaces the directory in one atomic step (Linux
``renameat2(RENAME_EXCHANGE)`` swaps the new directory with the old), so a complete checkpoint exists
at every instant; where the swap is unsupported, two renames leave the old one at ``.NAME.old-PID``
for the instant between them, and `resolve` falls back to it. Temporaries of killed saves are removed
by the next save.
"""

from __future__ import annotations

import ctypes
import errno
import json
import os
import platform
import re
import shutil
import sys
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
    if config.backbone == "unet":
        from worldmodel.unet import VideoUNet

        return VideoUNet(config)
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
    _remove_stale(directory)
    tmp = Path(tempfile.mkdtemp(prefix=f".{directory.name}.{os.getpid()}.", suffix=".tmp", dir=directory.parent))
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
        _swap_in(tmp, directory)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return directory


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where unsupported."""
    renameat2 = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None) if sys.platform == "linux" else None
    if renameat2 is None:
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _swap_in(tmp: Path, directory: Path) -> None:
    """Make the complete directory ``tmp`` become ``directory``; the old one ends at ``tmp`` (removed by the caller)."""
    if not directory.exists():
        os.replace(tmp, directory)
    elif not _exchange(tmp, directory):
        old = directory.with_name(f".{directory.name}.old-{os.getpid()}")
        os.replace(directory, old)
        os.replace(tmp, directory)  # between these two renames only `old` holds a checkpoint
        shutil.rmtree(old, ignore_errors=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _siblings(directory: Path) -> list[tuple[Path, int, bool]]:
    """``(path, pid, is_old_copy)`` of the temporaries (``.NAME.PID.*.tmp``) and old copies (``.NAME.old-PID``)
    that saves of ``directory`` make beside it."""
    pattern = re.compile(rf"\.{re.escape(directory.name)}\.(?:(\d+)\..*\.tmp|old-(\d+))")
    found = []
    for sibling in sorted(directory.parent.glob(f".{directory.name}.*")):
        match = pattern.fullmatch(sibling.name)
        if match:
            found.append((sibling, int(match[1] or match[2]), match[2] is not None))
    return found


def _old_copies(directory: Path) -> list[Path]:
    """Complete old copies a fallback swap holds (or a killed one left) while ``directory`` is missing."""
    if directory.exists():
        return []
    return [p for p, _, old in _siblings(directory) if old and (p / "config.json").is_file()]


def _remove_stale(directory: Path) -> None:
    """Before a save: put back the old copy a killed fallback swap left as the only checkpoint, then remove
    every temporary and old copy whose process is gone."""
    def gone(pid: int) -> bool:
        return pid != os.getpid() and not _pid_alive(pid)

    olds = [p for p in _old_copies(directory) if gone(int(p.name.rsplit("-", 1)[1]))]
    if olds:
        os.replace(olds[-1], directory)
    for sibling, pid, _ in _siblings(directory):
        if gone(pid):
            shutil.rmtree(sibling, ignore_errors=True)


def resolve(path: str | os.PathLike) -> Path:
    """The checkpoint directory for a checkpoint dir, its model.safetensors, or a training run dir."""
    path = Path(path)
    if path.is_file() and path.name == "model.safetensors":
        path = path.parent
    if (path / CHECKPOINT_DIR / "config.json").is_file():
        path = path / CHECKPOINT_DIR
    elif not (path / "config.json").is_file():  # in the instant between a fallback swap's two renames
        path = next((old for saved in (path / CHECKPOINT_DIR, path) for old in _old_copies(saved)), path)
    if not (path / "config.json").is_file() or not (path / "model.safetensors").is_file():
        raise WorldModelError(f"{path}: not a world-model checkpoint (expected config.json and "
                              "model.safetensors, or a run directory made by `h2r train`)")
    return path


def read_meta(path: str | os.PathLike) -> dict[str, Any]:
    """The parsed config.json of a checkpoint, checked to describe a model and its training."""
    file = resolve(path) / "config.json"
    meta = read_json(file)
    if not isinstance(meta, dict) or not isinstance(meta.get("model"), dict) or \
            not isinstance(meta.get("train"), dict) or type(meta.get("step")) is not int or \
            not isinstance(meta.get("layout"), str):
        raise WorldModelError(f"{file}: not a checkpoint config (needs model, train, layout and step); re-save the "
                              "checkpoint with `h2r train` or restore it from a copy")
    try:
        model_config_from_dict(meta["model"])
        train_config_from_dict(meta["train"])
        get_layout(meta.get("layout"))
    except WorldModelError as exc:
        raise WorldModelError(f"{file}: {exc}") from None
    return meta


def read_json(path: Path) -> Any:
    """A JSON file a checkpoint holds, with a one-line error naming it when it is unreadable."""
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise WorldModelError(f"{path}: not readable JSON ({why}); "
                              "re-save the checkpoint with `h2r train` or restore it from a copy") from None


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
