"""The ground-truth renderer (MuJoCo) against the convert renderer (``render_stage``) and the clip's own video."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import simulated_clip

from h2r.pipeline import ConvertConfig, retarget_stage
from h2r.robots import load_robot
from h2r.score import object_pixels, video_scores
from h2r.sim.ground_truth import render_ground_truth
from h2r.stages.conditions import COMPOSITE_DEPTH_TOLERANCE_M, render_stage
from h2r.stages.robot_rendering import camera_poses_of_base
from render import Camera
from render.static import dilate
from worldmodel.metrics import PSNR_CAP_DB


@pytest.fixture(scope="module", params=["fixed", "moving"])
def converted(request):
    clip, truth = simulated_clip(5, moving=True, camera_index=0 if request.param == "fixed" else 1)
    trajectory, _ = retarget_stage(clip, ConvertConfig())
    return clip, truth, trajectory, render_stage(trajectory, clip), render_ground_truth(clip, truth, trajectory)


def test_fingertip_sites_project_within_a_pixel_of_the_convert_renderers_fingertip_frames(converted):
    clip, _, trajectory, _, gt = converted
    robot = load_robot(trajectory.robot)
    T_cam_base = camera_poses_of_base(trajectory.T_cam_base, clip.num_frames, clip.T_world_cam)  # (T, 4, 4)
    tips_base = np.array([[robot.frame_pose(q, f)[:3, 3] for f in robot.fingertip_frames] for q in trajectory.q])
    tips_cam = np.einsum("tij,tfj->tfi", T_cam_base[:, :3, :3], tips_base) + T_cam_base[:, None, :3, 3]
    T_cam_world = np.linalg.inv(clip.T_world_cam)
    sites_cam = np.einsum("tij,tfj->tfi", T_cam_world[:, :3, :3], gt.fingertips_world_m) + T_cam_world[:, None, :3, 3]
    camera = Camera(clip.K, *clip.image_size)
    error_px = np.linalg.norm(camera.project(sites_cam) - camera.project(tips_cam), axis=-1)
    assert np.isfinite(error_px).all()
    assert error_px.max() < 1.0


def test_robot_mask_matches_the_convert_renderers_segmentation(converted):
    *_, bundle, gt = converted
    scene = bundle.scene_depth  # the ground truth's robot mask is what the scene leaves visible
    in_front = (scene <= 0) | (bundle.robot_depth <= scene + COMPOSITE_DEPTH_TOLERANCE_M)
    convert_mask = (bundle.robot_seg >= 0) & in_front
    assert gt.robot_mask.sum() > 200
    iou = (convert_mask & gt.robot_mask).sum() / (convert_mask | gt.robot_mask).sum()
    assert iou > 0.95
    for t in np.flatnonzero(gt.robot_mask.any(axis=(1, 2))):
        centroids = [np.argwhere(m[t]).mean(axis=0) for m in (convert_mask, gt.robot_mask)]
        assert np.linalg.norm(centroids[0] - centroids[1]) < 1.0


def test_scene_outside_the_robot_is_the_clips_own_video(converted):
    """The clip's video is the same scene rendered without a hand: off the robot the two agree."""
    clip, *_, gt = converted
    off_robot = ~dilate(gt.robot_mask, 2)
    diff = np.abs(gt.rgb.astype(int) - clip.rgb.astype(int)).max(axis=-1)
    assert np.median(diff[off_robot]) == 0
    assert diff[off_robot].mean() < 1.0


def test_object_masks_follow_the_moved_object(converted):
    clip, truth, *_, gt = converted
    assert truth.moved.tolist() == [True] + [False] * (len(truth.object_names) - 1)
    lifted = gt.object_masks[:, 0]
    rows = [np.argwhere(m)[:, 0].mean() for m in lifted if m.sum() > 5]
    assert rows[-1] < rows[0] - 1  # the lifted object rises in the image
    assert not (gt.object_masks.sum(axis=1) > 1).any()  # one object per pixel
    assert not (gt.object_masks.any(axis=1) & gt.robot_mask).any()


def test_ground_truth_scored_against_itself_reaches_the_psnr_cap(converted):
    *_, truth, _, _, gt = converted
    scores = video_scores(gt.rgb, gt, object_pixels(gt, truth.moved))
    assert scores["psnr"] == scores["object_psnr"] == scores["robot_psnr"] == PSNR_CAP_DB
    assert scores["ssim"] == pytest.approx(1.0)
