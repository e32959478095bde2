"""h2r.stages.carry: an object the end effector lifts is carried with it until put down; one it pushes along the table
goes on ahead of it and stays where pushed to; one it only brushes stays put; the heights come from the end-effector
depth through the robot base's pose."""

from __future__ import annotations

import numpy as np

from h2r.formats.streams import StreamsBundle
from h2r.formats.trajectory import Trajectory
from h2r.stages.carry import PUSH_SPEED_M, Carry, carry_bundle, carry_video, push_step

FRAMES, SIZE = 12, 40
FOCAL_PX = 40.0
K = np.array([[FOCAL_PX, 0, SIZE / 2], [0, FOCAL_PX, SIZE / 2], [0, 0, 1]])


def _T_cam_base(R_base_cam: list, t_base_cam: tuple = (0.0, 0.0, 0.0)) -> np.ndarray:
    T_base_cam = np.eye(4)
    T_base_cam[:3, :3], T_base_cam[:3, 3] = R_base_cam, t_base_cam
    return np.linalg.inv(T_base_cam)


SIDE = _T_cam_base([[1, 0, 0], [0, 0, 1], [0, -1, 0]])  # image rows point down the base's z axis
TOP_DOWN = _T_cam_base([[1, 0, 0], [0, -1, 0], [0, 0, -1]], (0.0, 0.0, 1.0))  # 1 m above the table, looking down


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


def _lift_and_put_down() -> np.ndarray:
    """End-effector depth (T, H, W), seen from the side (`SIDE`): touches the object's top at t = 1, lifts it 3 px
    (7 cm) per frame until t = 4, where nearer the camera it is back at the grasp height from t = 5 (puts it down),
    goes away from t = 9."""
    eef = np.zeros((FRAMES, SIZE, SIZE), np.float32)
    for t in range(1, FRAMES):
        lift = 3 * (min(t, 4) - 1)
        rows, cols = (slice(11 - lift, 14 - lift), slice(11, 15)) if t < 9 else (slice(0, 3), slice(30, 34))
        eef[t, rows, cols] = 0.96 if t <= 4 else 0.44
    return eef


def test_a_lifted_object_moves_with_the_end_effector_until_put_down():
    static, scene = _scene()
    out, carry = carry_video(static[None], scene[None], _lift_and_put_down(), K, SIDE)
    assert (out[0] == static).all()
    assert _red_row(out[4]) == _red_row(static) - 9  # carried 9 px up with the end effector
    assert _red_row(out[11]) == _red_row(out[4])  # left where it was put down
    assert not (out[4][17:20, 10:16, 1] < 80).any()  # its old place shows no object
    assert carry == Carry(start=1, end=6, object_px=36, offset_px=(0.0, -9.0))  # the stripe went with it


def _slide(depth_m: float) -> np.ndarray:
    """End-effector depth (T, H, W) seen from above (`TOP_DOWN`): from t = 1 to 6 a block at ``depth_m`` slides
    right 2 px (5 cm) per frame across the object's rows, from left of it into it, then goes out of view."""
    eef = np.zeros((FRAMES, SIZE, SIZE), np.float32)
    for t in range(1, 7):
        eef[t, 15:19, 2 + 2 * t:5 + 2 * t] = depth_m
    return eef


def _red_column(frame: np.ndarray) -> float:
    return float(np.argwhere((frame[..., 0] > 150) & (frame[..., 1] < 80))[:, 1].mean())


def test_an_object_pushed_along_the_table_goes_on_ahead_of_the_end_effector_and_stays():
    static, scene = _scene()
    eef = _slide(0.97)  # 3 cm above the table: below the box's top (5 cm)
    out, carry = carry_video(static[None], scene[None], eef, K, TOP_DOWN)
    assert carry.pushed and carry.start is not None and carry.offset_px[0] > 2 and abs(carry.offset_px[1]) < 0.5
    leading = [np.flatnonzero(eef[t].any(axis=0)).max() for t in range(1, 7)]
    for t in range(1, 7):  # the object's left side stays ahead of the end effector's leading edge, or no push yet
        left = np.argwhere((out[t][..., 0] > 150) & (out[t][..., 1] < 80))[:, 1].min()
        assert left >= min(leading[t - 1], 10)
    assert _red_column(out[-1]) == _red_column(out[6]) > _red_column(static) + 2  # left where pushed to
    assert (out[0] == static).all()


def test_an_object_brushed_over_its_top_or_touched_without_moving_along_stays_put():
    static, scene = _scene()
    touch = np.zeros((FRAMES, SIZE, SIZE), np.float32)
    touch[1:4, 15:19, 11:15] = 0.96  # on the box's top for three frames, then gone
    for eef in (_slide(0.93), touch):  # 7 cm high, over the 5 cm box; a touch, no slide
        out, carry = carry_video(static[None], scene[None], eef, K, TOP_DOWN)
        assert carry.start is None and (out == static).all()


def test_push_step_is_the_end_effectors_advance_into_the_object_at_most_its_own_travel():
    box = np.stack(np.meshgrid(np.linspace(0.10, 0.14, 5), np.linspace(-0.02, 0.02, 5), [0.05]), -1).reshape(-1, 3)
    finger = np.array([[0.08, -0.01, 0.02], [0.09, 0.01, 0.03]])  # its leading edge 1 cm short of the box
    step = np.array([0.03, 0.0, 0.0])
    assert np.allclose(push_step(box, finger, finger + step), [0.02, 0, 0])  # advanced 2 cm past the box's side
    assert np.allclose(push_step(box, finger, finger + 0.005 * step / 0.03), 0)  # not there yet
    inside = finger + [0.03, 0, 0]
    assert np.allclose(push_step(box, inside, inside + step), [0.03, 0, 0])  # in it already: at most its travel
    assert np.allclose(push_step(box, inside + 2 * step, inside + 3 * step), 0)  # past it
    assert np.allclose(push_step(box, finger, finger - step), 0)  # backing away
    assert np.allclose(push_step(box, finger + [0, 0.05, 0], finger + [0, 0.05, 0] + step), 0)  # beside it
    assert np.allclose(push_step(box, finger + [0, 0, 0.04], finger + [0, 0, 0.04] + step), 0)  # over it
    slow = 0.5 * PUSH_SPEED_M * np.array([1, 0, 0])
    assert np.allclose(push_step(box, finger + 0.05 * np.array([1, 0, 0]), finger + 0.05 * np.array([1, 0, 0]) + slow), 0)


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
