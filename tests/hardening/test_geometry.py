"""Degenerate hands and clips convert cannot render are refused before any work, saying what is wrong."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip, check_hand_geometry, load_hand_clip
from h2r.stages.static_context import require_scene_images

EXAMPLE = load_hand_clip(Path(__file__).resolve().parents[2] / "examples" / "hand_clip.npz")


def _clip(keypoints: np.ndarray, **fields) -> HandClip:
    return HandClip(keypoints=keypoints, fps=16.0, K=EXAMPLE.K, image_size=EXAMPLE.image_size, **fields)


def test_a_real_hand_passes_and_its_palm_is_far_from_the_thresholds():
    check_hand_geometry(EXAMPLE)
    kp = EXAMPLE.keypoints
    assert np.nanmin(np.linalg.norm(kp[:, 9] - kp[:, 0], axis=-1)) > 0.05  # 2.5x the 20 mm bound
    assert np.nanmin(np.linalg.norm(kp[:, 5] - kp[:, 17], axis=-1)) > 0.03  # 3x the 10 mm bound


@pytest.mark.parametrize("name", ["collapsed", "fingers-at-wrist", "one-bad-frame"])
def test_degenerate_palms_are_refused_naming_the_frame(name):
    kp = EXAMPLE.keypoints.copy()
    if name == "collapsed":
        kp[:] = kp[:, :1]
    elif name == "fingers-at-wrist":
        kp[:, 1:] = kp[:, :1]
    else:
        kp[40, 1:] = kp[40, :1]
    with pytest.raises(H2RError, match=r"degenerate in \d+ frames \(first: frame (0|40),"):
        check_hand_geometry(_clip(kp), "clip.npz")


def test_unseen_frames_are_not_degenerate():
    kp = EXAMPLE.keypoints.copy()
    kp[3:9] = np.nan
    check_hand_geometry(_clip(kp))


@pytest.mark.parametrize("z, frame", [(0.0, 7), (-0.3, 7)])
def test_keypoints_at_or_behind_the_camera_are_refused(z, frame):
    kp = EXAMPLE.keypoints.copy()
    kp[frame, 4, 2] = z
    with pytest.raises(H2RError, match=rf"z <= 0\) in 1 frames \(first: frame {frame}"):
        _clip(kp)


def test_negative_depth_is_refused_and_nan_depth_is_invalid():
    depth = EXAMPLE.depth.copy()
    depth[2, 5, 5] = np.nan
    assert _clip(EXAMPLE.keypoints, depth=depth).depth[2, 5, 5] == 0.0
    depth[3, 5, 5] = -0.5
    with pytest.raises(H2RError, match=r"depth has negative values \(min -0.500 m, first in frame 3\)"):
        _clip(EXAMPLE.keypoints, depth=depth)


def test_convert_needs_rgb_and_a_moving_camera_needs_depth():
    with pytest.raises(H2RError, match="no rgb frames"):
        require_scene_images(_clip(EXAMPLE.keypoints))
    require_scene_images(_clip(EXAMPLE.keypoints, rgb=EXAMPLE.rgb))
    poses = np.repeat(np.eye(4)[None], EXAMPLE.num_frames, axis=0)
    poses[:, 0, 3] = np.linspace(0, 0.3, EXAMPLE.num_frames)
    with pytest.raises(H2RError, match="moving-camera clip needs depth"):
        require_scene_images(_clip(EXAMPLE.keypoints, rgb=EXAMPLE.rgb, T_world_cam=poses))
    require_scene_images(_clip(EXAMPLE.keypoints, rgb=EXAMPLE.rgb, depth=EXAMPLE.depth, T_world_cam=poses))


def test_integer_keypoints_are_taken_as_metres_and_meet_the_same_checks():
    with pytest.raises(H2RError, match="millimetres, divide by 1000"):
        _clip(np.rint(EXAMPLE.keypoints * 1000).astype(np.int64))
    with pytest.raises(H2RError, match="z <= 0"):
        _clip(np.zeros((2, 21, 3), np.int32))
