"""End-to-end conventions: the robot rendered from logged states overlaps the robot in the sim video."""

from __future__ import annotations

import numpy as np
import pytest

from h2r.robot_streams import render_robot_streams
from h2r.robots import load_robot
from h2r.sim.episode import EpisodeConfig, generate_episode
from render import Camera


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


@pytest.mark.parametrize("index", [0, 3])
def test_logged_robot_render_overlaps_sim_video(index: int) -> None:
    robot = load_robot("panda_gripper")
    ep = generate_episode(robot, 5, index, EpisodeConfig(n_frames=24, height=120, width=160))
    frames = np.array([0, 8, 16, 23])
    for cam in ep["cameras"]:
        camera = Camera(ep[f"{cam}.K"], 120, 160)
        poses = ep[f"{cam}.T_world_cam"][frames]
        streams = render_robot_streams(robot, ep["q"][frames], ep[f"{cam}.T_cam_base"][frames[0]], camera, poses)
        sim_mask = ep[f"{cam}.robot_mask"][frames]
        assert sim_mask.sum(axis=(1, 2)).min() > 200, "the robot should cover a fair part of the image"
        for t in range(len(frames)):
            iou = _iou(streams.mask[t], sim_mask[t])
            assert iou >= 0.95, f"camera {cam}, frame {frames[t]}: IoU {iou:.3f}"
        shifted = _iou(np.roll(streams.mask[-1], 3, axis=1), sim_mask[-1])
        assert shifted < 0.95, "a 3-pixel shift should break the overlap, or the test proves nothing"
