"""Static context in a later scene state: the robot-free render with the objects where they are at frame t
is frame t without the robot, for the renderer and for the clips ``h2r prepare`` writes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from h2r.errors import H2RError
from h2r.prepare import PrepareConfig, episode_clips
from h2r.robots import load_robot
from h2r.stages.static_context import StaticScene
from h2r.sim.episode import EpisodeConfig, generate_episode

H, W = 48, 64
FRAMES = 16  # clip length: windows start at 0, 16, 32


@pytest.fixture(scope="module")
def robot():
    return load_robot("panda_inspire")


@pytest.fixture(scope="module")
def episode(robot) -> dict:
    """A push episode (seed 0, index 17) whose object moves by frame 32."""
    ep = generate_episode(robot, 0, 17, EpisodeConfig(n_frames=48, height=H, width=W, tasks=("push",)))
    P = ep["T_world_object"][:, :, :3, 3]  # (T, N, 3)
    assert np.linalg.norm(P[40] - P[0], axis=-1).max() > 0.01, "the fixture episode must move an object"
    return ep


def _off_pixels(image: np.ndarray, frame: np.ndarray, robot_mask: np.ndarray) -> int:
    """Pixels off by more than 24 levels in some channel, outside the robot (dilated by 1 px)."""
    off = np.abs(image.astype(int) - frame.astype(int)).max(axis=-1) > 24
    return int((off & ~binary_dilation(robot_mask, iterations=1)).sum())


def test_robot_free_render_in_a_later_state_is_that_frame_without_the_robot(episode):
    cameras = [str(c) for c in episode["cameras"]]
    scene = StaticScene(str(episode["scene_xml"]), cameras, [str(o) for o in episode["object_names"]], H, W)
    for t in (36, 44):
        for cam in cameras:
            pose, frame, robot_mask = (episode[f"{cam}.{k}"][t] for k in ("T_world_cam", "rgb", "robot_mask"))
            scene.set_objects(episode["T_world_object"][t])
            now, depth_m = scene.render(cam, pose[None])
            scene.set_objects(None)
            start, _ = scene.render(cam, pose[None])
            assert now.shape == (1, H, W, 3) and depth_m.shape == (1, H, W) and (depth_m > 0).mean() > 0.5
            assert _off_pixels(now[0], frame, robot_mask) == 0, (t, cam)
            assert _off_pixels(start[0], frame, robot_mask) >= 5, "the start-state context should be stale here"
    np.testing.assert_array_equal(start[0], episode[f"{cameras[-1]}.static_rgb"][44])  # stored start context
    with pytest.raises(H2RError, match="unknown camera 'side'; the scene has fixed, moving"):
        scene.render("side", pose[None])
    scene.close()


def test_prepared_mid_episode_clips_show_the_scene_as_it_is_at_their_start(robot, episode):
    clips = {c["name"]: c for c in episode_clips(robot, episode, "ep", PrepareConfig(FRAMES, H, W, "logged"))}
    moving = clips["ep_moving_00032"]
    robot_mask = episode["moving.robot_mask"][32:32 + FRAMES]
    assert _off_pixels(moving["static_rgb"][0], moving["video"][0], robot_mask[0]) <= 2
    assert _off_pixels(episode["moving.static_rgb"][32], moving["video"][0], robot_mask[0]) >= 10
    stored = {k: v for k, v in episode.items() if k != "scene_xml"}  # an episode without its scene: stored context
    old = {c["name"]: c for c in episode_clips(robot, stored, "ep", PrepareConfig(FRAMES, H, W, "logged"))}
    np.testing.assert_array_equal(old["ep_moving_00032"]["static_rgb"], episode["moving.static_rgb"][32:32 + FRAMES])
    assert not np.array_equal(old["ep_fixed_00032"]["scene_depth"], clips["ep_fixed_00032"]["scene_depth"]), \
        "a fixed camera's scene depth should be rendered in the window's start state too"
