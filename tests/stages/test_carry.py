"""h2r.stages.carry: an object the end effector lifts is carried with it until put down; one it only brushes stays
put; the heights come from the end-effector depth through the robot base's pose."""

from __future__ import annotations

import numpy as np

from h2r.formats.streams import StreamsBundle
from h2r.formats.trajectory import Trajectory
from h2r.stages.carry import Carry, carry_bundle, carry_video

FRAMES, SIZE = 12, 40
FOCAL_PX = 40.0
K = np.array([[FOCAL_PX, 0, SIZE / 2], [0, FOCAL_PX, SIZE / 2], [0, 0, 1]])


def _scene() -> tuple[np.ndarray, np.ndarray]:
    static = np.full((SIZE, SIZE, 3), 200, np.uint8)
    static[14:20, 10:16] = (200, 30, 30)
    static[16:18, 10:16] = 200  # a stripe of the table's colour across it: the object is what stands, not a colour
    scene = np.full((SIZE, SIZE), 1.0, np.float32)  # the table, facing the camera 1 m away
    scene[14:20, 10:16] = 0.95  # a box 5 cm tall
    scene[30:40, 30:40] = 0.5  # a tall one out of reach
    return static, scene


def _red_row(frame: np.ndarray) -> float:
    """Mean row of the red object's pixels."""
    return float(np.argwhere((frame[..., 0] > 150) & (frame[..., 1] < 80))[:, 0].mean())


def _lift_and_put_down() -> tuple[np.ndarray, np.ndarray]:
    """End-effector depth (T, H, W) and height (T,): touches the object's top at t = 1, lifts it 3 px (2 cm) per
    frame until t = 4, puts it down at t = 5 (back to the grasp height), goes away from t = 9."""
    eef, height = np.zeros((FRAMES, SIZE, SIZE), np.float32), np.zeros(FRAMES)
    for t in range(1, FRAMES):
        lift = 3 * (min(t, 4) - 1)
        rows, cols = (slice(11 - lift, 14 - lift), slice(11, 15)) if t < 9 else (slice(0, 3), slice(30, 34))
        eef[t, rows, cols] = 0.96 if t <= 4 else 0.5
        height[t] = 0.02 * (min(t, 4) - 1) if t <= 4 else 0.2 * (t >= 9)
    return eef, height


def test_a_lifted_object_moves_with_the_end_effector_until_put_down():
    static, scene = _scene()
    eef, height = _lift_and_put_down()
    out, carry = carry_video(static[None], scene[None], eef, K, height)
    assert (out[0] == static).all()
    assert _red_row(out[4]) == _red_row(static) - 9  # carried 9 px up with the end effector
    assert _red_row(out[11]) == _red_row(out[4])  # left where it was put down
    assert not (out[4][17:20, 10:16, 1] < 80).any()  # its old place shows no object
    assert carry == Carry(start=1, end=6, object_px=36, offset_px=(0.0, -9.0))  # the stripe went with it


def test_an_object_touched_but_not_lifted_stays_put():
    static, scene = _scene()
    eef, height = np.zeros((FRAMES, SIZE, SIZE), np.float32), np.zeros(FRAMES)
    for t in range(1, 4):  # touches the object's side and slides 2 px per frame, at one height, then leaves
        eef[t, 15:19, 7 + 2 * t:10 + 2 * t] = 0.96
    out, carry = carry_video(static[None], scene[None], eef, K, height)
    assert (out == static).all()
    assert carry.start is None


def test_carry_bundle_measures_height_along_the_base_z_axis():
    """A camera whose image rows point down the base's z axis: moving up the image is rising, so the object is
    carried, and put down where the hand comes back to the grasp height; with the base's z axis along the image
    rows the same motion is a descent that lets go: no carry."""
    static, scene = _scene()
    eef = np.zeros((FRAMES, SIZE, SIZE), np.float32)
    for t, up_px in enumerate([None, 0, 3, 6, 9, 6, 3, 0, None, None, None, None]):  # 3 px at 0.96 m: 7 cm
        if up_px is not None:
            eef[t, 11 - up_px:14 - up_px, 11 + up_px:15 + up_px] = 0.96  # up and to the right, then down
    bundle = StreamsBundle(static_rgb=static[None], scene_depth=scene[None],
                           robot_rgb=np.zeros((FRAMES, SIZE, SIZE, 3), np.uint8), robot_depth=eef, eef_depth=eef,
                           robot_seg=np.where(eef > 0, 0, -1).astype(np.int16), meta={"K": K.tolist(), "camera": "fixed"})
    carried = {}
    for sign in (1, -1):  # base z = -sign * camera y
        T_base_cam = np.eye(4)
        T_base_cam[:3, :3] = [[1, 0, 0], [0, 0, sign], [0, -sign, 0]]
        trajectory = Trajectory(np.zeros((FRAMES, 1)), ("j",), 10.0, "test", np.linalg.inv(T_base_cam))
        out, carry = carry_bundle(bundle, trajectory)
        assert out.static_rgb.shape == (FRAMES, SIZE, SIZE, 3) and out.eef_depth is bundle.eef_depth
        carried[sign] = carry, out.static_rgb
    carry, frames = carried[1]
    assert carry == Carry(start=1, end=8, object_px=36, offset_px=(0.0, 0.0))  # put down at t = 7, in place
    assert _red_row(frames[4]) == _red_row(static) - 9 and _red_row(frames[11]) == _red_row(static)
    assert carried[-1][0].start is None and (carried[-1][1] == static).all()
