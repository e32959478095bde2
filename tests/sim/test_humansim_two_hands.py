"""Simulated two-hand clips: in ``bimanual_lift`` both hands are in the clip's arrays and mask, each hand's palm
frame from its keypoints is its hand frame, the box is held rigidly by both and lifted, the hands stay out of the
table and the box; in ``handover`` the bar goes from the right hand to the left and is put down elsewhere, the
hands keep 4 cm apart; the CLI writes two-hand clips."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from h2r.cli import main
from h2r.formats.hand_clip import load_hand_clip
from h2r.sim.human_hand import finger_flex
from h2r.sim.humansim import SCENE_PREFIX, HumanSimConfig, _hands_distance_m, _set_state, _world, plan_clip, render_clip
from h2r.sim.scene import set_object_poses
from retarget.hand_frame import palm_poses

H, W, T = 64, 112, 32
CFG = HumanSimConfig(height=H, width=W, n_frames=T, tasks=("bimanual_lift",))


HANDOVER = HumanSimConfig(height=H, width=W, n_frames=T, tasks=("handover",))


@pytest.fixture(scope="module")
def lift():
    plan = plan_clip(5, 0, CFG)
    return (plan, *render_clip(plan, CFG))


def test_the_clip_holds_both_hands_each_in_the_mask_where_it_is_in_front(lift):
    plan, clip, truth = lift
    assert clip.is_bimanual and clip.side == "right" and clip.second_side == "left" and truth.task == "bimanual_lift"
    assert plan.hand.length_scale == plan.second_hand.length_scale  # one person's hands
    for keypoints in (clip.keypoints, clip.second_keypoints):
        uv = keypoints @ clip.K.T
        uv = np.rint(uv[..., :2] / uv[..., 2:]).astype(int)  # (T, 21, 2)
        inside = (uv[..., 0] >= 0) & (uv[..., 0] < W) & (uv[..., 1] >= 0) & (uv[..., 1] < H)
        t, k = np.nonzero(inside)
        wrist_depth = clip.depth[t, uv[t, k, 1], uv[t, k, 0]]
        visible = np.abs(wrist_depth - keypoints[t, k, 2]) < 0.01  # not hidden behind the box or the other hand
        assert visible.sum() > 0.3 * inside.sum()
        assert clip.hand_mask[t[visible], uv[t[visible], k[visible], 1], uv[t[visible], k[visible], 0]].mean() > 0.9


def test_palm_frames_of_both_hands_are_their_hand_frames(lift):
    plan, clip, _ = lift
    for keypoints, side, T_world_hand in ((clip.keypoints, "right", plan.T_world_hand),
                                          (clip.second_keypoints, "left", plan.second_T_world_hand)):
        T_cam_palm, valid = palm_poses(keypoints, side)
        R_cam_hand = clip.T_world_cam[:, :3, :3].transpose(0, 2, 1) @ T_world_hand[:, :3, :3]
        angle = np.arccos(np.clip((np.trace(T_cam_palm[valid, :3, :3].transpose(0, 2, 1) @ R_cam_hand[valid],
                                            axis1=1, axis2=2) - 1) / 2, -1, 1))
        assert np.degrees(angle).max() < 8.0, side


def test_both_hands_hold_the_box_rigidly_and_lift_it(lift):
    plan, _, truth = lift
    box = truth.T_world_object[:, plan.target]
    moved = np.linalg.norm(box[:, :3, 3] - box[0, :3, 3], axis=1) > 1e-9
    start = int(np.argmax(moved)) - 1  # the grasp: the last frame at rest
    assert box[-1, 2, 3] - box[0, 2, 3] > 0.07  # lifted by 8 to 15 cm
    assert list(truth.moved).count(True) == 1
    for T_world_hand in (plan.T_world_hand, plan.second_T_world_hand):
        T_hand_box = np.linalg.inv(T_world_hand[start:]) @ box[start:]
        np.testing.assert_allclose(T_hand_box, np.broadcast_to(T_hand_box[0], T_hand_box.shape), atol=1e-9)
    # the hands hold the box by its two ends: on opposite sides of its centre along its long axis
    long_axis = box[start, :3, 0]
    ends = [(T[start, :3, 3] - box[start, :3, 3]) @ long_axis for T in (plan.T_world_hand, plan.second_T_world_hand)]
    half = plan.layout.objects[plan.target].half_size_m[0]
    assert ends[0] * ends[1] < 0 and min(abs(e) for e in ends) > half


def test_hands_do_not_sink_into_the_table_or_the_box(lift):
    plan, _, _ = lift
    model, rigs = _world(plan.layout, [plan.hand, plan.second_hand], H, W)
    data = mujoco.MjData(model)
    table, box = model.geom(SCENE_PREFIX + "table").id, model.geom(SCENE_PREFIX + plan.layout.objects[plan.target]
                                                                    .name).id
    box_adr = int(model.joint(SCENE_PREFIX + plan.layout.objects[plan.target].name).qposadr[0])
    for t in range(0, T, 3):
        data.qpos[:] = model.qpos0
        set_object_poses(data, [box_adr], plan.T_world_object[t, [plan.target]])
        for rig, (_, _, T_world_hand, curl) in zip(rigs, plan.hands()):
            rig.set_pose(data, T_world_hand[t], finger_flex(curl[t]))
        mujoco.mj_kinematics(model, data)
        for rig in rigs:
            for g in rig.geom_ids:
                assert mujoco.mj_geomDistance(model, data, int(g), table, 0.05, None) > -0.002, t
                assert mujoco.mj_geomDistance(model, data, int(g), box, 0.05, None) > -0.004, t


def test_one_hand_tasks_draw_as_before_and_the_default_has_no_two_hand_task():
    assert "bimanual_lift" not in HumanSimConfig().tasks
    one = HumanSimConfig(height=H, width=W, n_frames=T, tasks=("grasp_lift",))
    assert plan_clip(5, 0, one).second_hand is None


def test_cli_writes_two_hand_clips(tmp_path):
    out = tmp_path / "set"
    assert main(["humansim", "-o", str(out), "--clips", "1", "--size", f"{H}x{W}", "--frames", str(T),
                 "--tasks", "bimanual_lift", "--seed", "5"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["totals"]["sides"] == {"right": 0, "left": 0, "both": 1}
    assert summary["clips"][0]["task"] == "bimanual_lift" and summary["clips"][0]["side"] == "both"
    clip = load_hand_clip(out / "clip_00000.npz")
    assert clip.is_bimanual and clip.second_keypoints.shape == (T, 21, 3)


@pytest.fixture(scope="module")
def handover():
    plan = plan_clip(5, 1, HANDOVER)
    return (plan, *render_clip(plan, HANDOVER))


def _still(T_world_a: np.ndarray, T_world_b: np.ndarray) -> np.ndarray:
    """(T,) whether b is fixed in a's frame from each frame to the next (the last frame: False)."""
    T_a_b = np.linalg.inv(T_world_a) @ T_world_b
    return np.r_[np.all(np.abs(T_a_b[1:] - T_a_b[:-1]) < 1e-9, axis=(1, 2)), False]


def test_handover_passes_the_bar_from_the_right_hand_to_the_left(handover):
    plan, clip, truth = handover
    assert clip.is_bimanual and clip.side == "right" and clip.second_side == "left" and truth.task == "handover"
    assert list(truth.moved).count(True) == 1 and truth.moved[plan.target]
    bar = truth.T_world_object[:, plan.target]
    moving = np.r_[np.linalg.norm(bar[1:, :3, 3] - bar[:-1, :3, 3], axis=1) > 1e-9, False]  # toward the next frame
    first, last = int(np.argmax(moving)), T - 1 - int(np.argmax(moving[::-1]))
    assert 3 < first and last < T - 3  # at rest on the table at the start and the end
    assert bar[:first + 1, 2, 3].max() - bar[0, 2, 3] < 1e-9 and abs(bar[-1, 2, 3] - bar[0, 2, 3]) < 1e-6
    assert bar[:, 2, 3].max() - bar[0, 2, 3] > 0.07  # lifted by 10 to 15 cm
    assert np.linalg.norm(bar[-1, :2, 3] - bar[0, :2, 3]) > 0.1  # put down elsewhere
    held_right, held_left = _still(plan.T_world_hand, bar), _still(plan.second_T_world_hand, bar)
    carried_right = np.flatnonzero(moving & held_right)  # frames the bar moves with each hand
    carried_left = np.flatnonzero(moving & held_left)
    assert not (moving & held_right & held_left).any()  # each moving frame has one holder
    assert (moving <= (held_right | held_left)).all()
    assert len(carried_right) > 3 and len(carried_left) > 3 and carried_right.max() < carried_left.min()
    # while it holds the bar, each hand's palm stays on it, its fingers (closed as far as the table let them on
    # the table) within a centimetre
    model, rigs = _world(plan.layout, [plan.hand, plan.second_hand], H, W)
    data = mujoco.MjData(model)
    geom = model.geom(SCENE_PREFIX + plan.layout.objects[plan.target].name).id
    adr = [int(model.joint(SCENE_PREFIX + o.name).qposadr[0]) for o in plan.layout.objects]
    for rig, carried in zip(rigs, (carried_right, carried_left)):
        for t in carried:
            _set_state(model, data, rigs, plan, int(t), adr, forward=False)
            for geoms, near_m in ((rig.palm_geoms, 0.005), *((g, 0.012) for g in rig.finger_geoms)):
                assert min(mujoco.mj_geomDistance(model, data, int(g), geom, 0.1, None) for g in geoms) < near_m, t


def test_handover_hands_keep_4_cm_apart_and_out_of_the_bar(handover):
    plan, _, _ = handover
    model, rigs = _world(plan.layout, [plan.hand, plan.second_hand], H, W)
    data = mujoco.MjData(model)
    geoms = [model.geom(SCENE_PREFIX + name).id for name in ("table", plan.layout.objects[plan.target].name)]
    adr = [int(model.joint(SCENE_PREFIX + o.name).qposadr[0]) for o in plan.layout.objects]
    for t in range(T):
        _set_state(model, data, rigs, plan, t, adr, forward=False)
        assert _hands_distance_m(model, data, rigs) > 0.04, t
        assert min(mujoco.mj_geomDistance(model, data, int(g), other, 0.05, None)
                   for rig in rigs for g in rig.geom_ids for other in geoms) > -0.003, t


def test_handover_is_the_same_for_a_seed():
    a, b = plan_clip(5, 1, HANDOVER), plan_clip(5, 1, HANDOVER)
    for x, y in ((a.T_world_hand, b.T_world_hand), (a.second_T_world_hand, b.second_T_world_hand),
                 (a.curl, b.curl), (a.second_curl, b.second_curl), (a.T_world_object, b.T_world_object)):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a.T_world_object, plan_clip(6, 1, HANDOVER).T_world_object)
