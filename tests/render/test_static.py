"""Clean plate for a fixed camera and the keypoint hand mask."""

from __future__ import annotations

import numpy as np
import pytest
from skimage.metrics import peak_signal_noise_ratio

from render import Camera, RenderError
from render.hand_mask import hand_mask_from_keypoints
from render.static import OpenCVInpainter, clean_plate

T, H, W = 24, 96, 160


def _background() -> np.ndarray:
    v, u = np.mgrid[0:H, 0:W]
    rgb = np.stack([128 + 100 * np.sin(u / 9.0), 128 + 100 * np.cos(v / 7.0), (3 * u + 2 * v) % 256], -1)
    return rgb.astype(np.uint8)


def _clip(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A known background occluded by a moving 'hand' blob (plus a fixed spot it never leaves)."""
    rng = np.random.default_rng(seed)
    background = _background()
    depth_bg = (1.0 + 0.002 * np.arange(W))[None].repeat(H, 0).astype(np.float32)
    v, u = np.mgrid[0:H, 0:W]
    rgb = np.repeat(background[None], T, 0).astype(np.int16)
    depth = np.repeat(depth_bg[None], T, 0)
    mask = np.zeros((T, H, W), bool)
    for t in range(T):
        cu, cv = 20 + 5 * t, 50 + 10 * np.sin(t / 3)
        blob = ((u - cu) ** 2 / 18**2 + (v - cv) ** 2 / 25**2 <= 1) | ((u - 30) ** 2 + (v - 20) ** 2 <= 36)
        mask[t] = blob
        rgb[t][blob] = [230, 180, 150]
        depth[t][blob] = 0.6
    rgb = np.clip(rgb + rng.normal(0, 1.5, rgb.shape), 0, 255).astype(np.uint8)
    return rgb, mask, depth, background


def test_clean_plate_recovers_background_where_ever_uncovered() -> None:
    rgb, mask, depth, background = _clip()
    plate = clean_plate(rgb, mask, depth_m=depth, dilate_px=2)
    seen = ~plate.inpainted
    assert seen.mean() > 0.95 and plate.inpainted.any()
    assert peak_signal_noise_ratio(background[seen], plate.rgb[seen]) >= 35.0
    expected = (1.0 + 0.002 * np.arange(W))[None].repeat(H, 0)
    assert np.abs(plate.depth_m - expected)[seen].max() < 1e-6
    # Never-uncovered pixels are inpainted from their surroundings, not left as the hand's colour.
    hole = plate.inpainted
    assert np.abs(plate.rgb[hole].astype(float) - background[hole]).mean() < 40
    assert np.abs(plate.depth_m[hole] - expected[hole]).max() < 0.05
    static_rgb, scene_depth = plate.repeat(5)
    assert static_rgb.shape == (5, H, W, 3) and scene_depth.shape == (5, H, W)


def test_clean_plate_takes_the_earliest_uncovered_frame() -> None:
    rgb = np.zeros((3, 4, 4, 3), np.uint8)
    rgb[0], rgb[1], rgb[2] = 10, 20, 30
    mask = np.zeros((3, 4, 4), bool)
    mask[0, :, :2] = True
    plate = clean_plate(rgb, mask, dilate_px=0)
    assert np.all(plate.rgb[:, :2] == 20) and np.all(plate.rgb[:, 2:] == 10)


def test_custom_inpainter_is_used() -> None:
    rgb, mask, _, _ = _clip()
    calls = []

    def grey(image: np.ndarray, missing: np.ndarray) -> np.ndarray:
        calls.append(missing.sum())
        return np.where(missing[..., None], 77, image).astype(image.dtype)

    plate = clean_plate(rgb, mask, inpainter=grey)
    assert calls and np.all(plate.rgb[plate.inpainted] == 77)


def test_bad_shapes_raise() -> None:
    rgb, mask, depth, _ = _clip()
    with pytest.raises(RenderError, match="hand_mask"):
        clean_plate(rgb, mask[:, :10])
    with pytest.raises(RenderError, match="depth"):
        clean_plate(rgb, mask, depth_m=depth[:-1])
    with pytest.raises(RenderError, match="choose one of"):
        OpenCVInpainter(method="lama")


def test_keypoint_mask_covers_the_projected_hand() -> None:
    camera = Camera(np.array([[200.0, 0, 80], [0, 200, 48], [0, 0, 1]]), H, W)
    wrist = np.array([0.0, 0.05, 0.5])
    keypoints = np.repeat(wrist[None], 21, 0).astype(float)
    for finger in range(5):
        for joint in range(4):
            keypoints[1 + 4 * finger + joint] = wrist + [0.02 * (finger - 2), -0.03 - 0.02 * joint, 0.0]
    clips = np.stack([keypoints, np.full((21, 3), np.nan)])
    masks = hand_mask_from_keypoints(clips, camera)
    uv = np.rint(camera.project(keypoints)).astype(int)
    assert masks[0][uv[:, 1], uv[:, 0]].all()
    assert masks[0].mean() < 0.5 and not masks[1].any()
    # The forearm stub extends below the wrist (away from the fingers, image down).
    assert masks[0][min(H - 1, uv[0, 1] + 15), uv[0, 0]]
