"""Format detection for hand data: each format, and a one-line error naming them all otherwise."""

from __future__ import annotations

import numpy as np
import pytest
from test_dexycb import _write_sequence as write_dexycb
from test_ho3d import _write_sequence as write_ho3d
from test_video_loader import FakeDetector, _true_keypoints, _write_video

from h2r.datasets.detect import detect_format, load_hand_data
from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip, save_hand_clip


def test_each_format_is_detected_and_loaded(tmp_path, monkeypatch):
    clip = HandClip(keypoints=np.full((2, 21, 3), 0.4), fps=16, K=np.diag([50.0, 50.0, 1.0]), image_size=(4, 6))
    save_hand_clip(tmp_path / "clip.npz", clip)
    dexycb = write_dexycb(tmp_path / "dexycb")
    ho3d = write_ho3d(tmp_path / "ho3d", ".jpg")
    _write_video(tmp_path / "hand.MP4")
    assert [detect_format(p) for p in (tmp_path / "clip.npz", dexycb, ho3d, tmp_path / "hand.MP4")] == [
        "hand_clip", "dexycb", "ho3d", "video"]
    kind, loaded = load_hand_data(tmp_path / "clip.npz")
    assert kind == "hand_clip" and loaded.num_frames == 2
    assert load_hand_data(dexycb)[0] == "dexycb" and load_hand_data(ho3d)[1].num_frames == 3
    kind, from_video = load_hand_data(tmp_path / "hand.MP4", detector=FakeDetector(_true_keypoints()))
    assert kind == "video" and from_video.num_frames == 3
    monkeypatch.delenv("H2R_MEDIAPIPE_PYTHON", raising=False)
    monkeypatch.setattr("h2r.datasets.mediapipe_hands.DEFAULT_PYTHON", tmp_path / "absent")  # no ./bootstrap.sh video
    with pytest.raises(H2RError, match="H2R_MEDIAPIPE_PYTHON"):
        load_hand_data(tmp_path / "hand.MP4")


def test_unknown_inputs_are_one_line_errors_listing_the_formats(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "notes.txt").write_text("hello")
    for path in (tmp_path / "empty", tmp_path / "notes.txt"):
        with pytest.raises(H2RError) as info:
            detect_format(path)
        message = str(info.value)
        assert "\n" not in message and "not a known hand-data format" in message
        assert all(name in message for name in ("hand clip .npz", "DexYCB", "HO-3D", ".mp4"))
    with pytest.raises(H2RError, match="no such file or directory"):
        detect_format(tmp_path / "missing.npz")
    (tmp_path / "bad.npz").write_bytes(b"garbage")
    with pytest.raises(H2RError, match="bad.npz"):
        load_hand_data(tmp_path / "bad.npz")
