"""A small pixel-space video diffusion transformer with factorised space/time attention.

The noisy video, the static RGB, an all-known inpainting mask and the layout's rendered streams are
concatenated on the channel axis, cut into space-time patches and embedded. Each block applies
spatial attention (within a frame), temporal attention (along time at one patch position) and an
MLP, all modulated by AdaLN-Zero from the noise level plus an optional per-frame state embedding.

The network predicts the clean video as a residual on the static frame (x-prediction, which suits
pixel-space patches wider than the model) and returns the flow velocity ``(z - x0_hat) / s``, with
``s`` floored at ``MIN_SIGMA``. A per-pixel MLP over the full-resolution conditions refines the
patch decoder's output, so sharp rendered edges need not pass through the patch bottleneck.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn
from torch.utils.checkpoint import checkpoint

from worldmodel.config import TinyModelConfig
from worldmodel.layouts import Layout, get_layout

MIN_SIGMA = 0.05  # floor of the noise level when converting a clean-video prediction to a velocity
PIXEL_HIDDEN = 32  # width of the per-pixel refinement MLP


def sincos_1d(positions: torch.Tensor, dim: int) -> torch.Tensor:
    """(N,) positions -> (N, dim) fixed sine/cosine embedding."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / half)
    angles = positions.float()[:, None] * freqs[None]
    return torch.cat([angles.sin(), angles.cos()], dim=1)


def timestep_embedding(sigma: torch.Tensor, dim: int = 256) -> torch.Tensor:
    """(B,) noise levels in [0, 1] -> (B, dim), on the 0..1000 scale used by diffusion models."""
    return sincos_1d(sigma * 1000.0, dim)


class Attention(nn.Module):
    """Multi-head self-attention over the second-to-last axis, with RMS-normalised queries and keys."""

    def __init__(self, dim: int, heads: int):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.q_norm = nn.RMSNorm(dim // heads, eps=1e-6)
        self.k_norm = nn.RMSNorm(dim // heads, eps=1e-6)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        batch, length, dim = x.shape
        qkv = self.qkv(x).view(batch, length, 3, self.heads, dim // self.heads).permute(2, 0, 3, 1, 4)
        q, k, v = rms_norm(qkv[0], self.q_norm), rms_norm(qkv[1], self.k_norm), qkv[2]  # (B, heads, L, hd)
        out = F.scaled_dot_product_attention(q, k, v)
        return self.proj(out.transpose(1, 2).reshape(batch, length, dim))


def rms_norm(x: torch.Tensor, norm: nn.RMSNorm) -> torch.Tensor:
    """``norm(x)`` written out: on CPU about 2x faster than ``torch.rms_norm`` on these strided views."""
    return x * torch.rsqrt(x.pow(2).mean(-1, keepdim=True) + norm.eps) * norm.weight


def pointwise(x: torch.Tensor, conv: nn.Conv3d) -> torch.Tensor:
    """A 1x1x1 ``conv`` on channels-last ``x (..., C)`` as a matrix product (faster on CPU than Conv3d)."""
    return F.linear(x, conv.weight.flatten(1), conv.bias)


def modulate(x: torch.Tensor, shift: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    return x * (1 + scale) + shift


class Block(nn.Module):
    """Spatial attention, temporal attention and MLP, each with AdaLN-Zero modulation per frame."""

    def __init__(self, dim: int, heads: int, mlp_ratio: float):
        super().__init__()
        self.norm = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.spatial = Attention(dim, heads)
        self.temporal = Attention(dim, heads)
        hidden = int(dim * mlp_ratio)
        self.mlp = nn.Sequential(nn.Linear(dim, hidden), nn.GELU(approximate="tanh"), nn.Linear(hidden, dim))
        self.ada = nn.Sequential(nn.SiLU(), nn.Linear(dim, 9 * dim))

    def forward(self, x: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        # x: (B, T, N, D) tokens; c: (B, T, D) per-frame conditioning
        batch, frames, tokens, dim = x.shape
        mods = self.ada(c).unsqueeze(2).chunk(9, dim=-1)  # each (B, T, 1, D)
        h = modulate(self.norm(x), mods[0], mods[1])
        x = x + mods[2] * self.spatial(h.reshape(batch * frames, tokens, dim)).view_as(x)
        h = modulate(self.norm(x), mods[3], mods[4]).transpose(1, 2).reshape(batch * tokens, frames, dim)
        x = x + mods[5] * self.temporal(h).view(batch, tokens, frames, dim).transpose(1, 2)
        return x + mods[8] * self.mlp(modulate(self.norm(x), mods[6], mods[7]))


class PixelSpaceModel(nn.Module):
    """The interface of the pixel-space backbones, shared with the Wan adapter (which encodes to latents)."""

    def encode(self, video: torch.Tensor, streams: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Pixel space: the target is the video itself, the condition is the streams (static first)."""
        return video, streams

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return z

    def drop_conditions(self, cond: torch.Tensor, state: torch.Tensor, keep: torch.Tensor
                        ) -> tuple[torch.Tensor, torch.Tensor]:
        """Zero the rendered streams and the state of samples whose ``keep`` (B,) is False."""
        keep_f = keep.to(cond.dtype)
        cond = torch.cat([cond[:, :3], cond[:, 3:] * keep_f.view(-1, 1, 1, 1, 1)], dim=1)
        return cond, state * keep_f.view(-1, 1, 1).to(state.dtype)


class VideoDiT(PixelSpaceModel):
    """Predicts the flow velocity of a noisy video given its conditioning streams and noise level."""

    def __init__(self, config: TinyModelConfig):
        super().__init__()
        self.config = config
        self.layout: Layout = get_layout(config.layout)
        self.in_channels = 3 + 3 + 1 + 3 * len(self.layout.streams)  # noisy, static, mask, rendered
        self.grad_checkpointing = False
        dim, pt, p = config.dim, config.patch_t, config.patch_hw
        self.patch_embed = nn.Conv3d(self.in_channels, dim, kernel_size=(pt, p, p), stride=(pt, p, p))
        self.time_embed = nn.Sequential(nn.Linear(256, dim), nn.SiLU(), nn.Linear(dim, dim))
        self.state_embed = (nn.Sequential(nn.Linear(pt * config.state_dim, dim), nn.SiLU(), nn.Linear(dim, dim))
                            if self.layout.uses_state else None)
        self.blocks = nn.ModuleList(Block(dim, config.heads, config.mlp_ratio) for _ in range(config.depth))
        self.final_norm = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.final_ada = nn.Sequential(nn.SiLU(), nn.Linear(dim, 2 * dim))
        self.final = nn.Linear(dim, 3 * pt * p * p)
        cond_channels = self.in_channels - 4  # static RGB and the rendered streams
        self.pixel_mlp = nn.Sequential(nn.Conv3d(cond_channels + 3, PIXEL_HIDDEN, 1), nn.GELU(approximate="tanh"),
                                       nn.Conv3d(PIXEL_HIDDEN, 3, 1))
        self._init_weights()

    def _init_weights(self) -> None:
        for module in self.modules():
            if isinstance(module, nn.Linear):
                nn.init.xavier_uniform_(module.weight)
                nn.init.zeros_(module.bias)
        weight = self.patch_embed.weight
        nn.init.xavier_uniform_(weight.view(weight.shape[0], -1))
        nn.init.zeros_(self.patch_embed.bias)
        for module in [*(b.ada[-1] for b in self.blocks), self.final_ada[-1], self.final, self.pixel_mlp[-1]]:
            nn.init.zeros_(module.weight)
            nn.init.zeros_(module.bias)

    # -- network -----------------------------------------------------------------------------------
    def forward(self, z: torch.Tensor, sigma: torch.Tensor, cond: torch.Tensor,
                state: torch.Tensor | None = None) -> torch.Tensor:
        """z (B,3,T,H,W), sigma (B,), cond (B,3+3S,T,H,W), state (B,T,D) -> velocity (B,3,T,H,W)."""
        batch, _, frames, height, width = z.shape
        cfg = self.config
        pt, p = cfg.patch_t, cfg.patch_hw
        mask = torch.ones_like(z[:, :1])  # all-known inpainting mask
        x = self.patch_embed(torch.cat([z, cond[:, :3], mask, cond[:, 3:]], dim=1))  # (B, D, T', h, w)
        t_, h_, w_ = x.shape[2:]
        x = x.flatten(3).permute(0, 2, 3, 1) + self._pos_embed(t_, h_, w_, x.device)  # (B, T', N, D)
        c = self.time_embed(timestep_embedding(sigma.float()).to(x.dtype))[:, None]  # (B, 1, D)
        if self.state_embed is not None:
            c = c + self.state_embed(state.reshape(batch, t_, -1).to(x.dtype))
        c = c.expand(batch, t_, -1)
        for block in self.blocks:
            if self.grad_checkpointing and self.training:
                x = checkpoint(block, x, c, use_reentrant=False)
            else:
                x = block(x, c)
        shift, scale = self.final_ada(c).unsqueeze(2).chunk(2, dim=-1)
        x = self.final(modulate(self.final_norm(x), shift, scale))  # (B, T', N, 3*pt*p*p)
        x = x.view(batch, t_, h_, w_, 3, pt, p, p).permute(0, 4, 1, 5, 2, 6, 3, 7)
        coarse = x.reshape(batch, 3, frames, height, width)
        features = torch.cat([cond, coarse], dim=1).movedim(1, -1)  # (B, T, H, W, C)
        refine = pointwise(self.pixel_mlp[1](pointwise(features, self.pixel_mlp[0])), self.pixel_mlp[2])
        x0_hat = cond[:, :3] + coarse + refine.movedim(-1, 1)
        s = sigma.clamp(min=MIN_SIGMA).view(-1, 1, 1, 1, 1).to(z.dtype)
        return (z - x0_hat) / s

    def _pos_embed(self, frames: int, rows: int, cols: int, device: torch.device) -> torch.Tensor:
        dim = self.config.dim
        quarter = dim // 2
        row = sincos_1d(torch.arange(rows), quarter)[:, None].expand(rows, cols, quarter)
        col = sincos_1d(torch.arange(cols), dim - quarter)[None].expand(rows, cols, dim - quarter)
        spatial = torch.cat([row, col], dim=-1).reshape(rows * cols, dim)
        temporal = sincos_1d(torch.arange(frames), dim)
        return (temporal[:, None] + spatial[None]).to(device)  # (T', N, D)
