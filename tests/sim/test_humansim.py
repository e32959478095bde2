"""Simulated human clips: determinism, keypoints against the hand mask and depth, object poses against their
segmentation, which objects move, the scene MJCF rendered again, the palm frame of both hands, the CLI."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from h2r.cli import main
from h2r.errors import H2RError
from h2r.formats.hand_clip import load_hand_clip
from h2r.formats.scene_truth import load_scene_truth
from h2r.stages.static_context import StaticScene
from h2r.sim.human_hand import FINGERS, THUMB_LENGTHS
from h2r.sim.humansim import TASKS, HumanSimConfig, check_config, plan_clip, render_clip, simulate_clip
from retarget.hand_frame import palm_poses

H, W, T = 48, 80, 24
SEED = 3


def _cfg(task: str) -> HumanSimConfig:
    return HumanSimConfig(height=H, width=W, n_frames=T, tasks=(task,))


@pytest.fixture(scope="module")
def clips() -> dict:
    """One clip per task: (plan, clip, truth)."""
    out = {}
    for task in TASKS:
        plan = plan_clip(SEED, 1, _cfg(task))
        out[task] = (plan, *render_clip(plan, _cfg(task)))
    return out


def _project(K: np.ndarray, points_cam: np.ndarray) -> np.ndarray:
    uv = points_cam @ K.T
    return uv[..., :2] / uv[..., 2:]


def _box_corners(half: tuple[float, float, float]) -> np.ndarray:
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    return signs * np.asarray(half)  # (8, 3) object frame


def test_same_arguments_give_identical_arrays_and_another_index_another_scene(clips):
    _, clip, truth = clips["pick_place"]
    again, truth_again = simulate_clip(SEED, 1, _cfg("pick_place"))
    for name in ("rgb", "depth", "hand_mask", "keypoints", "T_world_cam", "K"):
        np.testing.assert_array_equal(getattr(clip, name), getattr(again, name), err_msg=name)
    np.testing.assert_array_equal(truth.T_world_object, truth_again.T_world_object)
    np.testing.assert_array_equal(truth.object_seg, truth_again.object_seg)
    assert truth.scene_xml == truth_again.scene_xml and clip.text == again.text
    other = plan_clip(SEED, 2, _cfg("pick_place"))
    assert other.layout != clips["pick_place"][0].layout


@pytest.mark.parametrize("task", TASKS)
def test_keypoints_project_into_the_hand_mask_and_depth_meets_the_wrist(clips, task):
    _, clip, _ = clips[task]
    uv = np.rint(_project(clip.K, clip.keypoints)).astype(int)  # (T, 21, 2)
    inside = ((uv >= 0) & (uv < [W, H])).all(axis=-1)
    assert inside.mean() > 0.8
    t, k = np.nonzero(inside)
    u, v = uv[t, k, 0], uv[t, k, 1]
    in_mask = clip.hand_mask[t, v, u]
    hidden = clip.depth[t, v, u] < clip.keypoints[t, k, 2] - 0.005  # an object or another finger in front
    assert (in_mask | hidden).mean() > 0.97 and in_mask.mean() > 0.7
    wrist = (k == 0) & in_mask
    gap = clip.keypoints[t[wrist], 0, 2] - clip.depth[t[wrist], v[wrist], u[wrist]]
    assert wrist.sum() >= 0.5 * T
    # the wrist joint lies inside the wrist, a couple of cm behind the skin seen (more where the forearm,
    # reaching toward the camera, hides it)
    assert (gap > 0.005).all() and (gap < 0.045).mean() > 0.7 and np.median(gap) < 0.04
    # depth back-projected with K and T_world_cam: what is neither hand nor object is mostly the table top z = 0
    _, truth = clips[task][1:]
    v_px, u_px = np.mgrid[0:H, 0:W]
    rays = np.stack([(u_px - clip.K[0, 2]) / clip.K[0, 0], (v_px - clip.K[1, 2]) / clip.K[1, 1], np.ones((H, W))], -1)
    for t in (0, T // 2):
        world = (rays * clip.depth[t][..., None]) @ clip.T_world_cam[t, :3, :3].T + clip.T_world_cam[t, :3, 3]
        background = ~clip.hand_mask[t] & (truth.object_seg[t] == 0) & (clip.depth[t] > 0)
        assert (np.abs(world[..., 2][background]) < 2e-3).mean() > 0.6


@pytest.mark.parametrize("task", TASKS)
def test_object_segmentation_lies_within_the_projected_object_boxes(clips, task):
    plan, clip, truth = clips[task]
    R_cw = clip.T_world_cam[:, :3, :3].transpose(0, 2, 1)
    for k, obj in enumerate(plan.layout.objects):
        corners = _box_corners(obj.half_size_m)  # (8, 3)
        world = np.einsum("tij,mj->tmi", truth.T_world_object[:, k, :3, :3], corners) + truth.T_world_object[
            :, k, None, :3, 3]
        uv = _project(clip.K, np.einsum("tij,tmj->tmi", R_cw, world - clip.T_world_cam[:, None, :3, 3]))
        lo, hi = uv.min(axis=1) - 1.0, uv.max(axis=1) + 1.0  # (T, 2)
        for t in range(T):
            v, u = np.nonzero(truth.object_seg[t] == k + 1)
            assert ((u >= lo[t, 0]) & (u <= hi[t, 0]) & (v >= lo[t, 1]) & (v <= hi[t, 1])).all(), (obj.name, t)
    target_pixels = (truth.object_seg[0] == plan.target + 1).sum()
    assert target_pixels > 0, "the target object is in view at the start"
    assert not (truth.object_seg.astype(bool) & clip.hand_mask).any(), "a pixel is the hand or an object"


@pytest.mark.parametrize("task", TASKS)
def test_the_task_moves_exactly_its_target_and_nothing_sinks_into_the_table(clips, task):
    plan, _, truth = clips[task]
    expected = np.zeros(len(plan.layout.objects), bool)
    expected[plan.target] = task != "reach"
    np.testing.assert_array_equal(truth.moved, expected)
    for k, obj in enumerate(plan.layout.objects):
        world = np.einsum("tij,mj->tmi", truth.T_world_object[:, k, :3, :3], _box_corners(obj.half_size_m))
        lowest = (world[..., 2] + truth.T_world_object[:, k, None, 2, 3]).min()
        assert lowest > -1e-9, (obj.name, lowest)
    # reachable by an arm standing on the table: the wrist above the table, within 0.7 m of the objects
    wrist = plan.T_world_hand[:, :3, 3]
    centres = np.array([o.pos_m for o in plan.layout.objects])
    assert (wrist[:, 2] > 0.02).all()
    assert np.linalg.norm(wrist[:, None] - centres[None], axis=-1).max() < 0.7
    start, end = truth.T_world_object[0, plan.target], truth.T_world_object[-1, plan.target]
    if task == "grasp_lift":
        assert end[2, 3] - start[2, 3] > 0.06  # lifted
    if task in ("pick_place", "push"):
        assert abs(end[2, 3] - start[2, 3]) < 1e-9 and np.linalg.norm(end[:2, 3] - start[:2, 3]) > 0.03
        np.testing.assert_allclose(end[:3, 2], [0.0, 0.0, 1.0], atol=1e-9)  # upright on the table again


@pytest.mark.parametrize("task", ["grasp_lift", "push"])
def test_scene_xml_renders_the_clip_without_the_hand(clips, task):
    _, clip, truth = clips[task]
    cameras = re.findall(r'<camera name="scene/(\w+)"', truth.scene_xml)
    assert len(cameras) == 1
    scene = StaticScene(truth.scene_xml, cameras, truth.object_names, H, W)
    try:
        for t in (0, T - 1):
            scene.set_objects(truth.T_world_object[t])
            rgb, depth_m = scene.render(cameras[0], clip.T_world_cam[t:t + 1])
            off = np.abs(rgb[0].astype(int) - clip.rgb[t].astype(int)).max(axis=-1)
            near_hand = binary_dilation(clip.hand_mask[t], np.ones((3, 3), bool))  # antialiased hand edges
            assert off[~near_hand].max() <= 2 and (off[~near_hand] > 0).mean() < 0.005, t
            assert (off[clip.hand_mask[t]] > 10).mean() > 0.5  # where the hand is, the scene differs
            np.testing.assert_allclose(depth_m[0][~near_hand], clip.depth[t][~near_hand], atol=2e-4)
    finally:
        scene.close()


@pytest.mark.parametrize("side", ["right", "left"])
def test_palm_frame_of_the_keypoints_is_the_hand_frame_and_bones_scale_with_the_hand(side):
    cfg = HumanSimConfig(height=H, width=W, n_frames=T, tasks=("grasp_lift",), left_hand=float(side == "left"))
    plan = plan_clip(SEED, 4, cfg)
    clip, _ = render_clip(plan, cfg)
    assert clip.side == side == plan.hand.side
    T_cam_palm, valid = palm_poses(clip.keypoints, side)
    R_cam_hand = clip.T_world_cam[:, :3, :3].transpose(0, 2, 1) @ plan.T_world_hand[:, :3, :3]
    assert valid.all()
    np.testing.assert_allclose(T_cam_palm[:, :3, :3], R_cam_hand, atol=1e-9)
    bones = np.linalg.norm(np.diff(clip.keypoints[:, [1, 2, 3, 4]], axis=1), axis=-1)  # thumb
    np.testing.assert_allclose(bones, np.broadcast_to(np.array(THUMB_LENGTHS) * plan.hand.length_scale, bones.shape),
                               atol=1e-9)
    index = np.linalg.norm(np.diff(clip.keypoints[:, [5, 6, 7, 8]], axis=1), axis=-1)
    np.testing.assert_allclose(index, np.broadcast_to(np.array(FINGERS["index"][1]) * plan.hand.length_scale,
                                                      index.shape), atol=1e-9)
    # the thumb is on the index side for both hands; the fingertips curl toward the palm while grasping
    kp = clip.keypoints[-1]
    palm_normal = T_cam_palm[-1, :3, 0]
    assert (kp[4] - kp[0]) @ (kp[5] - kp[17]) > 0
    assert all((kp[tip] - kp[tip - 3]) @ palm_normal > 0 for tip in (8, 12, 16, 20))


def test_bad_configurations_are_one_line_errors():
    with pytest.raises(H2RError, match="unknown task jump"):
        check_config(HumanSimConfig(tasks=("jump",)))
    with pytest.raises(H2RError, match="at least 16x16"):
        check_config(HumanSimConfig(height=8))
    with pytest.raises(H2RError, match="at least 16 frames"):
        check_config(HumanSimConfig(n_frames=5))


@pytest.mark.parametrize("bad", [["--clips", "0"], ["--clips", "1", "--size", "48by80"],
                                 ["--clips", "1", "--size", "8x8"], ["--clips", "1", "--frames", "4"],
                                 ["--clips", "1", "--tasks", "jump"]])
def test_cli_bad_arguments_exit_2_and_write_nothing(tmp_path: Path, capsys, bad):
    out = tmp_path / "out"
    assert main(["humansim", "-o", str(out), *bad]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("h2r humansim: error:") and len(err) <= 2
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_cli_writes_clips_and_a_summary(tmp_path: Path):
    out = tmp_path / "human"
    assert main(["humansim", "-o", str(out), "--clips", "2", "--seed", "5", "--size", "32x48", "--frames", "16",
                 "--tasks", "push", "grasp_lift"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["clip_00000.npz", "clip_00001.npz", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    assert [c["name"] for c in summary["clips"]] == ["clip_00000", "clip_00001"]
    assert summary["totals"]["clips"] == 2 and summary["provenance"]["code"].startswith("h2r ")
    clip = load_hand_clip(out / "clip_00001.npz")
    truth = load_scene_truth(out / "clip_00001.npz", clip)
    again, truth_again = simulate_clip(5, 1, HumanSimConfig(height=32, width=48, n_frames=16,
                                                            tasks=("push", "grasp_lift")))
    np.testing.assert_array_equal(clip.rgb, again.rgb)
    np.testing.assert_array_equal(truth.object_seg, truth_again.object_seg)
    entry = summary["clips"][1]
    assert entry["task"] == truth.task in ("push", "grasp_lift") and entry["moved"] == [
        n for n, m in zip(truth.object_names, truth.moved) if m]
    share = np.isin(truth.object_seg, np.flatnonzero(truth.moved) + 1).mean()
    assert entry["moving_object_pixel_share"] == pytest.approx(share)
    assert main(["humansim", "-o", str(out), "--clips", "1", "--size", "32x48", "--frames", "16"]) == 2  # not empty


@pytest.mark.slow  # two spawned workers
def test_cli_workers_give_the_same_clips(tmp_path: Path):
    args = ["humansim", "--clips", "2", "--seed", "9", "--size", "32x48", "--frames", "16"]
    assert main([*args, "-o", str(tmp_path / "one")]) == 0
    assert main([*args, "-o", str(tmp_path / "two"), "--workers", "2"]) == 0
    for name in ("clip_00000.npz", "clip_00001.npz"):
        one, two = (np.load(tmp_path / d / name) for d in ("one", "two"))
        assert sorted(one.files) == sorted(two.files)
        for key in one.files:
            np.testing.assert_array_equal(one[key], two[key], err_msg=key)
    summaries = [json.loads((tmp_path / d / "summary.json").read_text())["clips"] for d in ("one", "two")]
    assert summaries[0] == summaries[1]
