"""The overlay: the hand removed frame by frame, the scene's motion kept, the robot drawn over; convert writes it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import simulated_clip

from h2r.formats.scene_truth import save_simulated_clip
from h2r.overlay import HAND_DILATE_PX, hand_free_frames, overlay_video
from h2r.pipeline import ConvertConfig, convert, retarget_stage
from h2r.stages.conditions import composite_video, render_stage
from render.static import dilate

MAGENTA = (255, 0, 255)


@pytest.fixture(scope="module")
def painted():
    """The lift clip with a magenta 'hand' painted in: a patch that sweeps across frames 2-9 and a patch that
    never moves (so the scene behind it is never seen)."""
    clip, truth = simulated_clip(5, moving=True)
    T, H, W = clip.hand_mask.shape
    hand = np.zeros((T, H, W), bool)
    for t in range(2, 10):
        hand[t, 10:20, 4 * t:4 * t + 8] = True
    hand[:, 30:36, 60:68] = True
    rgb = np.where(hand[..., None], np.array(MAGENTA, np.uint8), clip.rgb)
    painted = dataclasses.replace(clip, rgb=rgb, hand_mask=hand)
    trajectory, _ = retarget_stage(painted, ConvertConfig())
    return clip, painted, trajectory, render_stage(trajectory, painted)


def test_the_hand_is_removed_from_each_frame_and_the_rest_kept(painted):
    clip, edited, _, bundle = painted
    rgb, depth = hand_free_frames(edited, bundle)
    grown = dilate(edited.hand_mask, HAND_DILATE_PX)
    assert np.array_equal(rgb[~grown], clip.rgb[~grown])  # the objects as they move in the video
    assert np.array_equal(depth[~grown], clip.depth[~grown])
    never_seen = grown.all(axis=0)
    still = (clip.rgb == clip.rgb[:1]).all(axis=(0, -1))  # pixels the lifted object never crosses
    swept = grown & ~never_seen & still
    assert swept.sum() > 100
    assert np.array_equal(rgb[swept], clip.rgb[swept])  # the static context: the true scene here
    assert (np.abs(rgb.astype(int) - MAGENTA).max(axis=-1) > 60).all()  # no hand colour left, inpainted included
    assert (depth[:, never_seen] == 0).all()  # unknown depth where inpainted: the robot is drawn there


def test_the_robot_is_drawn_over_depth_tested(painted):
    _, edited, _, bundle = painted
    rgb, depth = hand_free_frames(edited, bundle)
    video = overlay_video(edited, bundle)
    drawn = (bundle.robot_seg >= 0) & ((depth <= 0) | (bundle.robot_depth <= depth + 0.01))
    assert drawn.sum() > 100
    assert np.array_equal(video[drawn], bundle.robot_rgb[drawn])
    assert np.array_equal(video[~drawn], rgb[~drawn])
    assert not np.array_equal(video, composite_video(bundle))  # the lifted object moves in it


def test_convert_writes_overlay_mp4(tmp_path):
    path = tmp_path / "clip.npz"
    save_simulated_clip(path, *simulated_clip(5, moving=True))
    report = convert(path, tmp_path / "out", ConvertConfig(generate=False))
    assert "overlay.mp4" in report["outputs"] and (tmp_path / "out" / "overlay.mp4").stat().st_size > 0
    assert "overlay" in report["timings_s"]
