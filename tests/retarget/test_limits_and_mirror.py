"""Hard limits on adversarial clips, NaN bridging, and left/right mirror symmetry."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.errors import RetargetError
from retarget.hand_frame import FLIP_Y, palm_poses
from retarget.placement import pose_from_xyz_rpy
from retarget.retargeter import Retargeter
from retarget.spec import RetargetConfig
from retarget.synthetic import keypoints_from_robot

FPS = 16.0
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])


@pytest.fixture(scope="module")
def retargeter(panda_allegro_model):
    return Retargeter(*panda_allegro_model, RetargetConfig())


@pytest.fixture
def clip(retargeter, smooth_qs):
    q = smooth_qs(retargeter.spec, 16, FPS, 3)
    return keypoints_from_robot(retargeter.kin, retargeter.spec, q, T_CAM_BASE, "right", scale=1.6)


def assert_within_limits(q: np.ndarray, spec, fps: float = FPS) -> None:
    assert np.isfinite(q).all()
    assert (q >= spec.q_lower).all() and (q <= spec.q_upper).all()
    step = np.abs(np.diff(q, axis=0))
    assert (step <= spec.v_max / fps * (1 + 1e-6) + 1e-9).all()


def adversarial_clips(clip: np.ndarray) -> dict[str, np.ndarray]:
    far = clip + np.array([3.0, 0.0, 2.0])  # far out of the arm's reach
    flipping = clip.copy()
    wrist = flipping[1::2, [0]]
    flipping[1::2] = wrist + (flipping[1::2] - wrist) * np.array([-1.0, -1.0, 1.0])  # palm flips each frame
    gap = clip.copy()
    gap[3:13] = np.nan  # a run of 10 unseen frames
    curled = clip.copy()
    curled[:, 4:21] = clip[:, [0]] + 3.0 * (clip[:, 4:21] - clip[:, [0]])  # fingers far longer than the robot's
    return {"far": far, "flipping": flipping, "gap": gap, "curled": curled, "single": clip[:1], "two": clip[:2]}


@pytest.mark.parametrize("mode", ["trajectory", "per-frame"])
def test_limits_hold_on_adversarial_clips(retargeter, clip, mode):
    for name, keypoints in adversarial_clips(clip).items():
        result = retargeter.retarget(keypoints, FPS, "right", T_cam_base=T_CAM_BASE, mode=mode)
        assert result.q.shape == (len(keypoints), retargeter.spec.nq), name
        assert_within_limits(result.q, retargeter.spec)
        assert result.report["joint_limit_violations"] == 0 and result.report["velocity_limit_violations"] == 0
    far = retargeter.retarget(adversarial_clips(clip)["far"], FPS, "right", T_cam_base=T_CAM_BASE, mode=mode)
    assert far.report["unreachable_frames"] == len(clip) and any("reach" in w for w in far.report["warnings"])


def test_nan_run_is_bridged_smoothly(retargeter, clip):
    gap = adversarial_clips(clip)["gap"]
    result = retargeter.retarget(gap, FPS, "right", T_cam_base=T_CAM_BASE)
    assert result.report["visible_frames"] == len(clip) - 10
    assert any("no hand" in w for w in result.report["warnings"])
    accel = np.abs(np.diff(result.q[2:14], n=2, axis=0)).max()
    assert accel < 0.05, "a bridged gap is a smooth curve, not a jump"


def test_automatic_placement_reaches_the_clip(retargeter, clip):
    result = retargeter.retarget(clip, FPS, "right")
    assert result.report["unreachable_frames"] == 0
    assert result.report["wrist_pos_err_mm"]["mean"] < 5.0
    assert np.allclose(result.T_cam_base[:3, 2], [0.0, -1.0, 0.0]), "the base stands upright in the camera"


def test_left_clip_on_a_right_robot_acts_in_place_with_mirrored_fingers(retargeter, clip):
    """A left hand drives the right robot hand where the hand is, its fingers mirrored: a left hand made from the
    right clip by mirroring each frame's keypoints in its own palm plane (same wrist, same palm pose) gives the
    right clip's solve. (Mirroring the whole motion across the image, as before, puts the wrist elsewhere.)"""
    T_cam_palm, _ = palm_poses(clip, "right")
    R, wrist = T_cam_palm[:, :3, :3], clip[:, [0]]  # (T, 3, 3), (T, 1, 3)
    local = np.einsum("tji,tkj->tki", R, clip - wrist)  # (T, 21, 3) in the palm frame
    left = wrist + np.einsum("tij,tkj->tki", R, local @ FLIP_Y)
    result = retargeter.retarget(left, FPS, "left", T_cam_base=T_CAM_BASE)
    direct = retargeter.retarget(clip, FPS, "right", T_cam_base=T_CAM_BASE)
    assert any("in place" in w for w in result.report["warnings"])
    assert result.report["hand_scale"]["value"] == direct.report["hand_scale"]["value"]
    assert np.abs(result.q - direct.q).max() < 1e-3


@pytest.mark.parametrize("keypoints, message", [
    (np.zeros((4, 20, 3)), "shape"),
    (np.zeros((0, 21, 3)), "no frames"),
    (np.full((4, 21, 3), np.nan), "never seen"),
    (np.full((4, 21, 3), 500.0), "millimetres"),
])
def test_bad_keypoints_raise_one_line_errors(retargeter, keypoints, message):
    with pytest.raises(RetargetError, match=message) as info:
        retargeter.retarget(keypoints, FPS, "right")
    assert "\n" not in str(info.value)


def test_unknown_side_and_mode_list_the_choices(retargeter, clip):
    with pytest.raises(RetargetError, match="'right' or 'left'"):
        retargeter.retarget(clip, FPS, "middle")
    with pytest.raises(RetargetError, match="trajectory, per-frame"):
        retargeter.retarget(clip, FPS, "right", mode="fast")


def test_self_collision_term_keeps_fingers_apart(panda_allegro_model, smooth_qs):
    from retarget.objective import collision_pairs

    model, spec = panda_allegro_model
    plain = Retargeter(model, spec, RetargetConfig())
    q = smooth_qs(spec, 6, FPS, 5)
    keypoints = keypoints_from_robot(plain.kin, spec, q, T_CAM_BASE, "right", scale=1.6)
    crossed = keypoints.copy()
    crossed[:, [8, 12]] = (keypoints[:, [8, 12]] + keypoints[:, [12, 8]]) / 2  # index and middle tips meet
    radius = 0.01
    guarded = Retargeter(model, spec, RetargetConfig(self_collision=1e6, collision_radius_m=radius))
    pairs = collision_pairs(spec)
    frames = list(spec.fingertip_frames) + list(spec.intermediate_frames)
    index, middle = spec.fingertip_keypoints.index(8), spec.fingertip_keypoints.index(12)
    assert (index, middle) in pairs and (0, index) not in pairs  # thumb tip–index tip pinches
    distances = {}
    for name, retargeter in (("plain", plain), ("guarded", guarded)):
        result = retargeter.retarget(crossed, FPS, "right", T_cam_base=T_CAM_BASE)
        tip = retargeter.kin.frame_position
        gaps = [np.linalg.norm(np.array(tip(frames[index])(qt)) - np.array(tip(frames[middle])(qt))) for qt in result.q]
        distances[name] = min(gaps)
    assert distances["plain"] < 2 * radius - 0.005
    assert distances["guarded"] > 2 * radius - 0.002
