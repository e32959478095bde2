"""Long clips in bounded memory: windowed retargeting joins like the whole-clip solve; streamed writers write
what the in-memory writers write."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from h2r.formats.hand_clip import load_hand_clip
from h2r.retargeting import default_config, keypoints_in_first_camera, retarget_clip, retargeter_for
from h2r.robots import load_robot
from retarget.hand_frame import palm_poses
from retarget.spec import SEAM_FRAMES
from retarget.targets import hand_targets
from retarget.trajectory import _second_difference, windows

EXAMPLE_PATH = Path(__file__).resolve().parents[2] / "examples" / "hand_clip.npz"
ROBOT = "panda_inspire"


def ping_pong(num_frames: int, length: int) -> np.ndarray:
    """Frame indices 0, 1, ..., length-1, length-2, ..., 1, 0, 1, ... (a clip looped without jumps)."""
    return np.resize(np.r_[np.arange(length), np.arange(length - 2, 0, -1)], num_frames)


@pytest.mark.parametrize("num_frames,window,overlap", [(60, 36, 14), (100, 30, 10), (241, 240, 60), (5, 240, 60)])
def test_windows_cover_the_clip_each_held_on_the_kept_solution(num_frames, window, overlap):
    spans = windows(num_frames, window, overlap)
    assert spans[0][0] == 0 and spans[0][2] == 0 and spans[-1][1] == num_frames
    done = 0
    for start, stop, fixed in spans:
        assert stop - start == min(window, num_frames)
        assert start + fixed == done  # held frames are exactly those kept so far
        assert done == 0 or fixed >= SEAM_FRAMES
        done = num_frames if stop == num_frames else stop - overlap
    assert done == num_frames


@pytest.fixture(scope="module")
def whole_and_windowed():
    """A 60-frame clip retargeted whole and in three windows of 36 frames (14 of overlap)."""
    example = load_hand_clip(EXAMPLE_PATH)
    index = ping_pong(60, example.num_frames)
    clip = dataclasses.replace(example, keypoints=example.keypoints[index], rgb=None, depth=None, hand_mask=None,
                               T_world_cam=example.T_world_cam[index])
    config = default_config(load_robot(ROBOT))
    whole, whole_result = retarget_clip(clip, ROBOT, config=dataclasses.replace(config, window_frames=60, window_overlap=0))
    windowed, windowed_result = retarget_clip(clip, ROBOT, T_cam_base=whole.T_cam_base, config=dataclasses.replace(
        config, window_frames=36, window_overlap=14))
    return clip, whole, whole_result, windowed, windowed_result


def test_windowed_retargeting_matches_the_whole_clip_solve(whole_and_windowed):
    clip, whole, whole_result, windowed, windowed_result = whole_and_windowed
    assert whole_result.report["ipopt"]["windows"] == 1 and windowed_result.report["ipopt"]["windows"] == 3
    # Measured: 0.0079 rad at most (a finger joint), objective 1.3e-4 above, wrist error equal to 1e-6 mm.
    assert np.abs(windowed.q - whole.q).max() < 0.02
    retargeter = retargeter_for(ROBOT)
    keypoints = keypoints_in_first_camera(clip)
    T_cam_palm, valid = palm_poses(keypoints, clip.side)
    targets = hand_targets(keypoints, T_cam_palm, valid, whole.T_cam_base, retargeter.spec, retargeter.config,
                           retargeter.config.hand_scale or retargeter.spec.hand_scale)
    params, D = retargeter.objective.params(targets), _second_difference(len(whole.q))
    cost_whole = retargeter.trajectory._objective(whole.q, params, D)[0]
    cost_windowed = retargeter.trajectory._objective(windowed.q, params, D)[0]
    assert abs(cost_windowed - cost_whole) < 1e-3 * cost_whole
    wrist = [r.report["wrist_pos_err_mm"]["mean"] for r in (whole_result, windowed_result)]
    assert abs(wrist[1] - wrist[0]) < 0.01


def test_windowed_retargeting_has_no_jump_at_the_seams(whole_and_windowed):
    _, whole, _, windowed, _ = whole_and_windowed
    seams = [start + fixed for start, _, fixed in windows(60, 36, 14)[1:]]
    acceleration = {name: np.abs(np.diff(t.q, 2, axis=0)) for name, t in (("whole", whole), ("windowed", windowed))}
    for seam in seams:  # second differences centred on the frames either side of the seam
        around = slice(seam - 2, seam + 1)
        # Measured: equal to the whole solve's to 2e-7 rad/frame^2 (both some 0.026).
        assert np.abs(acceleration["windowed"][around] - acceleration["whole"][around]).max() < 1e-3
