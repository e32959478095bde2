"""The Wan2.1-Fun adapter on diffusers' tiny random test configs (no weights needed)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("diffusers")
pytest.importorskip("peft")

from diffusers import FlowMatchEulerDiscreteScheduler, WanTransformer3DModel

from worldmodel.checkpoint import load_checkpoint, save_checkpoint
from worldmodel.config import TrainConfig, WanModelConfig
from worldmodel.wan import (
    WAN_I2V_14B,
    WanWorldModel,
    distilled_sigmas,
    widen_patch_embedding,
)

TINY_TRANSFORMER = {"num_attention_heads": 2, "attention_head_dim": 12, "text_dim": 16, "ffn_dim": 32,
                    "num_layers": 2, "image_dim": 4, "added_kv_proj_dim": 24, "rope_max_seq_len": 32}
TINY_VAE = {"base_dim": 3, "z_dim": 16, "dim_mult": [1, 1, 1, 1], "num_res_blocks": 1,
            "temperal_downsample": [False, True, True]}


def tiny_config(**changes) -> WanModelConfig:
    return WanModelConfig(frames=5, height=32, width=32, lora_rank=4, lora_alpha=4, transformer=TINY_TRANSFORMER,
                          vae=TINY_VAE, **changes)


def test_distilled_sigmas_are_the_lightx2v_schedule():
    sigmas = distilled_sigmas()
    assert sigmas[:2] == [1.0, 0.9375] and sigmas[3] == 0.625
    assert sigmas[2] == pytest.approx(0.8333, abs=5e-5)
    scheduler = FlowMatchEulerDiscreteScheduler(num_train_timesteps=1000, shift=5.0)
    scheduler.set_timesteps(sigmas=[1.0, 0.75, 0.5, 0.25])
    torch.testing.assert_close(scheduler.sigmas[:-1].double(), torch.tensor(sigmas, dtype=torch.float64),
                               rtol=0, atol=1e-6)


def test_widened_patch_embedding_with_zero_new_channels_gives_the_original_output():
    torch.manual_seed(0)
    transformer = WanTransformer3DModel(**{**WAN_I2V_14B, **TINY_TRANSFORMER}).eval()
    x = torch.randn(1, 36, 2, 16, 16)
    kwargs = {"timestep": torch.tensor([500.0]), "encoder_hidden_states": torch.randn(1, 12, 16),
              "encoder_hidden_states_image": torch.randn(1, 3, 4), "return_dict": False}
    with torch.no_grad():
        before = transformer(x, **kwargs)[0]
        widen_patch_embedding(transformer, 48)
        extra = torch.randn(1, 48, 2, 16, 16)  # anything: the new weights are zero
        after = transformer(torch.cat([x, extra], dim=1), **kwargs)[0]
    assert transformer.config.in_channels == 84
    torch.testing.assert_close(after, before, rtol=0, atol=0)


def test_adapter_trains_only_patch_embedding_and_lora_and_round_trips(tmp_path):
    model = WanWorldModel(tiny_config())
    trainable = {n for n, p in model.named_parameters() if p.requires_grad}
    assert trainable and all("lora_" in n or ".patch_embedding." in n for n in trainable)
    assert model.transformer.patch_embedding.in_channels == 36 + 3 * 16
    with torch.no_grad():
        for name, param in model.named_parameters():
            if param.requires_grad:
                param.add_(torch.randn_like(param) * 0.1)  # as if trained
    video = torch.rand(1, 3, 5, 32, 32) * 2 - 1
    streams = torch.rand(1, 12, 5, 32, 32) * 2 - 1
    z0, cond = model.encode(video, streams)
    assert z0.shape == (1, 16, 2, 4, 4) and cond.shape == (1, 4 + 16 + 48, 2, 4, 4)
    sigma = torch.tensor([0.7])
    with torch.no_grad():
        expected = model(z0, sigma, cond)
    save_checkpoint(tmp_path / "ckpt", model, TrainConfig(), 1, "test")
    loaded = load_checkpoint(tmp_path / "ckpt")
    with torch.no_grad():
        torch.testing.assert_close(loaded(z0, sigma, cond), expected, rtol=0, atol=0)
    assert loaded.schedule_sigmas == distilled_sigmas()


def test_wan_without_weights_folder_is_a_clear_error():
    from worldmodel.errors import WorldModelError

    with pytest.raises(WorldModelError, match="model.weights"):
        WanWorldModel(WanModelConfig())


def test_wan_backbone_trains_resumes_and_samples_through_the_common_loop(tmp_path):
    from synthetic import write_clips

    from worldmodel.config import RunConfig
    from worldmodel.sample import generate
    from worldmodel.train import train

    clips = write_clips(tmp_path / "clips", 5, 32, 32, [2, 12], [3.0, 2.0])
    cfg = TrainConfig(steps=2, batch_size=1, warmup_steps=1, ema_decay=0.0, log_every=1, eval_every=10**9,
                      ckpt_every=1, sample_every=10**9)
    train(RunConfig(tiny_config(layout="mesh"), cfg), clips, tmp_path / "run")
    train(RunConfig(tiny_config(layout="mesh"), TrainConfig(**{**cfg.__dict__, "steps": 3})), clips,
          tmp_path / "run", resume=True)
    model = load_checkpoint(tmp_path / "run")
    assert model.step == 3 and model.layout.name == "mesh"
    assert model.transformer.patch_embedding.in_channels == 36 + 16
    clip = np.load(clips / "clip_000.npz")
    video = generate(model, {k: clip[k] for k in ("static_rgb", "robot_rgb")}, seed=0)  # 4 distilled steps
    assert video.shape == (5, 32, 32, 3) and video.dtype == np.uint8
