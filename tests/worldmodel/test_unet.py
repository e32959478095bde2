"""The convolutional U-Net backbone: its warp against an exact shift, and that it learns a push by moving pixels,
trained on crops and sampled on whole frames."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from synthetic import write_clips

from worldmodel.checkpoint import build_model, load_checkpoint, save_checkpoint
from worldmodel.config import RunConfig, TrainConfig, UNetModelConfig, model_config_from_dict, to_dict
from worldmodel.data import load_clip
from worldmodel.errors import WorldModelError
from worldmodel.sample import CARRY_CHANGE_LEVELS, CARRY_DILATE_PX, default_steps, generate, window_starts
from worldmodel.train import _crop_window, init_from_checkpoint, train
from worldmodel.unet import (CARRY_LOGIT, CONTACT_RADIUS_PX, CONTACT_TOLERANCE, colour_transform, eef_carry_flow,
                             eef_contact, relight, warp)

FRAMES, HEIGHT, WIDTH = 8, 24, 32
PUSH_ROW, PASS_ROW = 14, 2
STREAMS = ("static_rgb", "robot_rgb", "eef_depth", "scene_depth")


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    err = (a.astype(np.float64) - b.astype(np.float64)) ** 2
    return float(10 * np.log10(255.0**2 / (err[mask] if mask is not None else err).mean()))


def test_warp_by_whole_pixels_is_a_shift():
    image = torch.rand(2, 3, 10, 12, generator=torch.Generator().manual_seed(0))
    flow = torch.zeros(2, 2, 10, 12)
    flow[:, 0], flow[:, 1] = 3.0, -2.0  # read 3 px to the right and 2 px up
    out = warp(image, flow).numpy()
    expected = np.roll(image.numpy(), shift=(2, -3), axis=(2, 3))
    np.testing.assert_allclose(out[:, :, 2:, :-3], expected[:, :, 2:, :-3], atol=1e-5)


def test_relight_is_the_identity_at_zero_and_an_affine_map_of_intensity():
    rgb = torch.rand(2, 3, 5, 6, generator=torch.Generator().manual_seed(1)) * 2 - 1
    zero = torch.zeros_like(rgb)
    torch.testing.assert_close(relight(rgb, zero, zero), rgb, rtol=0, atol=1e-6)
    gain, offset = torch.full_like(rgb, np.log(3.0)), torch.full_like(rgb, np.arctanh(0.2))  # gain 1.5, offset +0.2
    expected = ((rgb + 1) / 2 * 1.5) * 2 - 1 + 0.2
    torch.testing.assert_close(relight(rgb, gain, offset), expected, rtol=0, atol=1e-5)


def test_colour_transform_is_the_identity_at_zero_and_mixes_channels_per_image():
    rgb = torch.rand(2, 3, 4, 5, generator=torch.Generator().manual_seed(2)) * 2 - 1
    torch.testing.assert_close(colour_transform(rgb, torch.zeros(2, 12)), rgb, rtol=0, atol=1e-6)
    params = torch.zeros(2, 12)
    params[1, 1] = 0.5    # red gains half of green
    params[1, 11] = -0.1  # blue darkens by 0.1 of the range
    out = (colour_transform(rgb, params) + 1) / 2
    unit = (rgb + 1) / 2
    torch.testing.assert_close(out[0], unit[0], rtol=0, atol=1e-6)  # each image its own transform
    torch.testing.assert_close(out[1, 0], unit[1, 0] + 0.5 * unit[1, 1], rtol=0, atol=1e-6)
    torch.testing.assert_close(out[1, 1], unit[1, 1], rtol=0, atol=1e-6)
    torch.testing.assert_close(out[1, 2], unit[1, 2] - 0.1, rtol=0, atol=1e-6)


def test_config_round_trips_and_refuses_sizes_the_levels_cannot_halve():
    cfg = UNetModelConfig(frames=FRAMES, height=HEIGHT, width=WIDTH, channels=(8, 16, 16))
    assert model_config_from_dict(json.loads(json.dumps(to_dict(cfg)))) == cfg
    with pytest.raises(WorldModelError, match="multiples of 8"):
        UNetModelConfig(height=20, width=WIDTH, channels=(8, 16, 16))


def test_untrained_model_predicts_the_static_frame_with_the_rendered_robot():
    cfg = UNetModelConfig(frames=2, height=16, width=16, channels=(8, 8))
    model = build_model(cfg)
    static = torch.rand(1, 3, 2, 16, 16) * 2 - 1
    robot = -torch.ones(1, 3, 2, 16, 16)
    robot[..., 4:8, 4:8] = 0.5
    cond = torch.cat([static, robot, -torch.ones(1, 6, 2, 16, 16)], dim=1)
    x0 = model.predict_clean(torch.randn(1, 3, 2, 16, 16), torch.tensor([0.5]), cond)
    inside = torch.zeros(16, 16, dtype=torch.bool)
    inside[4:8, 4:8] = True
    # outside the robot: the static frame, up to the two opacities sigmoid(-4) ~ 0.018 times differences of at most 2
    assert (x0 - static)[..., ~inside].abs().max() < 4 * torch.sigmoid(torch.tensor(-4.0))
    assert (x0 - robot)[..., inside].abs().max() < 4 * torch.sigmoid(torch.tensor(-4.0))  # inside: the robot


def test_default_schedule_has_the_configured_few_steps():
    model = build_model(UNetModelConfig(frames=2, height=16, width=16, channels=(8, 8), sample_steps=6))
    assert default_steps(model) == 6 and model.schedule_sigmas[0] == 1.0
    assert all(a > b > 0 for a, b in zip(model.schedule_sigmas, model.schedule_sigmas[1:]))


def test_focused_crops_hold_a_focus_pixel_and_stay_inside_the_frame():
    focus = torch.zeros(3, 40, 60, dtype=torch.bool)
    focus[1, 37, 2] = True  # one pixel near the bottom-left corner
    for key in range(50):
        rows, cols = _crop_window(focus, (16, 24), 1.0, torch.Generator().manual_seed(key))
        assert (rows.stop - rows.start, cols.stop - cols.start) == (16, 24)
        assert 0 <= rows.start and rows.stop <= 40 and 0 <= cols.start and cols.stop <= 60
        assert focus[:, rows, cols].any()
    tops = {_crop_window(focus, (16, 24), 0.0, torch.Generator().manual_seed(k))[0].start for k in range(50)}
    assert len(tops) > 5  # unfocused crops are spread over the frame


def test_crops_are_refused_for_the_dit_and_beyond_the_frame(tmp_path):
    from worldmodel.config import TinyModelConfig

    clips = write_clips(tmp_path / "clips", FRAMES, HEIGHT, WIDTH, [PUSH_ROW], [2.0])
    runs = [(TinyModelConfig(frames=FRAMES, height=HEIGHT, width=WIDTH, patch_hw=8), "fully convolutional"),
            (UNetModelConfig(frames=FRAMES, height=HEIGHT, width=WIDTH, channels=(8, 8)), "larger than"),
            (UNetModelConfig(frames=FRAMES, height=HEIGHT, width=WIDTH, channels=(8, 8, 8)), "multiples of 8")]
    for model, message in runs:
        crop = (12, 20) if message == "multiples of 8" else (16, 40) if message == "larger than" else (16, 16)
        with pytest.raises(WorldModelError, match=message):
            train(RunConfig(model, TrainConfig(steps=1, crop_hw=crop)), clips, tmp_path / "run")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("unet")
    clips = write_clips(root / "clips", FRAMES, HEIGHT, WIDTH, [PUSH_ROW, PASS_ROW], [2.0, 3.0], object_row=PUSH_ROW)
    model = UNetModelConfig(frames=FRAMES, height=HEIGHT, width=WIDTH, channels=(16, 32, 32), max_flow_px=8.0,
                            shift_ref_hw=(HEIGHT, WIDTH))
    cfg = TrainConfig(steps=200, batch_size=2, lr=2e-3, warmup_steps=20, ema_decay=0.99, cond_dropout=0.0,
                      crop_hw=(16, 24), crop_focus=0.9, log_every=10, eval_every=10**9, ckpt_every=10**9, sample_every=10**9)
    train(RunConfig(model, cfg), clips, root / "run")
    return load_checkpoint(root / "run"), [load_clip(clips / f"clip_{i:03d}.npz") for i in range(2)]


def test_samples_reconstruct_the_clips_and_move_the_pushed_object(trained):
    model, clips = trained
    for clip in clips:
        video = generate(model, {k: clip[k] for k in STREAMS}, steps=4, seed=0)
        assert psnr(video, clip["video"]) >= 30.0
    push = clips[0]
    moved = (push["video"] != push["static_rgb"]).any(-1) & ~push["robot_rgb"].any(-1)  # the object, where it went
    assert moved.sum() > 50
    video = generate(model, {k: push[k] for k in STREAMS}, steps=4, seed=0)
    assert psnr(video, push["video"], moved) > psnr(push["static_rgb"], push["video"], moved) + 15.0


def test_the_committed_unet_recipe_is_valid():
    from pathlib import Path

    from worldmodel.config import load_run_config
    from worldmodel.train import _check_crop

    recipe = load_run_config(str(Path(__file__).resolve().parents[2] / "examples" / "default_model.yaml"))
    assert recipe.model.backbone == "unet" and (recipe.model.height, recipe.model.width) == (128, 224)
    _check_crop(recipe.model, recipe.train.crop_hw)  # the crops fit the frame and the levels
    assert default_steps(build_model(recipe.model)) == recipe.model.sample_steps <= 8


def test_long_videos_carry_the_generated_scene_into_the_next_window():
    # untrained U-Nets whose head is set to "half the warped static frame, half white, no robot": each window
    # brightens its static context s to s / 2 + 127.5, so a second window that inherits the first one's output
    # brightens it twice, except where the rendered robot (dilated) is or the first brightening changed a pixel by
    # at most CARRY_CHANGE_LEVELS (bright pixels): there it keeps the context before
    def brightening_model(carry_scene: bool, carry_eef: bool = False):
        model = build_model(UNetModelConfig(frames=4, height=16, width=16, channels=(8, 8), carry_scene=carry_scene,
                                            carry_eef=carry_eef))
        with torch.no_grad():
            model.head.bias.copy_(torch.tensor([0.0, 0.0, -40.0, 0.0, 20.0, 20.0, 20.0] + [0.0] * 6))
        return model

    static = np.repeat(np.random.default_rng(0).integers(0, 256, (1, 16, 16, 3), dtype=np.uint8), 8, axis=0)
    robot = np.zeros_like(static)
    robot[:, 6:8, 6:8] = 200
    conditions = {"static_rgb": static, "robot_rgb": robot, "eef_depth": np.zeros_like(static),
                  "scene_depth": np.zeros_like(static)}
    once = static[0] / 2 + 127.5
    twice = once / 2 + 127.5
    near_robot = np.zeros((16, 16), bool)
    near_robot[6 - CARRY_DILATE_PX:8 + CARRY_DILATE_PX, 6 - CARRY_DILATE_PX:8 + CARRY_DILATE_PX] = True
    change = np.abs(once - static[0]).max(axis=-1)
    near_robot |= change < CARRY_CHANGE_LEVELS - 1
    carried = ~near_robot & (change > CARRY_CHANGE_LEVELS + 1)  # either rule, with a grey level of rounding
    assert near_robot.sum() > 30 and carried.sum() > 30  # both kinds of pixel are present
    video = generate(brightening_model(True), conditions, steps=2, seed=0).astype(float)
    assert np.abs(video[:4] - once).max() <= 1.0  # the first window
    assert np.abs(video[4:][:, carried] - twice[carried]).max() <= 1.5  # the second: brightened twice
    assert np.abs(video[4:][:, near_robot] - once[near_robot]).max() <= 1.0
    without = generate(brightening_model(False), conditions, steps=2, seed=0).astype(float)
    assert np.abs(without - once).max() <= 1.0  # every window from the clip's own static context
    # windows overlapping by one frame (a carrying model: starts 0, 3, 4) inherit their own first frame
    overlapping = generate(brightening_model(True, carry_eef=True), conditions, steps=2, seed=0).astype(float)
    assert np.abs(overlapping[:4] - once).max() <= 1.0
    assert np.abs(overlapping[4:7][:, carried] - twice[carried]).max() <= 1.5
    change = np.abs(twice - once).max(axis=-1)  # the third window inherits from the second where it changed more
    again = carried & (change > CARRY_CHANGE_LEVELS + 1)
    assert again.sum() > 10
    assert np.abs(overlapping[7][again] - (twice[again] / 2 + 127.5)).max() <= 2.0
    kept = carried & (change < CARRY_CHANGE_LEVELS - 1)
    assert np.abs(overlapping[7][kept] - twice[kept]).max() <= 2.0


def _moving_eef_scene(frames: int, size: int = 24) -> tuple[torch.Tensor, torch.Tensor]:
    """A static frame (T, 3, H, W) with a 4x4 object at rows/cols 8..11, and end-effector depth over it that
    moves (+2, +1) px (x, y) per frame, absent in the last frame; both in [-1, 1] units."""
    static = torch.linspace(-1, 1, size)[None, None, :].expand(frames, 3, size, size).clone()
    static[:, :, 8:12, 8:12] = 0.9
    eef = -torch.ones(frames, 3, size, size)
    for t in range(frames - 1):
        eef[t, :, 7 + t:13 + t, 7 + 2 * t:13 + 2 * t] = 0.2
    return static, eef


def test_carry_flow_moves_the_static_frame_with_the_end_effector():
    static, eef = _moving_eef_scene(4)
    carried = warp(static, eef_carry_flow(eef, 4))
    for t in range(3):  # the object sits where the end effector took it, an exact whole-pixel shift
        torch.testing.assert_close(carried[t, :, 8 + t:12 + t, 8 + 2 * t:12 + 2 * t], static[0, :, 8:12, 8:12])
    torch.testing.assert_close(carried[3], static[3])  # no end effector drawn: nothing moves
    flow = eef_carry_flow(torch.cat([eef, eef.flip(0)]), 4)  # two clips in one batch, each from its own first frame
    assert flow[:4, :, 0, 0].tolist() == [[0, 0], [-2, -1], [-4, -2], [0, 0]]
    assert flow[4:, :, 0, 0].tolist() == [[0, 0], [0, 0], [0, 0], [0, 0]]  # its first frame draws none


def test_an_open_carry_gate_carries_the_object_and_a_closed_one_changes_little():
    cfg = UNetModelConfig(frames=4, height=24, width=24, channels=(8, 8), carry_eef=True)
    static, eef = _moving_eef_scene(4)
    cond = torch.cat([static, -torch.ones(4, 3, 24, 24), eef, -torch.ones(4, 3, 24, 24)], dim=1)
    cond = cond.transpose(0, 1)[None]  # (1, C, T, H, W), no robot drawn
    z, sigma = torch.randn(1, 3, 4, 24, 24), torch.tensor([0.3])
    torch.manual_seed(0)
    model = build_model(cfg)
    closed = model.predict_clean(z, sigma, cond)
    torch.manual_seed(0)
    plain = build_model(UNetModelConfig(frames=4, height=24, width=24, channels=(8, 8)))
    assert (closed - plain.predict_clean(z, sigma, cond)).abs().max() < 4 * torch.sigmoid(torch.tensor(CARRY_LOGIT))
    with torch.no_grad():
        model.carry_head[2].bias.fill_(40.0)  # open everywhere
        model.head.bias[2:4] = -40.0  # no robot, no new content
    opened = model.predict_clean(z, sigma, cond)[0].transpose(0, 1)  # (T, 3, H, W)
    torch.testing.assert_close(opened, warp(static, eef_carry_flow(eef, 4)))


def test_init_from_checkpoint_copies_every_stored_weight_and_refuses_other_widths(tmp_path):
    small = UNetModelConfig(frames=4, height=16, width=16, channels=(8, 8))
    source = build_model(small)
    save_checkpoint(tmp_path / "ckpt", source, TrainConfig(), step=1, code_version="test")
    carrying = build_model(UNetModelConfig(frames=4, height=16, width=16, channels=(8, 8), carry_eef=True))
    init_from_checkpoint(carrying, tmp_path / "ckpt")
    own = dict(carrying.named_parameters())
    for name, value in source.named_parameters():
        torch.testing.assert_close(own[name], value, rtol=0, atol=0)
    assert own["carry_head.2.bias"].item() == CARRY_LOGIT  # the new part keeps its initialisation
    with pytest.raises(WorldModelError, match="do not fit"):
        init_from_checkpoint(build_model(UNetModelConfig(frames=4, height=16, width=16, channels=(8, 16))),
                             tmp_path / "ckpt")


def test_contact_marks_scene_pixels_beside_the_end_effector_at_its_depth():
    eef = -torch.ones(1, 1, 20, 20)
    eef[..., 8:12, 8:10] = 0.2  # the end effector, at depth code 0.2
    scene = torch.full((1, 1, 20, 20), -0.5)  # the table, far behind
    scene[..., 8:12, 10:14] = 0.2 + CONTACT_TOLERANCE / 2  # an object it touches
    scene[..., 0:3, 0:3] = 0.2  # at its depth, but far from it in the image
    scene[..., 14:16, 8:10] = 0.2 + 3 * CONTACT_TOLERANCE  # next to it in the image, but nearer the camera
    touched = eef_contact(eef, scene)[0, 0].bool()
    expected = torch.zeros(20, 20, dtype=torch.bool)
    expected[8:12, 10:10 + CONTACT_RADIUS_PX] = True
    assert torch.equal(touched, expected)


def test_a_contact_gated_carry_starts_as_the_plain_carry():
    torch.manual_seed(0)
    static, eef = _moving_eef_scene(4)
    cfg = UNetModelConfig(frames=4, height=24, width=24, channels=(8, 8), carry_eef=True, carry_contact=True)
    model = build_model(cfg)
    cond = torch.cat([static, -torch.ones_like(static), eef, static], dim=1).transpose(0, 1)[None]
    with torch.no_grad():
        model.carry_head[2].bias.fill_(40.0)
        model.head.bias[2:4] = -40.0
    opened = model.predict_clean(torch.zeros(1, 3, 4, 24, 24), torch.tensor([0.5]), cond)[0].transpose(0, 1)
    torch.testing.assert_close(opened, warp(static, eef_carry_flow(eef, 4)))
    with pytest.raises(WorldModelError, match="carry_contact needs"):
        UNetModelConfig(carry_contact=True)


def test_train_only_changes_the_named_parts_and_refuses_others(tmp_path):
    torch.set_num_threads(1)
    clips = write_clips(tmp_path / "clips", FRAMES, HEIGHT, WIDTH, [PUSH_ROW], [2.0], object_row=PUSH_ROW)
    model = UNetModelConfig(frames=FRAMES, height=HEIGHT, width=WIDTH, channels=(8, 8, 8), carry_eef=True)
    save_checkpoint(tmp_path / "start", build_model(model), TrainConfig(), step=1, code_version="test")
    cfg = TrainConfig(steps=3, batch_size=2, lr=1e-2, warmup_steps=0, ema_decay=0.0, carry_gate_weight=1.0,
                      init_from=str(tmp_path / "start"), train_only=("carry_head",), eval_every=10**9,
                      ckpt_every=10**9, sample_every=10**9)
    train(RunConfig(model, cfg), clips, tmp_path / "run")
    before = dict(load_checkpoint(tmp_path / "start").named_parameters())
    after = dict(load_checkpoint(tmp_path / "run").named_parameters())
    changed = {name for name, value in after.items() if not torch.equal(value, before[name])}
    assert changed and all(name.startswith("carry_head.") for name in changed)
    with pytest.raises(WorldModelError, match="valid: .*carry_head"):
        train(RunConfig(model, TrainConfig(steps=1, train_only=("carry",))), clips, tmp_path / "run2")


def test_a_carrying_model_needs_end_effector_depth_and_samples_overlapping_windows():
    with pytest.raises(WorldModelError, match="eef_depth"):
        UNetModelConfig(layout="mesh", carry_eef=True)
    assert window_starts(81, 9, overlap=1) == list(range(0, 73, 8))
    assert window_starts(20, 9, overlap=1) == [0, 8, 11]


def test_the_carry_gate_loss_asks_for_the_nearer_candidate_where_no_robot_is_drawn():
    model = build_model(UNetModelConfig(frames=2, height=16, width=16, channels=(8, 8), carry_eef=True))
    carried, warped = -torch.ones(2, 3, 16, 16), torch.ones(2, 3, 16, 16)
    warped[..., :4] = -1  # left columns: both candidates agree, no say
    robot = -torch.ones(2, 3, 16, 16)
    robot[..., 12:] = 0.5  # right columns: the robot is drawn, no say
    video = carried.view(1, 2, 3, 16, 16).transpose(1, 2)  # the carried frame is right
    losses = {}
    for logit in (-5.0, 0.0, 5.0):
        model.carry_parts = (torch.full((2, 1, 16, 16), logit), carried, warped, robot)
        losses[logit] = model.carry_gate_loss(video).item()
    assert losses[0.0] == pytest.approx(np.log(2)) and losses[5.0] < 0.01 and losses[-5.0] > 4
    inside = torch.zeros(2, 1, 16, 16)
    inside[..., 4:12] = 5.0  # open only where it has a say: as good as open everywhere
    model.carry_parts = (inside, carried, warped, robot)
    assert model.carry_gate_loss(video).item() == pytest.approx(losses[5.0])
