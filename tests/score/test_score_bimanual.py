"""Scoring a two-hand simulated clip on a two-arm robot: the MuJoCo ground truth of both arms against the convert
renderer, and one clip scored end to end (no model, no grasp replay)."""

from __future__ import annotations

import numpy as np
import pytest

from h2r.errors import H2RError
from h2r.formats.scene_truth import load_scene_truth, save_simulated_clip
from h2r.pipeline import ConvertConfig, load_input, retarget_stage
from h2r.robots.bimanual import load_bimanual
from h2r.score import ScoreConfig, check_inputs, score_clip, summarise
from h2r.sim.grasp_replay import NOT_FOR_TWO_ARMS
from h2r.sim.ground_truth import render_ground_truth
from h2r.sim.humansim import HumanSimConfig, simulate_clip
from h2r.stages.conditions import COMPOSITE_DEPTH_TOLERANCE_M, render_stage
from h2r.stages.robot_rendering import camera_poses_of_base
from render import Camera

ROBOT = "bimanual_panda_inspire"
pytestmark = pytest.mark.slow  # a simulated clip, both arms solved, rendered twice and scored: ~40 s in all


@pytest.fixture(scope="module")
def two_hand_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bimanual")
    save_simulated_clip(folder / "lift.npz", *simulate_clip(3, 0, HumanSimConfig(height=64, width=112, n_frames=17,
                                                                                tasks=("bimanual_lift",))))
    return folder


@pytest.fixture(scope="module")
def converted(two_hand_dir):
    _, clip = load_input(two_hand_dir / "lift.npz")
    truth = load_scene_truth(two_hand_dir / "lift.npz", clip)
    trajectory, _ = retarget_stage(clip, ConvertConfig(robot=ROBOT))
    return clip, trajectory, render_stage(trajectory, clip), render_ground_truth(clip, truth, trajectory)


def test_both_arms_fingertip_sites_project_within_a_pixel_of_the_convert_renderers_frames(converted):
    clip, trajectory, _, gt = converted
    pair = load_bimanual(ROBOT)
    camera, T_cam_world = Camera(clip.K, *clip.image_size), np.linalg.inv(clip.T_world_cam)
    tips_cam = []
    for side, arm in trajectory.arms.items():
        robot = pair.arms[side]
        T_cam_base = camera_poses_of_base(arm.T_cam_base, clip.num_frames, clip.T_world_cam)
        tips_base = np.array([[robot.frame_pose(q, f)[:3, 3] for f in robot.fingertip_frames] for q in arm.q])
        tips_cam.append(np.einsum("tij,tfj->tfi", T_cam_base[:, :3, :3], tips_base) + T_cam_base[:, None, :3, 3])
    tips_cam = np.concatenate(tips_cam, axis=1)  # right arm's tips, then the left's, as the ground truth's
    assert gt.fingertips_world_m.shape[1] == tips_cam.shape[1] == 10
    sites_cam = np.einsum("tij,tfj->tfi", T_cam_world[:, :3, :3], gt.fingertips_world_m) + T_cam_world[:, None, :3, 3]
    error_px = np.linalg.norm(camera.project(sites_cam) - camera.project(tips_cam), axis=-1)
    assert np.isfinite(error_px).all() and error_px.max() < 1.0


def test_robot_mask_covers_both_arms_as_the_convert_renderers_segmentation(converted):
    _, _, bundle, gt = converted
    in_front = (bundle.scene_depth <= 0) | (bundle.robot_depth <= bundle.scene_depth + COMPOSITE_DEPTH_TOLERANCE_M)
    convert_mask = (bundle.robot_seg >= 0) & in_front
    iou = (convert_mask & gt.robot_mask).sum() / (convert_mask | gt.robot_mask).sum()
    assert gt.robot_mask.sum() > 500 and iou > 0.9
    left = np.array([name.startswith("left/") for name in bundle.meta["seg_links"]])  # both arms in view
    seen = bundle.robot_seg[convert_mask]
    assert left[seen].any() and (~left[seen]).any()


def test_a_two_hand_clip_scores_with_both_arms_and_no_grasp_replay(two_hand_dir):
    cfg = ScoreConfig(robot=ROBOT)
    paths = check_inputs([two_hand_dir], cfg)
    record = score_clip(paths[0], cfg).record
    assert record["task"] == "bimanual_lift" and record["robot_px"] > 500
    assert {"right/wrist_pos_err_mm", "left/wrist_pos_err_mm"} <= set(record["retarget"])
    assert record["retarget"]["right/wrist_pos_err_mm"] < 5.0 and record["retarget"]["left/wrist_pos_err_mm"] < 5.0
    methods = record["methods"]
    assert set(methods) == {"static", "composite", "overlay"}
    assert methods["composite"]["robot_psnr"] > methods["static"]["robot_psnr"] + 2.0  # the arms drawn where they are
    assert record["grasp_replay"]["success"] is None and record["grasp_replay"]["why"] == NOT_FOR_TWO_ARMS
    replay = summarise([record])["grasp_replay"]
    assert replay["clips"] == 0 and replay["clips_not_replayed"] == 1 and replay["clips_without_moved_objects"] == 0


def test_the_clips_hands_are_checked_against_the_robots_arms_before_any_work(two_hand_dir):
    with pytest.raises(H2RError, match="two-hand clip.*--hand"):
        check_inputs([two_hand_dir], ScoreConfig(robot="panda_inspire"))
