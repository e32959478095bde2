"""A real video through the real MediaPipe Hands (``./bootstrap.sh video``): the example clip's frames written as
an mp4, then ``h2r hands`` and ``h2r convert --no-generate`` with no other set-up step. Skipped, saying why, where
the MediaPipe environment is absent."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from h2r.cli import main
from h2r.datasets.mediapipe_hands import MediaPipeDetector
from h2r.errors import H2RError
from h2r.formats.hand_clip import load_hand_clip
from h2r.formats.trajectory import load_trajectory
from h2r.formats.video import write_mp4

pytestmark = pytest.mark.slow
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "hand_clip.npz"


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    try:
        MediaPipeDetector.from_env()
    except H2RError as exc:
        pytest.skip(f"no MediaPipe environment ({exc})")
    clip = np.load(EXAMPLE)
    path = tmp_path_factory.mktemp("video") / "hand_clip.mp4"
    write_mp4(path, iter(clip["rgb"]), float(clip["fps"]))
    return path


def _pixels(keypoints: np.ndarray, K: np.ndarray) -> np.ndarray:
    return keypoints[..., :2] / keypoints[..., 2:] @ K[:2, :2].T + K[:2, 2]


def test_landmarks_of_the_video_land_on_the_true_hand(video, tmp_path):
    assert main(["hands", str(video), "-o", str(tmp_path / "clip.npz")]) == 0
    detected, truth = load_hand_clip(tmp_path / "clip.npz"), np.load(EXAMPLE)
    error_px = np.linalg.norm(_pixels(detected.keypoints, detected.K) - _pixels(truth["keypoints"], truth["K"]),
                              axis=2)  # (T, 21)
    seen = np.isfinite(error_px).all(axis=1)
    assert seen.sum() >= 60, f"the hand is found in {seen.sum()} of {len(seen)} frames"
    assert np.median(error_px[seen]) < 4.0  # the simulated hand's keypoints sit where MediaPipe puts them


def test_convert_a_video_with_no_other_step(video, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["convert", str(video), "--robot", "panda_inspire", "-o", str(out), "--no-generate"]) == 0, \
        capsys.readouterr().err
    report = json.loads((out / "report.json").read_text())
    assert report["input_format"] == "video" and report["frames"] == 81
    assert load_trajectory(out / "trajectory.npz").q.shape == (81, 13)
    assert report["retarget"]["wrist_pos_err_mm"]["mean"] < 10.0
    assert (out / "composite.mp4").stat().st_size > 0
