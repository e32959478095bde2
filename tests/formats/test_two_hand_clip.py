"""Two-hand clips: the optional second hand's round trip, one-hand picks and every validation error."""

from __future__ import annotations

import numpy as np
import pytest

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip, load_hand_clip, save_hand_clip

T = 4
K = np.array([[50.0, 0.0, 4.0], [0.0, 50.0, 3.0], [0.0, 0.0, 1.0]])


def _hands(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    right = rng.uniform(-0.1, 0.1, (T, 21, 3)) + np.array([0.1, 0.0, 0.5])
    left = rng.uniform(-0.1, 0.1, (T, 21, 3)) + np.array([-0.1, 0.0, 0.5])
    right[1] = np.nan  # the right hand unseen in frame 1, the left in frames 2 and 3
    left[2:] = np.nan
    return right, left


def _clip(**override) -> HandClip:
    right, left = _hands(np.random.default_rng(0))
    fields = dict(keypoints=right, fps=30.0, K=K, image_size=(6, 8), side="right", second_keypoints=left)
    fields.update(override)
    return HandClip(**fields)


def test_second_hand_round_trips_and_defaults_to_the_other_side(tmp_path):
    clip = _clip()
    assert clip.is_bimanual and clip.second_side == "left"
    save_hand_clip(tmp_path / "two.npz", clip)
    loaded = load_hand_clip(tmp_path / "two.npz")
    assert loaded.is_bimanual and (loaded.side, loaded.second_side) == ("right", "left")
    np.testing.assert_array_equal(loaded.keypoints, clip.keypoints)
    np.testing.assert_array_equal(loaded.second_keypoints, clip.second_keypoints)
    assert list(loaded.hands) == ["right", "left"]
    np.testing.assert_array_equal(loaded.hands["left"], clip.second_keypoints)


def test_one_hand_clips_write_no_second_hand_arrays(tmp_path):
    clip = _clip(second_keypoints=None)
    assert not clip.is_bimanual and clip.second_side is None and list(clip.hands) == ["right"]
    save_hand_clip(tmp_path / "one.npz", clip)
    with np.load(tmp_path / "one.npz") as data:
        assert not {"second_keypoints", "second_side"} & set(data.files)
    assert not load_hand_clip(tmp_path / "one.npz").is_bimanual


def test_one_hand_picks_either_side():
    clip = _clip()
    left = clip.one_hand("left")
    assert (left.side, left.is_bimanual) == ("left", False)
    np.testing.assert_array_equal(left.keypoints, clip.second_keypoints)
    np.testing.assert_array_equal(clip.one_hand("right").keypoints, clip.keypoints)


def test_a_hand_unseen_in_every_frame_is_allowed_if_the_other_is_seen():
    right, left = _hands(np.random.default_rng(1))
    clip = _clip(keypoints=np.full_like(right, np.nan), second_keypoints=left)
    with pytest.raises(H2RError, match="right hand is never seen; pick the other"):
        clip.one_hand("right")
    with pytest.raises(H2RError, match="no frame has a visible hand"):
        _clip(keypoints=np.full_like(right, np.nan), second_keypoints=np.full_like(left, np.nan))


@pytest.mark.parametrize("override, message", [
    (dict(second_side="right"), r"both hands are right; a two-hand clip holds a right and a left hand"),
    (dict(side="left", second_side="left"), r"both hands are left"),
    (dict(second_keypoints=np.full((T + 1, 21, 3), 0.4)), r"second_keypoints have 5 frames but keypoints 4"),
    (dict(second_keypoints=np.full((T, 20, 3), 0.4)), r"second_keypoints must have shape \(T, 21, 3\)"),
    (dict(second_keypoints=np.full((T, 21, 3), 400.0)), r"second_keypoints coordinates reach 400.0.*millimetres"),
    (dict(second_keypoints=np.full((T, 21, 3), -0.4)), r"second_keypoints at or behind the camera"),
    (dict(second_keypoints=None, second_side="left"), r"second_side is given without second_keypoints"),
    (dict(second_side="up"), r"unknown hand side 'up'"),
])
def test_inconsistent_two_hand_data_gets_one_line(override, message):
    with pytest.raises(H2RError, match=message) as info:
        _clip(**override)
    assert "\n" not in str(info.value)


def test_load_refuses_second_side_alone_and_names_the_file(tmp_path):
    path = tmp_path / "bad.npz"
    np.savez(path, keypoints=np.full((2, 21, 3), 0.4), fps=np.float64(30), K=K, image_size=np.array([6, 8]),
             second_side=np.array("left"))
    with pytest.raises(H2RError, match=r"bad.npz: second_side is given without second_keypoints"):
        load_hand_clip(path)
    np.savez(path, keypoints=np.full((2, 21, 3), 0.4), fps=np.float64(30), K=K, image_size=np.array([6, 8]),
             second_keypoints=np.full((3, 21, 3), 0.4))
    with pytest.raises(H2RError, match=r"bad.npz: second_keypoints have 3 frames but keypoints 2"):
        load_hand_clip(path)
