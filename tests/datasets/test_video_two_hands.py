"""Two hands in a video: a detector that reports both sides gives a two-hand clip (NaN where a hand is unseen), a
one-hand video stays one-hand, and MediaPipe's mirrored handedness labels become the subject's own sides (through
the real worker with a stand-in ``mediapipe`` package; never the real model)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
from fake_mediapipe import install_fake_mediapipe

from h2r.datasets.mediapipe_hands import MediaPipeDetector
from h2r.datasets.video import HandLandmarks, LiftConfig, TwoHandDetector, load_video
from h2r.errors import H2RError

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "hand_clip.npz"
T, H, W, FPS = 3, 48, 80, 10.0
K = np.array([[70.0, 0.0, 39.5], [0.0, 72.0, 23.5], [0.0, 0.0, 1.0]])


def _hands() -> dict[str, np.ndarray]:
    """(T, 21, 3) a real right hand (the example clip) and its mirror image, a left hand, side by side (their
    centres some 1.4 hand sizes apart in the image)."""
    right = np.load(EXAMPLE)["keypoints"][:T]
    right = right - right.mean(axis=(0, 1)) + [0.12, 0.0, 0.6]
    return {"right": right, "left": right * [-1.0, 1.0, 1.0]}


def _pixels(keypoints: np.ndarray) -> np.ndarray:
    return keypoints[..., :2] / keypoints[..., 2:] @ K[:2, :2].T + K[:2, 2]


def _landmarks(keypoints: np.ndarray, missing: tuple[int, ...] = ()) -> HandLandmarks:
    uv, relative = _pixels(keypoints), keypoints - keypoints.mean(axis=1, keepdims=True)
    uv[list(missing)], relative[list(missing)] = np.nan, np.nan
    return HandLandmarks(uv=uv, relative_m=relative)


class FakeTwoHands:
    """Projects known hands; ``missing`` frames per side have no hand; ``one_hand`` answers a plain call."""

    def __init__(self, hands: dict[str, np.ndarray], missing: dict[str, tuple[int, ...]] | None = None) -> None:
        self.hands, self.missing = hands, missing or {}

    def __call__(self, rgb: np.ndarray, side: str) -> HandLandmarks:
        return self.both_hands(rgb)[side]

    def both_hands(self, rgb: np.ndarray) -> dict[str, HandLandmarks]:
        return {side: _landmarks(keypoints, self.missing.get(side, ())) for side, keypoints in self.hands.items()}


def _video(tmp_path) -> Path:
    path = tmp_path / "hands.mp4"
    imageio.mimwrite(str(path), [np.full((H, W, 3), 90, np.uint8)] * T, fps=FPS, codec="libx264",
                     macro_block_size=16)
    return path


def _lift() -> LiftConfig:
    right = _hands()["right"]
    return LiftConfig(hand_size_m=float(np.linalg.norm(right[0, 9] - right[0, 0])))


def test_a_video_with_two_hands_gives_both_with_nan_where_one_is_unseen(tmp_path):
    truth = _hands()
    detector = FakeTwoHands(truth, missing={"left": (1,)})
    assert isinstance(detector, TwoHandDetector)
    clip = load_video(_video(tmp_path), detector, K=K, lift=_lift())
    assert clip.is_bimanual and clip.side == "right" and clip.second_side == "left"
    np.testing.assert_allclose(clip.hands["right"], truth["right"], atol=1e-9)
    np.testing.assert_allclose(clip.hands["left"][[0, 2]], truth["left"][[0, 2]], atol=1e-9)
    assert np.isnan(clip.hands["left"][1]).all()
    first_left = load_video(_video(tmp_path), detector, K=K, side="left", lift=_lift())
    assert first_left.side == "left" and first_left.second_side == "right"
    np.testing.assert_allclose(first_left.keypoints[[0, 2]], truth["left"][[0, 2]], atol=1e-9)


def test_a_one_hand_video_stays_a_one_hand_clip(tmp_path):
    truth = _hands()
    video = _video(tmp_path)
    one_hand_detector = lambda rgb, side: _landmarks(truth[side])
    before = load_video(video, one_hand_detector, K=K, lift=_lift())
    unseen = load_video(video, FakeTwoHands(truth, missing={"left": (0, 1, 2)}), K=K, lift=_lift())
    stray = load_video(video, FakeTwoHands(truth, missing={"left": (0, 1)}), K=K, lift=_lift(),
                       min_second_hand_fraction=0.5)  # the left hand in 1 of 3 frames: a stray detection
    for clip in (before, unseen, stray):
        assert not clip.is_bimanual and clip.side == "right" and clip.hands.keys() == {"right"}
        np.testing.assert_array_equal(clip.keypoints, before.keypoints)


def _flipped(truth: dict[str, np.ndarray], frame: int, sides: dict[str, str | None]) -> dict[str, np.ndarray]:
    """The hands as a detector reports them when, in ``frame``, label ``s`` holds the true hand ``sides[s]``."""
    reported = {side: keypoints.copy() for side, keypoints in truth.items()}
    for label, true_side in sides.items():
        reported[label][frame] = np.nan if true_side is None else truth[true_side][frame]
    return reported


@pytest.mark.parametrize("frame_2, right_2, left_2", [
    ({"right": "right", "left": "right"}, "right", None),  # the right hand reported as both: counted once
    ({"right": None, "left": "right"}, "right", None),  # the lone right hand labelled left: continues the right
    ({"right": "left", "left": "right"}, "right", "left"),  # both labels flipped: swapped back
])
def test_labels_that_break_continuity_are_reassigned(tmp_path, frame_2, right_2, left_2):
    truth = _hands()
    clip = load_video(_video(tmp_path), FakeTwoHands(_flipped(truth, 2, frame_2)), K=K, lift=_lift())
    for side, expected in (("right", right_2), ("left", left_2)):
        np.testing.assert_allclose(clip.hands[side][:2], truth[side][:2], atol=1e-9)
        if expected is None:
            assert np.isnan(clip.hands[side][2]).all()
        else:
            np.testing.assert_allclose(clip.hands[side][2], truth[expected][2], atol=1e-9)


def test_a_lone_hand_far_from_both_tracks_keeps_its_label(tmp_path):
    truth = _hands()
    reported = _flipped(truth, 2, {"right": None, "left": "right"})
    reported["left"][2] += [0.3, 0.0, 0.0]  # far from where either hand was
    clip = load_video(_video(tmp_path), FakeTwoHands(reported), K=K, lift=_lift())
    assert np.isnan(clip.hands["right"][2]).all() and np.isfinite(clip.hands["left"][2]).all()


def test_a_detection_too_small_to_be_a_hand_is_unseen(tmp_path):
    """Landmarks 200 times smaller in one frame lift some 120 m away with the hand-size prior: that frame is NaN
    for that hand, the rest of the clip loads."""
    truth = _hands()
    detector = FakeTwoHands(truth)
    tiny = detector.both_hands(None)
    centre = tiny["left"].uv[1].mean(axis=0)
    tiny["left"].uv[1] = centre + (tiny["left"].uv[1] - centre) / 200.0
    detector.both_hands = lambda rgb: tiny
    clip = load_video(_video(tmp_path), detector, K=K, lift=_lift())
    assert np.isnan(clip.hands["left"][1]).all()
    np.testing.assert_allclose(clip.hands["left"][[0, 2]], truth["left"][[0, 2]], atol=1e-9)


def test_only_the_other_hand_seen_names_the_side_to_use(tmp_path):
    detector = FakeTwoHands(_hands(), missing={"right": (0, 1, 2)})
    with pytest.raises(H2RError, match="no right hand detected in any of its 3 frames; the left hand is seen in "
                                       "3 of them: use --side left"):
        load_video(_video(tmp_path), detector, K=K)


def test_mediapipe_mirrored_labels_become_the_subjects_sides(tmp_path, monkeypatch):
    """The stand-in labels the subject's right hand "Left" and the left "Right", as the real model does on a video
    that is not mirrored; the clip's right hand must be the one labelled "Left"."""
    truth = _hands()
    hands = {}
    for side, label in (("right", "Left"), ("left", "Right")):
        uv = _pixels(truth[side])
        image = np.concatenate([(uv + 0.5) / [W, H], np.zeros((T, 21, 1))], axis=-1)
        world = truth[side] - truth[side].mean(axis=1, keepdims=True)
        if side == "left":
            image[1], world[1] = np.nan, np.nan
        hands[label] = image, world
    install_fake_mediapipe(tmp_path, monkeypatch, hands)
    runs = []
    real_run = subprocess.run
    monkeypatch.setattr(subprocess, "run", lambda *args, **kw: runs.append(args) or real_run(*args, **kw))
    clip = load_video(_video(tmp_path), MediaPipeDetector(python=sys.executable), K=K, lift=_lift())
    assert len(runs) == 1  # one pass of the worker reports both hands
    assert clip.is_bimanual and clip.side == "right"
    np.testing.assert_allclose(clip.hands["right"], truth["right"], atol=1e-6)
    np.testing.assert_allclose(clip.hands["left"][[0, 2]], truth["left"][[0, 2]], atol=1e-6)
    assert np.isnan(clip.hands["left"][1]).all()
