"""Simulated episodes: determinism, camera/depth conventions, nominal vs logged trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from h2r.robots import load_robot
from h2r.sim.episode import EpisodeConfig, generate_episode
from h2r.sim.nominal import nominal_trajectory, raw_trajectory

ROBOT = "panda_gripper"


@pytest.fixture(scope="module")
def robot():
    return load_robot(ROBOT)


def _nominal(robot, ep, start: int) -> np.ndarray:
    return nominal_trajectory(robot, ep["actions"][start:], float(ep["fps"]), ep["q"][start], ep["qvel"][start],
                              float(ep["sim_timestep_s"]))


def test_same_seed_same_arrays(robot) -> None:
    cfg = EpisodeConfig(n_frames=8, height=24, width=32)
    a, b = generate_episode(robot, 3, 1, cfg), generate_episode(robot, 3, 1, cfg)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    other = generate_episode(robot, 4, 1, cfg)
    assert not np.array_equal(a["fixed.rgb"], other["fixed.rgb"])


def test_episode_contract_and_depth_convention(robot) -> None:
    cfg = EpisodeConfig(n_frames=6, height=48, width=64)
    ep = generate_episode(robot, 0, 2, cfg)
    T, nq = 6, robot.nq
    assert ep["actions"].shape == ep["q"].shape == (T, nq) and ep["contact"].shape == (T,)
    assert list(ep["joint_names"]) == list(robot.joint_names) and str(ep["text"])
    for cam in ep["cameras"]:
        assert ep[f"{cam}.rgb"].shape == (T, 48, 64, 3) and ep[f"{cam}.rgb"].dtype == np.uint8
        assert ep[f"{cam}.robot_mask"].any(), "the robot should be in view"
        static = len(ep[f"{cam}.static_rgb"])
        assert static == (T if ep[f"{cam}.moving"] else 1)
        # Back-project the robot-free depth with K and T_world_cam: the table top (z = 0) dominates.
        depth, K, T_world_cam = ep[f"{cam}.scene_depth_m"][-1], ep[f"{cam}.K"], ep[f"{cam}.T_world_cam"][-1]
        v, u = np.nonzero(depth > 0)
        rays = np.linalg.inv(K) @ np.stack([u, v, np.ones_like(u)]).astype(float)
        p_world = T_world_cam[:3, :3] @ (rays * depth[v, u]) + T_world_cam[:3, 3:4]
        on_table = (np.abs(p_world[2]) < 4e-3) & (np.abs(p_world[1]) < 0.55)
        assert on_table.mean() > 0.3, f"only {on_table.mean():.2f} of the depth pixels land on the table top"
        assert p_world[2].min() > -0.76  # nothing below the floor
    if ep["moving.moving"]:
        assert not np.allclose(ep["moving.T_world_cam"][0], ep["moving.T_world_cam"][-1])


def test_nominal_agrees_with_logged_in_free_space(robot) -> None:
    ep = generate_episode(robot, 0, 0, EpisodeConfig(n_frames=48, height=16, width=16, tasks=("reach",)))
    assert not ep["contact"].any()
    for start in (0, 17):
        nominal = _nominal(robot, ep, start)
        assert np.abs(nominal - ep["q"][start:]).max() < 1e-3
    lag = np.abs(raw_trajectory(robot, ep["actions"]) - ep["q"]).max()
    assert lag > 1e-2, "targets should run ahead of the arm, or nominal vs logged proves nothing"


def test_nominal_departs_from_logged_at_contact(robot) -> None:
    cfg = EpisodeConfig(n_frames=96, height=16, width=16, tasks=("push",))
    ep = next(e for e in (generate_episode(robot, 0, i, cfg) for i in range(6)) if e["contact"].sum() >= 3)
    first = int(np.argmax(ep["contact"]))
    start = max(first - 20, 0)
    diff = np.abs(_nominal(robot, ep, start) - ep["q"][start:]).max(axis=1)
    contact = ep["contact"][start:]
    before = diff[:first - start].max()
    assert before < 1e-3
    assert diff[contact].max() > max(10 * before, 1e-3)


def test_raw_trajectory_clips_to_limits(robot) -> None:
    actions = np.stack([robot.q_lower - 1.0, robot.q_upper + 1.0, 0.5 * (robot.q_lower + robot.q_upper)])
    raw = raw_trajectory(robot, actions)
    np.testing.assert_array_equal(raw[0], robot.q_lower)
    np.testing.assert_array_equal(raw[1], robot.q_upper)
    np.testing.assert_array_equal(raw[2], actions[2])
