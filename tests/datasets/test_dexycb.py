"""DexYCB loader on a fixture with the real on-disk layout (tiny images, 3 frames)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from h2r.datasets.dexycb import load_dexycb
from h2r.errors import H2RError

SERIAL = "932122060861"
H, W = 12, 16


def _joints(frame: int) -> np.ndarray:
    """Distinct known joints (21, 3) in metres, camera frame."""
    return (np.arange(63, dtype=np.float32).reshape(21, 3) * 0.001
            + np.array([0.01 * frame, -0.02, 0.6], dtype=np.float32))


def _write_sequence(root, num_frames: int = 3, no_hand: tuple[int, ...] = (1,)) -> object:
    sequence = root / "20200709-subject-01" / "20200709_141841"
    camera = sequence / SERIAL
    camera.mkdir(parents=True)
    (sequence / "meta.yml").write_text(
        f"serials: ['{SERIAL}', '836212060125']\nnum_frames: {num_frames}\nextrinsics: '20200702_151821'\n"
        "ycb_ids: [3, 5, 16]\nycb_grasp_ind: 1\nmano_sides: ['left']\n"
        "mano_calib: ['20200709_140042_subject-01_left']\n")
    (root / "calibration" / "intrinsics").mkdir(parents=True)
    (root / "calibration" / "intrinsics" / f"{SERIAL}_640x480.yml").write_text(
        "color: {fx: 612.5, fy: 611.0, ppx: 7.25, ppy: 5.5}\n"
        "depth: {fx: 380.0, fy: 380.0, ppx: 320.0, ppy: 240.0}\n")
    (root / "calibration" / "extrinsics_20200702_151821").mkdir(parents=True)
    (root / "calibration" / "extrinsics_20200702_151821" / "extrinsics.yml").write_text(
        "extrinsics:\n"
        f"  '{SERIAL}': !!python/tuple [0.0, -1.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.2, 0.0, 0.0, 1.0, 0.3]\n"
        "  '836212060125': [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]\n"
        "  apriltag: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]\n"
        "master: '836212060125'\n")
    for frame in range(num_frames):
        bgr = np.zeros((H, W, 3), np.uint8)
        bgr[..., 2] = 200  # red in RGB
        cv2.imwrite(str(camera / f"color_{frame:06d}.jpg"), bgr)
        depth_mm = np.full((H, W), 600 + frame, np.uint16)
        depth_mm[0, 0] = 0
        cv2.imwrite(str(camera / f"aligned_depth_to_color_{frame:06d}.png"), depth_mm)
        seg = np.zeros((H, W), np.uint8)
        seg[2:5, 3:7] = 255
        seg[8:, 8:] = 5  # the mustard bottle
        joints = np.full((1, 21, 3), -1, np.float32) if frame in no_hand else _joints(frame)[None]
        np.savez(camera / f"labels_{frame:06d}.npz", seg=seg, joint_3d=joints,
                 joint_2d=np.full((1, 21, 2), -1, np.float32),
                 pose_y=np.zeros((3, 3, 4), np.float32), pose_m=np.zeros((1, 51), np.float32))
    return camera


def test_loads_keypoints_depth_mask_and_calibration_exactly(tmp_path):
    clip = load_dexycb(_write_sequence(tmp_path))
    assert clip.num_frames == 3 and clip.image_size == (H, W) and clip.fps == 30.0
    np.testing.assert_array_equal(clip.keypoints[0], _joints(0).astype(np.float64))
    np.testing.assert_array_equal(clip.keypoints[2], _joints(2).astype(np.float64))
    assert np.isnan(clip.keypoints[1]).all()  # joint_3d all -1: no hand
    np.testing.assert_allclose(clip.keypoints[2, 8], [0.02 + 0.024, -0.02 + 0.025, 0.6 + 0.026], atol=1e-7)
    np.testing.assert_array_equal(clip.K, [[612.5, 0, 7.25], [0, 611.0, 5.5], [0, 0, 1]])
    assert clip.depth.dtype == np.float32
    assert clip.depth[2, 3, 3] == np.float32(0.602) and clip.depth[0, 0, 0] == 0.0
    assert clip.hand_mask.sum() == 3 * 12 and clip.hand_mask[:, 2:5, 3:7].all()
    assert abs(int(clip.rgb[0, ..., 0].mean()) - 200) <= 2 and clip.rgb[0, ..., 2].max() <= 3  # RGB order
    expected_pose = np.array([[0, -1, 0, 0.1], [1, 0, 0, 0.2], [0, 0, 1, 0.3], [0, 0, 0, 1.0]])
    np.testing.assert_array_equal(clip.T_world_cam, np.repeat(expected_pose[None], 3, axis=0))
    assert clip.side == "left" and clip.text == "a left hand grasps and lifts the mustard bottle"


def test_sequence_without_a_visible_hand_is_a_one_line_error(tmp_path):
    camera = _write_sequence(tmp_path, num_frames=2, no_hand=(0, 1))
    with pytest.raises(H2RError, match="no frame has a visible hand") as info:
        load_dexycb(camera)
    assert SERIAL in str(info.value) and "\n" not in str(info.value)


def test_missing_files_are_one_line_errors(tmp_path):
    camera = _write_sequence(tmp_path)
    (camera / "aligned_depth_to_color_000001.png").unlink()
    with pytest.raises(H2RError, match="aligned_depth_to_color_000001.png: missing"):
        load_dexycb(camera)
    with pytest.raises(H2RError, match="not a DexYCB camera folder"):
        load_dexycb(camera.parent)
