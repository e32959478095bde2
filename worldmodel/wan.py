"""Wan2.1-Fun-14B-InP as the world-model backbone (diffusers ``WanTransformer3DModel`` + peft LoRA).

The InP transformer reads 36 latent channels: noisy video (16), inpainting mask (4) and the
VAE-encoded static video (16). The adapter widens its patch embedding to 36 + 16 S channels for the
layout's S rendered streams (old weights copied, new ones zero, so it starts as the base model),
adds LoRA (rank 64, alpha 64) to the attention and FFN projections, and trains those two parts only.
Sampling uses the LightX2V 4-step distilled schedule (shift 5, guidance 1).

diffusers and peft are imported on first use (``pip install h2r[wan]``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from worldmodel.config import WanModelConfig
from worldmodel.errors import WorldModelError
from worldmodel.flow import shift_sigma
from worldmodel.layouts import Layout, get_layout

BASE_IN_CHANNELS = 36
LATENT_CHANNELS = 16
MASK_CHANNELS = 4
LORA_TARGETS = ("to_q", "to_k", "to_v", "to_out.0", "ffn.net.0.proj", "ffn.net.2")
# Wan-I2V-14B (the architecture of Wan2.1-Fun-14B-InP) in diffusers' naming.
WAN_I2V_14B = {"patch_size": (1, 2, 2), "num_attention_heads": 40, "attention_head_dim": 128,
               "in_channels": 36, "out_channels": 16, "text_dim": 4096, "freq_dim": 256, "ffn_dim": 13824,
               "num_layers": 40, "cross_attn_norm": True, "qk_norm": "rms_norm_across_heads", "eps": 1e-6,
               "image_dim": 1280, "added_kv_proj_dim": 5120, "rope_max_seq_len": 1024}
DISTILLED_STEP_LIST = (1000, 750, 500, 250)  # LightX2V denoising_step_list
DISTILLED_SHIFT = 5.0


def distilled_sigmas() -> list[float]:
    """The 4-step schedule [1.0, 0.9375, 0.8333, 0.625]: the step list on the shift-5 flow schedule."""
    raw = torch.tensor([s / 1000 for s in DISTILLED_STEP_LIST], dtype=torch.float64)
    return shift_sigma(raw, DISTILLED_SHIFT).tolist()


def _diffusers() -> Any:
    try:
        import diffusers
        import peft  # noqa: F401
    except ImportError:
        raise WorldModelError("the Wan backbone needs diffusers and peft; install them with "
                              "`pip install 'h2r[wan]'`") from None
    return diffusers


def widen_patch_embedding(transformer: nn.Module, extra_channels: int) -> None:
    """Give ``transformer.patch_embedding`` ``extra_channels`` more inputs: old weights copied, new zero."""
    old = transformer.patch_embedding
    new = nn.Conv3d(old.in_channels + extra_channels, old.out_channels, kernel_size=old.kernel_size,
                    stride=old.stride, device=old.weight.device, dtype=old.weight.dtype)
    with torch.no_grad():
        new.weight.zero_()
        new.weight[:, :old.in_channels] = old.weight
        new.bias.copy_(old.bias)
    transformer.patch_embedding = new
    transformer.register_to_config(in_channels=new.in_channels)


def add_lora(transformer: nn.Module, rank: int, alpha: int) -> None:
    """Attach a trainable LoRA to the attention and FFN projections; freeze everything else but the
    patch embedding."""
    from peft import LoraConfig

    transformer.requires_grad_(False)
    transformer.add_adapter(LoraConfig(r=rank, lora_alpha=alpha, init_lora_weights=True,
                                       target_modules=list(LORA_TARGETS)))
    for name, param in transformer.named_parameters():
        trained = "lora_" in name or name.startswith("patch_embedding.")
        param.requires_grad_(trained)
        if trained:
            param.data = param.data.float()  # trained in float32 even when the base is bf16


class WanWorldModel(nn.Module):
    """The Wan adapter with the same interface as ``VideoDiT`` (encode / forward / decode)."""

    def __init__(self, config: WanModelConfig):
        super().__init__()
        self.config = config
        self.layout: Layout = get_layout(config.layout)
        if self.layout.uses_state:
            raise WorldModelError("the Wan backbone supports layouts mesh and mesh_depth, not 'state'; "
                                  "train the state baseline with --config tiny")
        diffusers = _diffusers()
        self.transformer, self.vae = _load_base(diffusers, config)
        self.vae.requires_grad_(False)
        widen_patch_embedding(self.transformer, LATENT_CHANNELS * len(self.layout.streams))
        add_lora(self.transformer, config.lora_rank, config.lora_alpha)
        text_dim = self.transformer.config.text_dim
        image_dim = self.transformer.config.image_dim
        # Scene text and CLIP image features are not modelled: fixed zero embeddings stand in for them
        # (Wan2.1-Fun trains with CLIP dropout, so zero image context is within its training distribution).
        self.register_buffer("text_embeds", torch.zeros(1, 1, text_dim), persistent=False)
        self.register_buffer("image_embeds", torch.zeros(1, 1, image_dim) if image_dim else None, persistent=False)
        self.schedule_sigmas = distilled_sigmas()

    @property
    def grad_checkpointing(self) -> bool:
        return bool(self.transformer.gradient_checkpointing)

    @grad_checkpointing.setter
    def grad_checkpointing(self, enabled: bool) -> None:
        if enabled:
            self.transformer.enable_gradient_checkpointing()

    def shard_units(self) -> list[nn.Module]:
        """The modules FSDP2 shards one by one (the transformer blocks)."""
        return list(self.transformer.blocks)

    # -- latents ------------------------------------------------------------------------------------
    def _latents(self, pixels: torch.Tensor) -> torch.Tensor:
        """(B, 3, T, H, W) in [-1, 1] -> normalised latents (B, 16, (T-1)/4+1, H/8, W/8)."""
        dist = self.vae.encode(pixels.to(self.vae.dtype)).latent_dist
        mean, inv_std = self._latent_stats(pixels)
        return (dist.mode() - mean) * inv_std

    def _latent_stats(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        cfg = self.vae.config
        mean = torch.tensor(cfg.latents_mean, device=like.device).view(1, -1, 1, 1, 1)
        inv_std = 1.0 / torch.tensor(cfg.latents_std, device=like.device).view(1, -1, 1, 1, 1)
        return mean, inv_std

    @torch.no_grad()
    def encode(self, video: torch.Tensor, streams: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Target latents and the condition: all-known mask (4), static latents (16), rendered (16 each)."""
        z0 = self._latents(video)
        parts = [self._latents(streams[:, 3 * i:3 * i + 3]) for i in range(streams.shape[1] // 3)]
        mask = torch.ones_like(z0[:, :MASK_CHANNELS])
        return z0, torch.cat([mask, *parts], dim=1)

    @torch.no_grad()
    def decode(self, z: torch.Tensor) -> torch.Tensor:
        mean, inv_std = self._latent_stats(z)
        return self.vae.decode((z / inv_std + mean).to(self.vae.dtype)).sample.float().clamp(-1, 1)

    def drop_conditions(self, cond: torch.Tensor, state: torch.Tensor, keep: torch.Tensor
                        ) -> tuple[torch.Tensor, torch.Tensor]:
        """Zero the rendered-stream latents of samples whose ``keep`` (B,) is False."""
        known = MASK_CHANNELS + LATENT_CHANNELS
        keep_f = keep.to(cond.dtype).view(-1, 1, 1, 1, 1)
        return torch.cat([cond[:, :known], cond[:, known:] * keep_f], dim=1), state

    def forward(self, z: torch.Tensor, sigma: torch.Tensor, cond: torch.Tensor,
                state: torch.Tensor | None = None) -> torch.Tensor:
        """z (B,16,F,h,w), sigma (B,) in [0, 1], cond (B,20+16S,F,h,w) -> velocity (B,16,F,h,w)."""
        batch = z.shape[0]
        image = None if self.image_embeds is None else self.image_embeds.expand(batch, -1, -1)
        with torch.autocast("cuda", torch.bfloat16, enabled=z.is_cuda):  # bf16 base weights on GPU
            out = self.transformer(torch.cat([z, cond], dim=1), timestep=sigma * 1000.0,
                                   encoder_hidden_states=self.text_embeds.expand(batch, -1, -1),
                                   encoder_hidden_states_image=image, return_dict=False)[0]
        return out.float()

    def trained_parameter_names(self) -> list[str]:
        """What a checkpoint stores: the widened patch embedding and the LoRA weights."""
        return [name for name, p in self.named_parameters() if "lora_" in name or ".patch_embedding." in name]


def _load_base(diffusers: Any, config: WanModelConfig) -> tuple[nn.Module, nn.Module]:
    """The base transformer and VAE: from a local diffusers folder, or random (fixed seed) from overrides."""
    if config.weights:
        root = Path(config.weights)
        if not (root / "transformer").is_dir() or not (root / "vae").is_dir():
            raise WorldModelError(f"{root}: expected a local diffusers-format Wan2.1-Fun-14B-InP folder with "
                                  "transformer/ and vae/ subfolders (nothing is downloaded)")
        dtype = torch.bfloat16 if torch.cuda.is_available() else torch.float32
        transformer = diffusers.WanTransformer3DModel.from_pretrained(root, subfolder="transformer", torch_dtype=dtype,
                                                                      local_files_only=True, use_safetensors=True)
        vae = diffusers.AutoencoderKLWan.from_pretrained(root, subfolder="vae", torch_dtype=torch.float32,
                                                         local_files_only=True, use_safetensors=True)
    elif config.transformer:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(0)
            transformer = diffusers.WanTransformer3DModel(**{**WAN_I2V_14B, **config.transformer})
            vae = diffusers.AutoencoderKLWan(**config.vae)
    else:
        raise WorldModelError("the wan14b config needs model.weights: a local Wan2.1-Fun-14B-InP folder in "
                              "diffusers format (transformer/, vae/); set it in a config file")
    if transformer.config.in_channels != BASE_IN_CHANNELS:
        raise WorldModelError(f"the base transformer reads {transformer.config.in_channels} channels, not "
                              f"{BASE_IN_CHANNELS}; use an InP (image-to-video) Wan model")
    return transformer, vae
