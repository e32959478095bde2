"""worldmodel.metrics against independent references: scikit-image (PSNR, SSIM) and scipy (dilation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import binary_dilation
from skimage.metrics import peak_signal_noise_ratio, structural_similarity
from synthetic import push_clip

from worldmodel.errors import WorldModelError
from worldmodel.metrics import (
    PSNR_CAP_DB,
    load_lpips,
    moving_mask,
    psnr,
    robot_mask,
    ssim,
    ssim_frames,
)


def videos(seed: int = 0, shape: tuple[int, ...] = (3, 24, 40, 3)) -> tuple[np.ndarray, np.ndarray]:
    """A smooth-ish target and a noisy, shifted prediction."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:shape[1], 0:shape[2]]
    base = np.stack([100 + 80 * np.sin(x / 5), 120 + 60 * np.cos(y / 4), 90 + x + y], -1)
    target = np.stack([np.roll(base, t, axis=1) for t in range(shape[0])])
    pred = target + rng.normal(0, 20, target.shape)
    return np.clip(pred, 0, 255).astype(np.uint8), np.clip(target, 0, 255).astype(np.uint8)


def test_ssim_matches_scikit_image():
    pred, target = videos()
    ours = ssim_frames(pred, target)
    ref = [structural_similarity(p, t, channel_axis=-1, gaussian_weights=True, sigma=1.5,
                                 use_sample_covariance=False, data_range=255) for p, t in zip(pred, target)]
    np.testing.assert_allclose(ours, ref, atol=1e-9)
    assert ssim(pred, target) == pytest.approx(np.mean(ref), abs=1e-9) and 0.1 < np.mean(ref) < 0.99
    assert ssim(target, target) == pytest.approx(1.0)


def test_psnr_matches_scikit_image_and_masks_select_pixels():
    pred, target = videos(1)
    assert psnr(pred, target) == pytest.approx(peak_signal_noise_ratio(target, pred, data_range=255), abs=1e-9)
    mask = np.zeros(target.shape[:3], bool)
    mask[:, 5:15, 10:30] = True
    ref = peak_signal_noise_ratio(target[mask], pred[mask], data_range=255)
    assert psnr(pred, target, mask) == pytest.approx(ref, abs=1e-9)


def test_psnr_of_identical_videos_is_capped_and_empty_mask_is_nan():
    _, target = videos(2)
    assert psnr(target, target) == PSNR_CAP_DB
    assert math.isnan(psnr(target, target, np.zeros(target.shape[:3], bool)))
    with pytest.raises(WorldModelError, match="mask must be"):
        psnr(target, target, np.zeros((1, 2, 3), bool))


def test_shape_errors():
    _, target = videos(3)
    with pytest.raises(WorldModelError, match="videos must both be"):
        psnr(target[:2], target)
    with pytest.raises(WorldModelError, match="at least 11x11"):
        ssim(target[:, :8, :8], target[:, :8, :8])


def test_robot_mask_is_the_dilated_non_black_region():
    clip = push_clip(5, 32, 48, row=10, speed=3.0)
    ours = robot_mask(clip["robot_rgb"], dilate_px=2)
    ref = np.stack([binary_dilation(f.any(-1), np.ones((5, 5), bool)) for f in clip["robot_rgb"]])
    np.testing.assert_array_equal(ours, ref)
    np.testing.assert_array_equal(robot_mask(clip["robot_rgb"], 0), clip["robot_rgb"].any(-1))


def test_moving_mask_is_where_the_pushed_object_went_and_left():
    frames, size = 8, 6
    clip = push_clip(frames, 32, 48, row=10, speed=3.0, size=size)
    robot = robot_mask(clip["robot_rgb"])
    ours = moving_mask(clip["video"], clip["static_rgb"], robot)
    obj = np.zeros((frames, 32, 48), bool)  # object boxes, recomputed from the scene's rules
    for t in range(frames):
        ox = max(24, round(2 + 3.0 * t) + size)
        obj[t, 10:10 + size, ox:ox + size] = True
    expected = (obj ^ obj[:1]) & ~robot
    assert expected[-1].any() and not expected[0].any()
    np.testing.assert_array_equal(ours, expected)
    still = push_clip(frames, 32, 48, row=10, speed=3.0, object_row=24)  # robot passes above the object
    assert not moving_mask(still["video"], still["static_rgb"], robot_mask(still["robot_rgb"])).any()


def test_lpips_is_skipped_with_a_note_when_unavailable():
    scorer, note = load_lpips()
    try:
        import lpips  # noqa: F401
    except ImportError:
        assert scorer is None and "not installed" in note
        return
    if scorer is None:
        assert "not found locally" in note
    else:
        _, target = videos(4)
        assert scorer(target, target) == pytest.approx(0.0, abs=1e-4)
