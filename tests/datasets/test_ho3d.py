"""HO-3D loader on fixtures with the real v2 / v3 on-disk layout: OpenGL -> OpenCV, joint order, depth."""

from __future__ import annotations

import os
import pickle

import cv2
import numpy as np
import pytest

from h2r.datasets.ho3d import load_ho3d
from h2r.errors import H2RError

H, W = 10, 14
DEPTH_SCALE = 0.00012498664727900177
# HO-3D's joint order (MANO joints, then the five tips) and MediaPipe's, by name
HO3D_NAMES = (["wrist"] + [f"{f}{i}" for f in ("index", "middle", "little", "ring", "thumb") for i in (1, 2, 3)]
              + [f"{f}4" for f in ("thumb", "index", "middle", "ring", "little")])
MEDIAPIPE_NAMES = ["wrist"] + [f"{f}{i}" for f in ("thumb", "index", "middle", "ring", "little")
                               for i in (1, 2, 3, 4)]
CAM = np.array([[617.3, 0.0, 6.5], [0.0, 617.1, 4.5], [0.0, 0.0, 1.0]])


def _opencv_joints(frame: int) -> dict[str, np.ndarray]:
    """Known joints by name in the OpenCV camera frame (metres, z forward)."""
    return {name: np.array([0.01 * i - 0.1, 0.005 * i + 0.002 * frame, 0.5 + 0.001 * i])
            for i, name in enumerate(MEDIAPIPE_NAMES)}


def _write_sequence(root, rgb_suffix: str, annotated=(True, False, True)) -> object:
    sequence = root / "train" / "ABF10"
    for folder in ("rgb", "depth", "meta"):
        (sequence / folder).mkdir(parents=True)
    for frame, has_hand in enumerate(annotated):
        frame_id = f"{frame:04d}"
        joints = _opencv_joints(frame)
        hand_gl = np.array([joints[name] * [1.0, -1.0, -1.0] for name in HO3D_NAMES])  # the hand at -z
        meta = {"handJoints3D": hand_gl if has_hand else None, "camMat": CAM, "objName": "006_mustard_bottle",
                "handBeta": np.zeros(10), "handPose": np.zeros(48), "handTrans": np.zeros(3),
                "objRot": np.zeros((3, 1)) if has_hand else None, "objLabel": 5}
        with open(sequence / "meta" / f"{frame_id}.pkl", "wb") as file:
            pickle.dump(meta, file, protocol=2)
        bgr = np.zeros((H, W, 3), np.uint8)
        bgr[..., 1] = 180  # green in RGB
        cv2.imwrite(str(sequence / "rgb" / f"{frame_id}{rgb_suffix}"), bgr)
        units = np.full((H, W), 4000 + 300 * frame, np.int64)  # 0.5 m + 37.5 mm per frame
        depth_bgr = np.zeros((H, W, 3), np.uint8)
        depth_bgr[..., 2], depth_bgr[..., 1] = units % 256, units // 256
        cv2.imwrite(str(sequence / "depth" / f"{frame_id}.png"), depth_bgr)
    return sequence


@pytest.mark.parametrize("rgb_suffix", [".png", ".jpg"], ids=["v2", "v3"])
def test_loads_opencv_keypoints_in_mediapipe_order(tmp_path, rgb_suffix):
    clip = load_ho3d(_write_sequence(tmp_path, rgb_suffix))
    assert clip.num_frames == 3 and clip.image_size == (H, W) and clip.side == "right"
    for frame in (0, 2):
        expected = np.array([_opencv_joints(frame)[name] for name in MEDIAPIPE_NAMES])
        np.testing.assert_allclose(clip.keypoints[frame], expected, atol=1e-12)
    assert np.isnan(clip.keypoints[1]).all()
    assert (clip.keypoints[[0, 2], :, 2] > 0).all()  # in front of the camera
    np.testing.assert_array_equal(clip.K, CAM)
    np.testing.assert_allclose(clip.depth[:, 0, 0], [(4000 + 300 * f) * DEPTH_SCALE for f in range(3)], rtol=1e-6)
    assert abs(int(clip.rgb[0, ..., 1].mean()) - 180) <= 2 and clip.rgb[0, ..., 0].max() <= 3
    assert clip.hand_mask is None and clip.text == "a right hand manipulates the mustard bottle"


def test_sequences_without_joints_are_one_line_errors(tmp_path):
    sequence = _write_sequence(tmp_path / "a", ".jpg", annotated=(False, False, False))
    with pytest.raises(H2RError, match="no frame has a visible hand"):
        load_ho3d(sequence)
    sequence = _write_sequence(tmp_path / "b", ".jpg")
    for frame_id in ("0000", "0001", "0002"):  # the evaluation split: the root joint only
        with open(sequence / "meta" / f"{frame_id}.pkl", "wb") as file:
            pickle.dump({"handJoints3D": np.array([0.0, 0.0, -0.5]), "camMat": CAM}, file, protocol=2)
    with pytest.raises(H2RError, match="evaluation split"):
        load_ho3d(sequence)


class _Exploit:
    def __reduce__(self):
        return os.system, ("echo owned",)


def test_meta_pickles_with_code_are_refused(tmp_path):
    sequence = _write_sequence(tmp_path, ".jpg")
    with open(sequence / "meta" / "0001.pkl", "wb") as file:
        pickle.dump({"handJoints3D": _Exploit()}, file)
    with pytest.raises(H2RError, match="0001.pkl: not a readable HO-3D meta file .*refusing"):
        load_ho3d(sequence)
