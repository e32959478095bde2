"""The hand-clip format: round trip, depth storage and every validation error."""

from __future__ import annotations

import numpy as np
import pytest

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip, depth_to_mm, load_hand_clip, save_hand_clip

T, H, W = 3, 6, 8
K = np.array([[50.0, 0.0, 4.0], [0.0, 50.0, 3.0], [0.0, 0.0, 1.0]])


def _clip_arrays(rng: np.random.Generator) -> dict:
    keypoints = rng.uniform(-0.1, 0.1, (T, 21, 3)) + np.array([0.0, 0.0, 0.5])
    keypoints[1] = np.nan  # an unseen frame
    depth = rng.uniform(0.3, 1.2, (T, H, W)).astype(np.float32)
    depth[0, 0, 0] = 0.0
    poses = np.repeat(np.eye(4)[None], T, axis=0)
    poses[:, :3, 3] = rng.normal(size=(T, 3))
    return dict(keypoints=keypoints, fps=16.0, K=K, image_size=(H, W),
                rgb=rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8), depth=depth,
                hand_mask=rng.random((T, H, W)) > 0.5, side="left", T_world_cam=poses,
                text="a hand lifts a mug")


def _write(path, **arrays) -> None:
    np.savez(path, **arrays)


def _minimal(**override) -> dict:
    arrays = dict(keypoints=np.full((2, 21, 3), 0.4), fps=np.float64(16), K=K,
                  image_size=np.array([H, W]))
    arrays.update(override)
    return arrays


def test_round_trip_keeps_every_field(tmp_path):
    original = HandClip(**_clip_arrays(np.random.default_rng(0)))
    save_hand_clip(tmp_path / "clip.npz", original)
    loaded = load_hand_clip(tmp_path / "clip.npz")
    np.testing.assert_array_equal(loaded.keypoints, original.keypoints)
    np.testing.assert_array_equal(loaded.rgb, original.rgb)
    np.testing.assert_array_equal(loaded.hand_mask, original.hand_mask)
    np.testing.assert_array_equal(loaded.T_world_cam, original.T_world_cam)
    np.testing.assert_array_equal(loaded.K, K)
    assert loaded.depth.dtype == np.float32
    np.testing.assert_allclose(loaded.depth, original.depth, atol=0.5e-3 + 1e-6)
    assert loaded.depth[0, 0, 0] == 0.0
    assert (loaded.fps, loaded.image_size, loaded.side, loaded.text) == (16.0, (H, W), "left",
                                                                       "a hand lifts a mug")
    assert loaded.visible.tolist() == [True, False, True]


def test_depth_is_stored_as_uint16_millimetres(tmp_path):
    save_hand_clip(tmp_path / "clip.npz", HandClip(**_clip_arrays(np.random.default_rng(1))))
    with np.load(tmp_path / "clip.npz") as data:
        assert "depth" not in data.files and data["depth_mm"].dtype == np.uint16
    depth_mm = depth_to_mm(np.array([0.0012344, np.nan, -1.0, 70.0, 65.535], dtype=np.float32))
    assert depth_mm.tolist() == [1, 0, 0, 0, 65535]


def test_minimal_file_gets_defaults_and_float_depth(tmp_path):
    depth = np.full((2, H, W), 0.75, dtype=np.float32)
    depth[0, 0, 0] = np.nan
    _write(tmp_path / "c.npz", **_minimal(depth=depth))
    clip = load_hand_clip(tmp_path / "c.npz")
    assert clip.side == "right" and clip.text == "" and clip.rgb is None
    np.testing.assert_array_equal(clip.T_world_cam, np.repeat(np.eye(4)[None], 2, axis=0))
    assert clip.depth[0, 0, 0] == 0.0 and clip.depth[1, 0, 0] == np.float32(0.75)


@pytest.mark.parametrize("override, message", [
    (dict(keypoints=np.zeros((2, 20, 3))), "shape (T, 21, 3)"),
    (dict(keypoints=np.zeros((0, 21, 3))), "empty"),
    (dict(keypoints=np.full((2, 21, 3), np.nan)), "no frame has a visible hand"),
    (dict(keypoints=np.full((2, 21, 3), np.inf)), "infinite"),
    (dict(keypoints=np.full((2, 21, 3), 400.0)), "millimetres"),
    (dict(side=np.array("both")), "valid sides: right, left"),
    (dict(K=np.eye(4)), "3x3"),
    (dict(K=np.diag([-50.0, 50.0, 1.0])), "positive focal"),
    (dict(fps=np.float64(0)), "fps"),
    (dict(image_size=np.array([H, W, 3])), "image_size"),
    (dict(rgb=np.zeros((2, H + 1, W, 3), np.uint8)), "rgb must have shape (2, 6, 8, 3)"),
    (dict(rgb=np.zeros((2, H, W, 3), np.float32)), "rgb must be uint8"),
    (dict(hand_mask=np.zeros((2, H, W - 1), bool)), "hand_mask must have shape"),
    (dict(depth_mm=np.zeros((3, H, W), np.uint16)), "depth must have shape"),
    (dict(depth_mm=np.zeros((2, H, W), np.int32)), "uint16"),
    (dict(T_world_cam=np.zeros((2, 4, 4))), "T_world_cam"),
])
def test_invalid_clip_is_a_one_line_error(tmp_path, override, message):
    _write(tmp_path / "bad.npz", **_minimal(**override))
    with pytest.raises(H2RError) as info:
        load_hand_clip(tmp_path / "bad.npz")
    assert message in str(info.value) and "\n" not in str(info.value)
    assert str(tmp_path / "bad.npz") in str(info.value)


def test_missing_keys_pickles_and_garbage_are_refused(tmp_path):
    _write(tmp_path / "other.npz", video=np.zeros(3))
    with pytest.raises(H2RError, match="missing keypoints, fps, K, image_size"):
        load_hand_clip(tmp_path / "other.npz")
    np.savez(tmp_path / "pickled.npz", **_minimal(text=np.array([{"a": 1}], dtype=object)))
    with pytest.raises(H2RError, match="pickled"):
        load_hand_clip(tmp_path / "pickled.npz")
    (tmp_path / "garbage.npz").write_bytes(b"not a zip")
    with pytest.raises(H2RError, match="garbage.npz: "):
        load_hand_clip(tmp_path / "garbage.npz")


def test_constructor_validates_too():
    with pytest.raises(H2RError, match="valid sides"):
        HandClip(keypoints=np.full((1, 21, 3), 0.5), fps=16, K=K, image_size=(H, W), side="middle")
