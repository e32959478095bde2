"""End-to-end conventions: the robot rendered from logged states overlaps the robot in the sim video (away from
the objects, which hide the robot in the sim but not in the robot-only render)."""

from __future__ import annotations

import numpy as np
import pytest

from h2r.robots import load_robot
from h2r.sim.episode import EpisodeConfig, generate_episode
from h2r.stages.robot_rendering import render_robot_streams
from render import Camera


def _dilate(mask: np.ndarray) -> np.ndarray:
    """The mask grown by one pixel (3x3)."""
    padded = np.pad(mask, 1)
    h, w = mask.shape
    return np.any([padded[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)], axis=0)


def _agreement(a: np.ndarray, b: np.ndarray) -> float:
    """The smaller of: the share of a's pixels within 1 px of b, and of b's within 1 px of a (edge pixels of
    thin fingers rasterise differently in the two renderers, and the sim's mimic finger lags its source)."""
    return float(min((a & _dilate(b)).sum() / max(a.sum(), 1), (b & _dilate(a)).sum() / max(b.sum(), 1)))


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
        no_object = ep[f"{cam}.object_seg"][frames] == 0
        assert sim_mask.sum(axis=(1, 2)).min() > 200, "the robot should cover a fair part of the image"
        for t in range(len(frames)):
            agreement = _agreement(streams.mask[t] & no_object[t], sim_mask[t])
            assert agreement >= 0.95, f"camera {cam}, frame {frames[t]}: agreement {agreement:.3f}"
        shifted = _agreement(np.roll(streams.mask[-1], 8, axis=1) & no_object[-1], sim_mask[-1])
        assert shifted < 0.95, "an 8-pixel shift should break the overlap, or the test proves nothing"
