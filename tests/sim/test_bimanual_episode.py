"""Two-arm simulated episodes (`h2r.sim.bimanual_episode`): both arms act in one world at their own bases, and
``h2r prepare`` renders both where the cameras see them."""

from __future__ import annotations

import numpy as np
import pytest

from h2r.errors import H2RError
from h2r.prepare import PrepareConfig, episode_clips
from h2r.robots.bimanual import load_bimanual
from h2r.sim.bimanual_episode import BASE_OFFSET_Y_M, generate_bimanual_episode, split_arms
from h2r.sim.episode import EpisodeConfig
from h2r.stages.conditions import arms_conditions
from render.camera import Camera

H, W = 48, 64
CFG = EpisodeConfig(n_frames=48, height=H, width=W, tasks=("push",), speed=(1.6, 1.6))


@pytest.fixture(scope="module")
def pair():
    return load_bimanual("bimanual_panda_gripper")


@pytest.fixture(scope="module")
def episode(pair) -> dict:
    return generate_bimanual_episode(pair, 0, 1, CFG)


def test_each_arm_pushes_its_own_object_from_its_own_base(pair, episode):
    n = len(pair.right.joint_names)
    assert episode["q"].shape == (48, 2 * n) and episode["actions"].shape == (48, 2 * n)
    assert [str(j) for j in episode["joint_names"][:n]] == [f"right/{j}" for j in pair.right.joint_names]
    assert episode["T_world_base"][1, 3] == -BASE_OFFSET_Y_M and episode["T_world_base_left"][1, 3] == BASE_OFFSET_Y_M
    right, left = int(episode["task_object"]), int(episode["task_object_left"])
    P = episode["T_world_object"][:, :, :3, 3]  # (T, N, 3)
    assert right != left and P[0, right, 1] < P[0, left, 1], "the right arm takes the object farther right"
    for k in (right, left):
        assert np.linalg.norm(P[-1, k, :2] - P[0, k, :2]) > 0.02, f"object {k} was not pushed"
    logged, targets = split_arms(pair, episode["q"]), split_arms(pair, episode["actions"])
    for side in ("right", "left"):  # each arm tracks its own targets (pushing drags it a little)
        assert np.abs(logged[side][-1, :7] - targets[side][-1, :7]).max() < 0.05, side


def test_prepared_clips_render_both_arms_where_the_cameras_see_them(pair, episode):
    clips = episode_clips(pair, episode, "ep", PrepareConfig(16, H, W, "logged", static="robot_free"))
    assert len(clips) == 6  # 3 windows x 2 cameras
    for clip in clips:
        assert clip["state"] is None, "the state layouts know one arm"
        cam, start = clip["name"].split("_")[1], int(clip["name"].split("_")[2])
        seen = episode[f"{cam}.robot_mask"][start:start + 16]
        drawn = clip["robot_rgb"].max(axis=-1) > 0
        iou = (seen & drawn).sum() / max((seen | drawn).sum(), 1)
        assert iou > 0.8, (clip["name"], iou)
    seen = episode["fixed.robot_mask"][32:48]  # each arm alone covers only a part of what the camera sees
    camera, q = Camera(episode["fixed.K"], H, W), split_arms(pair, episode["q"][32:48])
    for side, key in (("right", "T_cam_base"), ("left", "T_cam_base_left")):
        alone = arms_conditions([(pair.arms[side], q[side], episode[f"fixed.{key}"][32])], camera,
                                episode["fixed.static_rgb"], None, H, W)["robot_rgb"].max(axis=-1) > 0
        assert alone.sum() > 50 and (seen & alone).sum() / (seen | alone).sum() < 0.8, side


def test_nominal_clips_replay_each_arm_through_its_own_controller(pair, episode):
    logged = episode_clips(pair, episode, "ep", PrepareConfig(16, H, W, "logged"))
    nominal = episode_clips(pair, episode, "ep", PrepareConfig(16, H, W, "nominal"))
    for a, b in zip(logged, nominal):  # the arms barely touch the scene: nominal and logged renders agree
        differ = np.abs(a["robot_rgb"].astype(int) - b["robot_rgb"]).max(axis=-1) > 24
        assert differ.mean() < 0.02, a["name"]


def test_two_arm_episodes_refuse_tasks_they_do_not_run(pair):
    with pytest.raises(H2RError, match="two-arm episodes run the tasks push, pick_place, failed_grasp; none of "
                                       "reach is one"):
        generate_bimanual_episode(pair, 0, 0, EpisodeConfig(n_frames=8, height=H, width=W, tasks=("reach",)))
