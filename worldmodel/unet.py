"""A small convolutional video U-Net whose output warps the static frame, places the robot and paints the rest.

A strided stem halves the resolution; each level then applies residual blocks of a 3x3 convolution per frame
and a kernel-3 convolution along time (factorised space-time, as in VDM), modulated (FiLM) by the noise level
and an optional per-frame state.
The noisy video, scaled by a gate learned from the noise level (nearly closed at first: at high noise levels
it holds no information, and copying it paints the noise into the sample), and the conditioning streams
(static RGB first, then the layout's rendered streams) enter on the channel axis, and enter again at full
resolution in the head, so a rendered robot and the target share pixels, and neither sharp rendered edges nor
the sharp content of a nearly clean input (low noise levels) need pass through the downsampled path.

The network does not paint the clean video directly. Its head gives, per pixel, a backward flow
(in pixels, bounded by ``max_flow_px``) that warps the static frame, a robot opacity that blends in the
rendered robot relit by a per-pixel colour gain and offset (the render's flat shading is not the scene's
lighting), and a "new content" opacity with colour for what neither explains (disoccluded table, shadows):
``x0 = a_r relit(robot) + (1 - a_r) ((1 - a_n) warp(static, flow) + a_n rgb)``. With ``global_light`` the
rendered robot's colours first pass through a 3x4 colour transform per clip, read from the pooled bottleneck
features (the scene's lighting, seen in the static frame, is one thing for the whole clip). A rigidly moved
object or a relit robot is then a few numbers per pixel, and the background is copied exactly. Like the DiT it returns
the flow velocity ``(z - x0_hat) / s`` (x-prediction), with ``s`` floored at ``MIN_SIGMA``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from worldmodel.config import UNetModelConfig, resolution_shift
from worldmodel.flow import sampling_sigmas
from worldmodel.layouts import Layout, get_layout
from worldmodel.model import MIN_SIGMA, PixelSpaceModel, timestep_embedding

EMBED_DIM = 128
Z_GATE_LOGIT = -3.0  # initial gate of the noisy input: sigmoid(-3) ~ 0.05 at every noise level
CARRY_LOGIT = -4.0  # initial gate of the carried static frame: sigmoid(-4) ~ 0.018 everywhere
CARRY_HIDDEN = 16
CARRY_MARGIN = 0.1  # [-1, 1] units: candidates nearer than this to each other say nothing about the carry gate
ROBOT_LOGIT = 4.0  # initial robot opacity: sigmoid(+4) on rendered robot pixels, sigmoid(-4) elsewhere
# flow (x, y), robot opacity, new-content opacity, new-content colour, robot colour gain, robot colour offset
HEAD_CHANNELS = 2 + 1 + 1 + 3 + 3 + 3
ROBOT_GAIN, ROBOT_OFFSET = slice(7, 10), slice(10, 13)  # the head's robot colour gain and offset channels
EEF_DRAWN = -1 + 1 / 255  # end-effector depth codes >= 1 (in [-1, 1] units) are drawn pixels, code 0 is none


def _groups(channels: int) -> int:
    return min(8, channels // 4) or 1


class ResBlock(nn.Module):
    """Two per-frame 3x3 convolutions with FiLM from the embedding, then a temporal convolution; residual."""

    def __init__(self, c_in: int, c_out: int, temporal: bool):
        super().__init__()
        self.norm1 = nn.GroupNorm(_groups(c_in), c_in)
        self.conv1 = nn.Conv2d(c_in, c_out, 3, padding=1)
        self.film = nn.Linear(EMBED_DIM, 2 * c_out)
        self.norm2 = nn.GroupNorm(_groups(c_out), c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1)
        self.skip = nn.Conv2d(c_in, c_out, 1) if c_in != c_out else nn.Identity()
        self.temporal = nn.Conv1d(c_out, c_out, 3, padding=1) if temporal else None
        for layer in [self.conv2, self.film] + ([self.temporal] if temporal else []):
            nn.init.zeros_(layer.weight)
            nn.init.zeros_(layer.bias)

    def forward(self, x: torch.Tensor, emb: torch.Tensor, frames: int) -> torch.Tensor:
        # x: (B*T, C, H, W); emb: (B*T, E)
        scale, shift = self.film(emb)[:, :, None, None].chunk(2, dim=1)
        h = self.conv1(F.silu(self.norm1(x)))
        h = self.conv2(F.silu(self.norm2(h) * (1 + scale) + shift))
        x = self.skip(x) + h
        if self.temporal is None or frames == 1:
            return x
        bt, c, height, width = x.shape
        seq = x.view(bt // frames, frames, c, height * width).permute(0, 3, 2, 1).reshape(-1, c, frames)
        out = self.temporal(F.silu(seq)).view(bt // frames, height * width, c, frames).permute(0, 3, 2, 1)
        return x + out.reshape(bt, c, height, width)


class VideoUNet(PixelSpaceModel):
    """Predicts the flow velocity of a noisy video from its conditioning streams and noise level."""

    def __init__(self, config: UNetModelConfig):
        super().__init__()
        self.config = config
        self.layout: Layout = get_layout(config.layout)
        self.grad_checkpointing = False
        # the default sampling schedule (`worldmodel.sample` uses it when no step count is asked for)
        self.schedule_sigmas = sampling_sigmas(config.sample_steps,
                                               resolution_shift(config, config.height, config.width))[:-1].tolist()
        cond_channels = 3 + 3 * len(self.layout.streams)
        self.draws_robot = bool(self.layout.streams) and self.layout.streams[0] == "robot_rgb"
        widths = config.channels
        self.time_embed = nn.Sequential(nn.Linear(256, EMBED_DIM), nn.SiLU(), nn.Linear(EMBED_DIM, EMBED_DIM))
        self.z_gate = nn.Linear(EMBED_DIM, 1)  # noise level -> how much of the noisy input the network sees
        nn.init.zeros_(self.z_gate.weight)
        nn.init.constant_(self.z_gate.bias, Z_GATE_LOGIT)
        self.state_embed = (nn.Sequential(nn.Linear(config.state_dim, EMBED_DIM), nn.SiLU(),
                                          nn.Linear(EMBED_DIM, EMBED_DIM)) if self.layout.uses_state else None)
        self.stem = nn.Conv2d(3 + cond_channels, widths[0], 4, stride=2, padding=1)  # to half resolution
        self.down = nn.ModuleList()
        self.downsample = nn.ModuleList()
        for level, width in enumerate(widths):
            c_in = widths[max(level - 1, 0)]
            self.down.append(nn.ModuleList(ResBlock(c_in if b == 0 else width, width, config.temporal)
                                           for b in range(config.blocks_per_level)))
            if level + 1 < len(widths):
                self.downsample.append(nn.Conv2d(width, width, 3, stride=2, padding=1))
        self.middle = ResBlock(widths[-1], widths[-1], config.temporal)
        # pooled bottleneck -> a colour transform of the rendered robot per clip (3x3 matrix + offset, [0, 1] units)
        self.global_light = nn.Linear(widths[-1], 12) if config.global_light and self.draws_robot else None
        if self.global_light is not None:
            nn.init.zeros_(self.global_light.weight)
            nn.init.zeros_(self.global_light.bias)  # identity at first
        self.up = nn.ModuleList()
        for level in reversed(range(len(widths) - 1)):
            self.up.append(ResBlock(widths[level + 1] + widths[level], widths[level], config.temporal))
        self.carry_eef = (3 + 3 * self.layout.streams.index("eef_depth")) if config.carry_eef else None
        self.carry_contact = (3 + 3 * self.layout.streams.index("scene_depth")) if config.carry_contact else None
        self.carry_parts: tuple[torch.Tensor, ...] | None = None  # of the last training pass, for carry_gate_loss
        # features, carried and static frames, end-effector depth (and the carried contact) -> the carried frame's gate
        gate_in = widths[0] + 9 + (1 if config.carry_contact else 0)
        self.carry_head = nn.Sequential(nn.Conv2d(gate_in, CARRY_HIDDEN, 3, padding=1), nn.SiLU(),
                                        nn.Conv2d(CARRY_HIDDEN, 1, 3, padding=1)) if config.carry_eef else None
        if self.carry_head is not None:
            nn.init.zeros_(self.carry_head[2].weight)
            nn.init.constant_(self.carry_head[2].bias, CARRY_LOGIT)
        self.head_norm = nn.GroupNorm(_groups(widths[0]), widths[0])
        self.head = nn.Conv2d(widths[0] + 3 + cond_channels, HEAD_CHANNELS, 3, padding=1)
        nn.init.zeros_(self.head.weight)
        with torch.no_grad():  # start as "the static frame, with the robot where it is rendered"
            self.head.bias.copy_(torch.tensor([0.0, 0.0, -ROBOT_LOGIT, -4.0] + [0.0] * 9))

    # -- network -------------------------------------------------------------------------------------
    def forward(self, z: torch.Tensor, sigma: torch.Tensor, cond: torch.Tensor,
                state: torch.Tensor | None = None) -> torch.Tensor:
        """z (B,3,T,H,W), sigma (B,), cond (B,3+3S,T,H,W), state (B,T,D) -> velocity (B,3,T,H,W)."""
        x0_hat = self.predict_clean(z, sigma, cond, state)
        s = sigma.clamp(min=MIN_SIGMA).view(-1, 1, 1, 1, 1).to(z.dtype)
        return (z - x0_hat) / s

    def predict_clean(self, z: torch.Tensor, sigma: torch.Tensor, cond: torch.Tensor,
                      state: torch.Tensor | None = None) -> torch.Tensor:
        """The clean video estimate (B, 3, T, H, W) in [-1, 1] units, composed as the module docstring says."""
        batch, _, frames, height, width = z.shape
        emb = self.time_embed(timestep_embedding(sigma.float()).to(z.dtype))[:, None]  # (B, 1, E)
        gate = torch.sigmoid(self.z_gate(emb[:, 0])).repeat_interleave(frames, dim=0)[:, :, None, None]  # (B*T,1,1,1)
        if self.state_embed is not None:
            emb = emb + self.state_embed(state.to(z.dtype))
        emb = emb.expand(batch, frames, EMBED_DIM).reshape(batch * frames, EMBED_DIM)
        cond_f = cond.transpose(1, 2).reshape(batch * frames, -1, height, width)  # (B*T, C, H, W)
        z_f = z.transpose(1, 2).reshape(batch * frames, 3, height, width) * gate
        x = self.stem(torch.cat([z_f, cond_f], dim=1))
        skips = []
        for level, blocks in enumerate(self.down):
            for block in blocks:
                x = self._run(block, x, emb, frames)
            if level < len(self.downsample):
                skips.append(x)
                x = self.downsample[level](x)
        x = self._run(self.middle, x, emb, frames)
        light = None if self.global_light is None else self.global_light(
            x.mean(dim=(2, 3)).view(batch, frames, -1).mean(dim=1)).repeat_interleave(frames, dim=0)  # (B*T, 12)
        for block in self.up:
            skip = skips.pop()
            x = F.interpolate(x, size=skip.shape[-2:], mode="nearest")
            x = self._run(block, torch.cat([x, skip], dim=1), emb, frames)
        x = F.interpolate(F.silu(self.head_norm(x)), size=(height, width), mode="bilinear", align_corners=False)
        out = self.head(torch.cat([x, z_f, cond_f], dim=1))  # (B*T, HEAD_CHANNELS, H, W)
        static = cond_f[:, :3]
        flow_px = self.config.max_flow_px * torch.tanh(out[:, :2])
        warped = warp(static, flow_px)
        if self.carry_eef is not None:
            eef = cond_f[:, self.carry_eef:self.carry_eef + 3]
            # what the end effector carries left the window's first frame (for a moving camera too)
            first = cond[:, :3, 0].repeat_interleave(frames, dim=0)  # (B*T, 3, H, W)
            flow = eef_carry_flow(eef, frames)
            carried = warp(first, flow)
            gate_in = [x, carried, static, eef]
            if self.carry_contact is not None:  # once per window, from its first frame
                touched = eef_contact(cond[:, self.carry_eef:self.carry_eef + 1, 0],
                                      cond[:, self.carry_contact:self.carry_contact + 1, 0])
                gate_in.append(warp(touched.repeat_interleave(frames, dim=0), flow))
            logit = self.carry_head(torch.cat(gate_in, dim=1))
            self.carry_parts = (logit, carried, warped, cond_f[:, 3:6]) if self.training else None
            gate = torch.sigmoid(logit)
            warped = (1 - gate) * warped + gate * carried
        a_new, rgb_new = torch.sigmoid(out[:, 3:4]), torch.tanh(out[:, 4:7])
        x0 = (1 - a_new) * warped + a_new * rgb_new
        if self.draws_robot:
            robot = cond_f[:, 3:6]
            a_robot = robot_opacity(out, robot_drawn(robot))
            lit = robot if light is None else colour_transform(robot, light)
            x0 = a_robot * relight(lit, out[:, ROBOT_GAIN], out[:, ROBOT_OFFSET]) + (1 - a_robot) * x0
        return x0.view(batch, frames, 3, height, width).transpose(1, 2)

    def carry_gate_loss(self, video: torch.Tensor) -> torch.Tensor:
        """Cross-entropy of the last training pass's carry gate against which of its two candidates, the carried
        and the flow-warped static frame, is nearer the clean ``video`` (B, 3, T, H, W), on the pixels where they
        differ by more than ``CARRY_MARGIN`` and no robot is rendered: the gate learns where things are carried
        from every such pixel, not only through the blend's small gradient."""
        logit, carried, warped, robot = self.carry_parts
        self.carry_parts = None
        target = video.transpose(1, 2).reshape(carried.shape)
        to_carried = (carried - target).abs().mean(dim=1, keepdim=True)
        to_warped = (warped.detach() - target).abs().mean(dim=1, keepdim=True)
        decisive = ((to_carried - to_warped).abs() > CARRY_MARGIN) & (robot.amax(dim=1, keepdim=True) <= -0.99)
        weight = decisive.to(logit.dtype)
        bce = F.binary_cross_entropy_with_logits(logit, (to_carried < to_warped).to(logit.dtype), weight=weight,
                                                 reduction="sum")
        return bce / weight.sum().clamp(min=1.0)

    def _run(self, block: ResBlock, x: torch.Tensor, emb: torch.Tensor, frames: int) -> torch.Tensor:
        if self.grad_checkpointing and self.training:
            return torch.utils.checkpoint.checkpoint(block, x, emb, frames, use_reentrant=False)
        return block(x, emb, frames)


def eef_carry_flow(eef_depth: torch.Tensor, frames: int) -> torch.Tensor:
    """The backward flow (B*T, 2, H, W) in pixels, x first, that moves a window's first frame with the end
    effector: per frame, its first frame's centroid of drawn end-effector depth (``eef_depth`` (B*T, 3, H, W) in
    [-1, 1] units, black where none) minus this frame's; zero where either frame draws none."""
    bt, _, height, width = eef_depth.shape
    drawn = (eef_depth[:, :1] > EEF_DRAWN).to(eef_depth.dtype)  # (B*T, 1, H, W)
    ys, xs = torch.meshgrid(torch.arange(height, dtype=drawn.dtype, device=drawn.device),
                            torch.arange(width, dtype=drawn.dtype, device=drawn.device), indexing="ij")
    count = drawn.sum(dim=(1, 2, 3))  # (B*T,)
    centre = torch.stack([(drawn[:, 0] * xs).sum(dim=(1, 2)), (drawn[:, 0] * ys).sum(dim=(1, 2))], dim=1)
    centre = (centre / count.clamp(min=1)[:, None]).view(bt // frames, frames, 2)
    seen = (count > 0).view(bt // frames, frames)
    flow = (centre[:, :1] - centre) * (seen & seen[:, :1])[..., None].to(centre.dtype)  # (B, T, 2)
    return flow.reshape(bt, 2, 1, 1).expand(bt, 2, height, width)


CONTACT_RADIUS_PX = 3
CONTACT_TOLERANCE = 0.035  # [-1, 1] depth-code units: about 4 cm (`render.depth`: 2.4 m over 254 codes)


def eef_contact(eef_depth: torch.Tensor, scene_depth: torch.Tensor) -> torch.Tensor:
    """(N, 1, H, W) 1 where the scene touches the end effector: an end-effector pixel within ``CONTACT_RADIUS_PX``
    has a depth within ``CONTACT_TOLERANCE`` of the scene's (both (N, 1, H, W) depth codes in [-1, 1] units, larger
    nearer, code 0 none); else 0."""
    drawn = eef_depth > EEF_DRAWN
    size = 2 * CONTACT_RADIUS_PX + 1
    nearest = F.max_pool2d(torch.where(drawn, eef_depth, torch.full_like(eef_depth, -2.0)), size, 1,
                           CONTACT_RADIUS_PX)
    farthest = -F.max_pool2d(torch.where(drawn, -eef_depth, torch.full_like(eef_depth, -2.0)), size, 1,
                             CONTACT_RADIUS_PX)
    near_any = nearest > EEF_DRAWN
    between = (scene_depth >= farthest - CONTACT_TOLERANCE) & (scene_depth <= nearest + CONTACT_TOLERANCE)
    return (near_any & between & (scene_depth > EEF_DRAWN)).to(eef_depth.dtype)


def colour_transform(rgb: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
    """``rgb`` (N, 3, H, W) in [-1, 1] units through ``c' = (I + M) c + b`` on [0, 1] intensities, where
    ``params`` (N, 12) holds M row by row, then b."""
    matrix = torch.eye(3, dtype=rgb.dtype, device=rgb.device) + params[:, :9].view(-1, 3, 3)
    unit = (rgb + 1) / 2
    out = torch.einsum("nij,njhw->nihw", matrix, unit) + params[:, 9:, None, None]
    return out * 2 - 1


def robot_drawn(robot: torch.Tensor) -> torch.Tensor:
    """(N, 1, H, W) 1 where the rendered robot ``robot`` (N, 3, H, W) in [-1, 1] units is drawn (not black), else 0."""
    return (robot.amax(dim=1, keepdim=True) > -0.99).to(robot.dtype)


def robot_opacity(out: torch.Tensor, drawn: torch.Tensor) -> torch.Tensor:
    """(N, 1, H, W) the robot's opacity from the head's output ``out`` (N, HEAD_CHANNELS, H, W), leaning to the
    render where it is ``drawn`` (`robot_drawn`)."""
    return torch.sigmoid(out[:, 2:3] + 2 * ROBOT_LOGIT * drawn)


def relight_params(gain_logit: torch.Tensor, offset_logit: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """`relight`'s intensity gain ``2 sigmoid(gain_logit)`` (0..2, 1 at 0) and offset ``tanh(offset_logit)`` (half the
    range either way, 0 at 0)."""
    return torch.sigmoid(gain_logit) * 2, torch.tanh(offset_logit)


def relight(rgb: torch.Tensor, gain_logit: torch.Tensor, offset_logit: torch.Tensor) -> torch.Tensor:
    """``rgb`` ([-1, 1] units) with its [0, 1] intensity scaled and shifted by `relight_params`; all (N, 3, H, W)."""
    gain, offset = relight_params(gain_logit, offset_logit)
    return (rgb + 1) * gain - 1 + offset


def warp(image: torch.Tensor, flow_px: torch.Tensor) -> torch.Tensor:
    """Backward warp: ``out[y, x] = image[y + flow_y, x + flow_x]`` (bilinear, border padding).

    image (N, C, H, W), flow_px (N, 2, H, W) in pixels, x first."""
    height, width = image.shape[-2:]
    ys, xs = torch.meshgrid(torch.arange(height, dtype=image.dtype, device=image.device),
                            torch.arange(width, dtype=image.dtype, device=image.device), indexing="ij")
    gx = (xs + flow_px[:, 0]) * (2.0 / max(width - 1, 1)) - 1.0
    gy = (ys + flow_px[:, 1]) * (2.0 / max(height - 1, 1)) - 1.0
    grid = torch.stack([gx, gy], dim=-1)  # (N, H, W, 2)
    return F.grid_sample(image, grid, mode="bilinear", padding_mode="border", align_corners=True)
