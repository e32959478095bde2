"""``h2r retarget --preview``: the per-frame errors against an analytic fit, and a PNG a person can read (a grid of
tiles zoomed on the hand, captioned, with a legend)."""

from __future__ import annotations

import dataclasses

import imageio.v2 as imageio
import numpy as np
import pytest

from h2r.formats.hand_clip import HandClip
from h2r.formats.trajectory import Trajectory
from h2r.retarget_preview import GRID, HUMAN, LEGEND_PX, TILE_PX, TIP, fit_frames, write_preview
from h2r.robots import load_robot
from h2r.stages.retargeting import retarget_clip, retargeter_for
from retarget.placement import pose_from_xyz_rpy
from retarget.synthetic import keypoints_from_robot

K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 120.0], [0.0, 0.0, 1.0]])
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])


@pytest.fixture(scope="module")
def robot():
    return load_robot("panda_inspire")


@pytest.fixture(scope="module")
def fit(robot):
    """A clip made from known joints (its exact fit), and the retargeter's own fit of it."""
    retargeter = retargeter_for("panda_inspire")
    q = (robot.q_lower + robot.q_upper) / 2 + 0.01 * np.arange(8)[:, None]
    keypoints = keypoints_from_robot(retargeter.kin, retargeter.spec, q, T_CAM_BASE, "right", scale=robot.hand_scale)
    clip = HandClip(keypoints=keypoints, fps=16.0, K=K, image_size=(240, 320))
    exact = Trajectory(q=q, joint_names=robot.joint_names, fps=16.0, robot="panda_inspire", T_cam_base=T_CAM_BASE)
    solved, result = retarget_clip(clip, "panda_inspire", mode="per-frame", T_cam_base=T_CAM_BASE)
    return clip, exact, solved, result.report


def test_errors_are_zero_on_the_exact_fit_and_the_base_offset_when_moved(fit, robot):
    clip, exact, _, _ = fit
    fits, scale = fit_frames(clip, exact, robot, hand_scale=robot.hand_scale)
    assert scale == robot.hand_scale
    assert max(max(f.wrist_err_mm, f.tip_err_mm) for f in fits) < 1e-6
    moved = dataclasses.replace(exact, T_cam_base=exact.T_cam_base @ pose_from_xyz_rpy([0.01, 0, 0, 0, 0, 0]))
    fits, _ = fit_frames(clip, moved, robot, hand_scale=robot.hand_scale)
    np.testing.assert_allclose([f.wrist_err_mm for f in fits], 10.0, atol=1e-6)  # the robot 1 cm off, the hand not
    np.testing.assert_allclose([f.tip_err_mm for f in fits], 10.0, atol=1e-6)


def test_errors_average_to_the_retargeting_reports(fit, robot):
    clip, _, solved, report = fit
    fits, scale = fit_frames(clip, solved, robot)
    assert scale == report["hand_scale"]["value"]
    assert np.mean([f.tip_err_mm for f in fits]) == pytest.approx(report["fingertip_err_mm"]["mean"], abs=1e-6)
    assert np.mean([f.wrist_err_mm for f in fits]) == pytest.approx(report["wrist_pos_err_mm"]["mean"], abs=1e-6)


def _has(image: np.ndarray, color: tuple[int, int, int]) -> np.ndarray:
    return (image == color).all(axis=-1)


def test_png_is_a_grid_of_tiles_zoomed_on_the_hand_with_a_legend(fit, robot, tmp_path):
    clip, _, solved, _ = fit
    write_preview(tmp_path / "fit.png", clip, solved, robot)
    image = imageio.imread(tmp_path / "fit.png")
    rows, cols = GRID
    assert image.shape == (rows * TILE_PX + LEGEND_PX, cols * TILE_PX, 3)
    for r in range(rows):
        for c in range(cols):
            tile = image[r * TILE_PX:(r + 1) * TILE_PX, c * TILE_PX:(c + 1) * TILE_PX]
            ys, xs = np.nonzero(_has(tile, HUMAN))
            extent = max(xs.max() - xs.min(), ys.max() - ys.min())
            assert extent > 0.5 * TILE_PX  # the whole 320-px frame would show this hand ~5x smaller
            assert _has(tile[:30], (255, 255, 255)).sum() > 100  # the caption
            assert _has(tile, TIP).any()
    legend = image[-LEGEND_PX:]
    assert _has(legend, HUMAN).any() and _has(legend, TIP).any() and _has(legend, (235, 235, 235)).sum() > 200


def test_mp4_has_every_frame_at_the_clip_size(fit, robot, tmp_path):
    clip, _, solved, _ = fit
    write_preview(tmp_path / "fit.mp4", clip, solved, robot)
    frames = imageio.mimread(tmp_path / "fit.mp4")
    assert len(frames) == 8 and frames[0].shape == (240, 320, 3)
