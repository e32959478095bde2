"""Configuration: frozen dataclasses for the models and training, presets, and file configs."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from worldmodel.errors import WorldModelError
from worldmodel.layouts import DEFAULT_LAYOUT, get_layout


@dataclass(frozen=True)
class TinyModelConfig:
    """A small pixel-space video diffusion transformer (factorised space/time attention)."""

    backbone: str = "tiny"
    layout: str = DEFAULT_LAYOUT
    frames: int = 17          # clip length the model is trained on
    height: int = 64          # [px]
    width: int = 112          # [px]
    patch_t: int = 1          # frames per patch
    patch_hw: int = 8         # pixels per patch side
    dim: int = 128
    depth: int = 4            # number of blocks (each: spatial attn, temporal attn, MLP)
    heads: int = 4
    mlp_ratio: float = 4.0
    state_dim: int = 0        # per-frame state size for layouts that use state (set from the data)
    shift: float = 1.0        # noise-level shift at the reference resolution
    shift_ref_hw: tuple[int, int] = (64, 112)

    def __post_init__(self) -> None:
        get_layout(self.layout)
        _at_least(self, 1, "frames", "height", "width", "patch_t", "patch_hw", "dim", "depth", "heads")
        _at_least(self, 0, "state_dim")
        if self.height % self.patch_hw or self.width % self.patch_hw:
            raise WorldModelError(f"height {self.height} and width {self.width} must be multiples of "
                                  f"patch_hw {self.patch_hw}")
        if self.frames % self.patch_t:
            raise WorldModelError(f"frames {self.frames} must be a multiple of patch_t {self.patch_t}")
        if self.dim % self.heads:
            raise WorldModelError(f"dim {self.dim} must be divisible by heads {self.heads}")


@dataclass(frozen=True)
class UNetModelConfig:
    """A small convolutional video U-Net that warps the static frame and places the robot (``worldmodel.unet``)."""

    backbone: str = "unet"
    layout: str = DEFAULT_LAYOUT
    frames: int = 17          # clip length the model is trained on
    height: int = 128         # [px]
    width: int = 224          # [px]
    channels: tuple[int, ...] = (32, 64, 128)  # widths of the levels, from half resolution down
    blocks_per_level: int = 1
    temporal: bool = True     # a temporal convolution in every residual block
    max_flow_px: float = 24.0  # bound of the predicted flow that warps the static frame [px]
    sample_steps: int = 4     # Euler steps `h2r convert` samples with by default
    sample_noise_scale: float = 1.0  # scale of the initial noise `h2r convert` samples from (0: the noise's mean)
    state_dim: int = 0        # per-frame state size for layouts that use state (set from the data)
    shift: float = 1.0        # noise-level shift at the reference resolution
    shift_ref_hw: tuple[int, int] = (64, 112)
    # long videos: each window after the first takes the previous window's last generated frame (outside the
    # rendered robot) as its static context, so moved objects stay moved (`worldmodel.sample`)
    carry_scene: bool = True
    global_light: bool = True  # one colour transform of the rendered robot per clip (`worldmodel.unet`)
    # a gated copy of the static frame moved with the rendered end effector (`worldmodel.unet`); such a model
    # trains on each clip's first window and samples windows that overlap by one frame (`worldmodel.sample`)
    carry_eef: bool = False
    # the carry gate also sees which pixels the end effector touched at the window's start (same depth, nearby)
    carry_contact: bool = False

    def __post_init__(self) -> None:
        get_layout(self.layout)
        _at_least(self, 1, "frames", "height", "width", "blocks_per_level", "sample_steps")
        _at_least(self, 0, "state_dim")
        if not self.channels or min(self.channels) < 4:
            raise WorldModelError(f"channels must be widths of at least 4, got {self.channels}")
        factor = 2 ** len(self.channels)
        if self.height % factor or self.width % factor:
            raise WorldModelError(f"height {self.height} and width {self.width} must be multiples of {factor} "
                                  f"(2 ** number of levels, {len(self.channels)})")
        if not self.max_flow_px > 0:
            raise WorldModelError(f"max_flow_px must be > 0, got {self.max_flow_px}")
        if not 0 <= self.sample_noise_scale <= 1:
            raise WorldModelError(f"sample_noise_scale must be in [0, 1], got {self.sample_noise_scale}")
        if self.carry_eef and "eef_depth" not in get_layout(self.layout).streams:
            raise WorldModelError(f"carry_eef needs the eef_depth stream, which layout {self.layout!r} lacks; "
                                  "use layout mesh_depth or set carry_eef: false")
        if self.carry_contact and not (self.carry_eef and "scene_depth" in get_layout(self.layout).streams):
            raise WorldModelError("carry_contact needs carry_eef: true and the scene_depth stream (layout mesh_depth)")


@dataclass(frozen=True)
class WanModelConfig:
    """Wan2.1-Fun-14B-InP adapted with a widened patch embedding and LoRA (diffusers + peft)."""

    backbone: str = "wan"
    layout: str = DEFAULT_LAYOUT
    frames: int = 81
    height: int = 480
    width: int = 832
    weights: str = ""         # local diffusers-format folder with transformer/ and vae/ subfolders
    lora_rank: int = 64
    lora_alpha: int = 64
    shift: float = 5.0
    shift_ref_hw: tuple[int, int] = (480, 832)
    state_dim: int = 0
    transformer: dict[str, Any] = field(default_factory=dict)  # overrides (tiny random configs in tests)
    vae: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        get_layout(self.layout)
        _at_least(self, 1, "frames", "height", "width", "lora_rank")
        if (self.frames - 1) % 4:
            raise WorldModelError(f"frames {self.frames} must be 4k+1 for the Wan VAE (e.g. 81, 49, 17)")


ModelConfig = TinyModelConfig | UNetModelConfig | WanModelConfig


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation, logging and checkpointing settings."""

    steps: int = 1000
    batch_size: int = 4       # per process and micro-step
    grad_accum: int = 1       # micro-steps per optimizer step
    lr: float = 5e-4
    warmup_steps: int = 100
    min_lr_ratio: float = 0.1  # cosine floor as a fraction of lr
    weight_decay: float = 0.01
    betas: tuple[float, float] = (0.9, 0.95)
    grad_clip: float = 1.0
    ema_decay: float = 0.999
    cond_dropout: float = 0.1  # probability of dropping the rendered streams and state (for guidance)
    moving_weight: float = 1.0  # loss weight of moving-object pixels of the target (metrics.clip_moving_mask); 1: plain MSE
    crop_hw: tuple[int, int] = (0, 0)  # train on (H, W) crops of each clip [px] (fully convolutional models); 0: whole frame
    crop_focus: float = 0.75   # share of crops centred on a robot or moving-object pixel (the rest uniform)
    carry_gate_weight: float = 0.0  # weight of the carry gate's own loss (`VideoUNet.carry_gate_loss`; carry_eef)
    carry_share: float = 0.0  # share of samples given the clip's decided carry (carry_rgb) as static context, as convert does
    logit_mean: float = 0.0   # training noise levels: sigmoid(N(logit_mean, logit_std)), then shifted
    logit_std: float = 1.0
    log_every: int = 10
    eval_every: int = 200
    ckpt_every: int = 200
    sample_every: int = 400
    sample_steps: int = 20
    seed: int = 0
    init_from: str = ""       # a checkpoint whose weights start the model (new parameters keep their initialisation)
    train_only: tuple[str, ...] = ()  # names of the model's parts to train (e.g. carry_head), the rest frozen; (): all
    grad_checkpointing: bool = False
    bf16: bool = True          # autocast on GPU only
    fsdp: bool = False         # FSDP2 sharding under torchrun (big backbone)

    def __post_init__(self) -> None:
        _finite(self)
        _at_least(self, 1, "steps", "batch_size", "grad_accum", "log_every", "eval_every", "ckpt_every",
                  "sample_every", "sample_steps")
        _at_least(self, 0, "warmup_steps", "grad_clip", "weight_decay")
        if not self.lr > 0:
            raise WorldModelError(f"lr must be > 0, got {self.lr}")
        if min(self.crop_hw) < 0 or (0 in self.crop_hw and max(self.crop_hw) > 0):
            raise WorldModelError(f"crop_hw must be two sizes > 0, or (0, 0) for whole frames, got {self.crop_hw}")
        for name in ("ema_decay", "cond_dropout", "min_lr_ratio", "crop_focus", "carry_share"):
            if not 0 <= getattr(self, name) <= 1:
                raise WorldModelError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not self.carry_gate_weight >= 0:
            raise WorldModelError(f"carry_gate_weight must be >= 0, got {self.carry_gate_weight}")
        if not self.moving_weight > 0:
            raise WorldModelError(f"moving_weight must be > 0 (1 weights every pixel alike), got {self.moving_weight}")
        if not self.logit_std >= 0:
            raise WorldModelError(f"logit_std must be >= 0 (0 trains at one noise level), got {self.logit_std}")


def _finite(cfg: Any) -> None:
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        values = value if isinstance(value, tuple) else (value,)
        if any(isinstance(v, float) and not math.isfinite(v) for v in values):
            raise WorldModelError(f"{f.name} must be finite, got {value}")


def _at_least(cfg: Any, low: float, *names: str) -> None:
    for name in names:
        if not getattr(cfg, name) >= low:
            raise WorldModelError(f"{name} must be at least {low}, got {getattr(cfg, name)}")


@dataclass(frozen=True)
class RunConfig:
    model: ModelConfig
    train: TrainConfig


PRESETS: dict[str, RunConfig] = {
    # 1.9M parameters; 1000 steps of batch 4 at 17x64x112 at one torch thread: 1.75-3 s/step on this
    # 2-core CPU depending on its load (benchmarks/worldmodel_speed.py), i.e. 30-60 min plus evaluations.
    "tiny": RunConfig(TinyModelConfig(), TrainConfig()),
    # 1.2M parameters at 17x128x224 (worldmodel.unet): convolutional, trained on the full frame.
    "unet": RunConfig(UNetModelConfig(), TrainConfig(batch_size=2)),
    "wan14b": RunConfig(
        WanModelConfig(),
        TrainConfig(steps=3000, batch_size=1, grad_accum=4, lr=1e-4, warmup_steps=100, ema_decay=0.0,
                    eval_every=500, ckpt_every=500, sample_every=1000, sample_steps=4, grad_checkpointing=True,
                    fsdp=True)),
}


def static_at_window_start(cfg: ModelConfig) -> bool:
    """Whether the model needs its static frame to show the scene at its window's first frame: one that carries
    that frame with the end effector (``carry_eef``) trains on first windows and samples overlapping windows."""
    return bool(getattr(cfg, "carry_eef", False))


def resolution_shift(cfg: ModelConfig, height: int, width: int) -> float:
    """The noise-level shift at ``height`` x ``width``: ``shift`` scaled by sqrt(pixels / reference)."""
    ref_h, ref_w = cfg.shift_ref_hw
    return cfg.shift * math.sqrt(height * width / (ref_h * ref_w))


def model_config_from_dict(data: dict[str, Any]) -> ModelConfig:
    """Rebuild a model config from its ``to_dict`` form."""
    kind = data.get("backbone", "tiny")
    classes = {"tiny": TinyModelConfig, "unet": UNetModelConfig, "wan": WanModelConfig}
    if kind not in classes:
        raise WorldModelError(f"unknown backbone {kind!r}; choose one of {', '.join(classes)}")
    return _build(classes[kind], data)


def train_config_from_dict(data: dict[str, Any]) -> TrainConfig:
    return _build(TrainConfig, data)


def to_dict(cfg: Any) -> dict[str, Any]:
    """A JSON-ready dict of a config dataclass."""
    return dataclasses.asdict(cfg)


def replace(cfg: Any, **changes: Any) -> Any:
    """``dataclasses.replace`` that ignores ``None`` values (unset command-line options)."""
    return dataclasses.replace(cfg, **{k: v for k, v in changes.items() if v is not None})


def load_run_config(name_or_path: str) -> RunConfig:
    """A preset by name, or a YAML/JSON file ``{preset: NAME, model: {...}, train: {...}}``."""
    if name_or_path in PRESETS:
        return PRESETS[name_or_path]
    path = Path(name_or_path)
    if not path.is_file():
        raise WorldModelError(f"config {name_or_path!r} is neither a preset ({', '.join(PRESETS)}) "
                              "nor an existing .yaml/.json file")
    data = _read_mapping(path)
    preset = data.get("preset", "tiny")
    base = PRESETS.get(preset) if isinstance(preset, str) else None
    if base is None:
        raise WorldModelError(f"{path}: unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    sections = {key: data.get(key) or {} for key in ("model", "train")}
    for key, section in sections.items():
        if not isinstance(section, dict):
            raise WorldModelError(f"{path}: {key} must be a mapping of field: value, got {type(section).__name__}")
    try:
        model = model_config_from_dict({**to_dict(base.model), **sections["model"]})
        train = train_config_from_dict({**to_dict(base.train), **sections["train"]})
    except WorldModelError as exc:
        raise WorldModelError(f"{path}: {exc}") from None
    return RunConfig(model, train)


def _read_mapping(path: Path) -> dict[str, Any]:
    suffix = path.suffix.lower()
    if suffix not in (".yaml", ".yml", ".json"):
        raise WorldModelError(f"{path}: config files must end in .yaml, .yml or .json")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise WorldModelError(f"{path}: not a readable text file ({_first_line(exc)})") from None
    if suffix == ".json":
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise WorldModelError(f"{path}: not valid JSON ({_first_line(exc)})") from None
    else:
        import yaml  # only for YAML files

        try:
            data = yaml.safe_load(text)  # refuses !!python tags (ConstructorError)
        except yaml.YAMLError as exc:
            raise WorldModelError(f"{path}: not valid YAML, or a tag safe_load refuses ({_first_line(exc)}); "
                                  "write plain mappings, lists, numbers and strings") from None
    if not isinstance(data, dict):
        raise WorldModelError(f"{path}: expected a mapping with keys preset, model, train")
    unknown = set(data) - {"preset", "model", "train"}
    if unknown:
        raise WorldModelError(f"{path}: unknown keys {', '.join(sorted(unknown))}; use preset, model, train")
    return data


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return " ".join(line.strip() for line in lines[:2]) if lines else type(exc).__name__


def _build(cls: type, data: dict[str, Any]) -> Any:
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(names)
    if unknown:
        raise WorldModelError(f"unknown {cls.__name__} fields {', '.join(sorted(unknown))}; "
                              f"valid: {', '.join(names)}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    for name, value in values.items():
        _check_type(cls.__name__, name, value, _default(names[name]))
    return cls(**values)


def _default(f: dataclasses.Field) -> Any:
    return f.default_factory() if f.default is dataclasses.MISSING else f.default  # type: ignore[misc]


def _check_type(owner: str, name: str, value: Any, default: Any) -> None:
    """A field's value must have its default's type (ints may stand for floats; numbers finite; an empty tuple
    stands for a tuple of names)."""
    def number(v: Any, integer: bool) -> bool:
        kinds = (int,) if integer else (int, float)
        return isinstance(v, kinds) and not isinstance(v, bool) and math.isfinite(v)

    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, (int, float)):
        ok = number(value, isinstance(default, int))
    elif default == ():  # a list of names
        ok = isinstance(value, tuple) and all(isinstance(v, str) for v in value)
    elif isinstance(default, tuple):
        ok = isinstance(value, tuple) and len(value) == len(default) and all(
            number(v, isinstance(d, int)) for v, d in zip(value, default))
    else:
        ok = isinstance(value, type(default))
    if not ok:
        raise WorldModelError(f"{owner}.{name} must be like {default!r} ({type(default).__name__}), got {value!r}")
