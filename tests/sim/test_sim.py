"""Simulated episodes: determinism, camera/depth conventions, nominal vs logged trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from h2r.robots import load_robot
from h2r.sim.episode import EpisodeConfig, generate_episode
from h2r.stages.nominalization import nominal_trajectory, raw_trajectory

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


@pytest.mark.slow  # two 96-frame episodes
def test_a_welded_grasp_is_bit_identical_for_one_seed() -> None:
    robot = load_robot("panda_inspire")
    cfg = EpisodeConfig(height=16, width=16, tasks=("pick_place",))
    a, b = generate_episode(robot, 0, 2, cfg), generate_episode(robot, 0, 2, cfg)
    assert a["grasp_weld"].any(), "the episode should hold a welded grasp"
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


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


def _lift_and_shift(ep) -> tuple[np.ndarray, np.ndarray]:
    p = ep["T_world_object"][:, :, :3, 3]
    return (p[:, :, 2] - p[0, :, 2]).max(axis=0), np.linalg.norm(p[-1, :, :2] - p[0, :, :2], axis=-1)


def _relative_to_hand(ep, robot, k: int) -> np.ndarray:
    """Object k's position (T, 3) in the ee frame, from the logged joints (Pinocchio FK, independent of MuJoCo)."""
    out = []
    for q, T_world_object in zip(ep["q"], ep["T_world_object"][:, k]):
        T_base_ee = robot.frame_pose(q, robot.ee_frame)
        out.append(np.linalg.solve(T_base_ee, T_world_object[:, 3])[:3])
    return np.array(out)


def test_dexterous_grasp_lifts_with_a_stated_weld() -> None:
    robot = load_robot("panda_inspire")
    ep = generate_episode(robot, 0, 1, EpisodeConfig(height=16, width=16, tasks=("pick_place",)))
    lift, _ = _lift_and_shift(ep)
    k = int(np.argmax(lift))
    assert lift[k] >= 0.05, f"the hand should lift the object >= 5 cm, got {lift[k]:.3f} m"
    weld = ep["grasp_weld"][:, k]
    assert weld.any() and not weld[-1], "welded during the carry, released at the end"
    assert not ep["grasp_weld"][:, np.arange(len(lift)) != k].any(), "only the grasped object is welded"
    assert (ep["grip"][weld] >= 0.5).all(), "the weld holds only while the hand is commanded closed"
    held = np.nonzero(weld)[0]
    relative = _relative_to_hand(ep, robot, k)[held[0] + 1:held[-1] + 1]
    assert np.abs(relative - relative[0]).max() < 0.01, "a held object keeps its place in the hand"
    assert ep["contact"][held[0]], "the weld switches on at a touch"


@pytest.mark.slow  # one more 96-frame episode
def test_without_the_weld_the_dexterous_hand_does_not_lift() -> None:
    robot = load_robot("panda_inspire")
    cfg = EpisodeConfig(height=16, width=16, tasks=("pick_place",), grasp_weld=False)
    ep = generate_episode(robot, 0, 1, cfg)
    assert not ep["grasp_weld"].any() and _lift_and_shift(ep)[0].max() < 0.05


def test_push_moves_an_object_without_welding() -> None:
    robot = load_robot("panda_inspire")
    ep = generate_episode(robot, 0, 2, EpisodeConfig(height=16, width=16, tasks=("push",)))
    assert _lift_and_shift(ep)[1].max() >= 0.03 and not ep["grasp_weld"].any()


def test_object_segmentation_matches_the_projected_object_centres(robot) -> None:
    ep = generate_episode(robot, 2, 0, EpisodeConfig(n_frames=4, height=96, width=128))
    hits = 0
    for cam in ep["cameras"]:
        K, T_world_cam, seg = ep[f"{cam}.K"], ep[f"{cam}.T_world_cam"][-1], ep[f"{cam}.object_seg"][-1]
        assert seg.dtype == np.uint8 and seg.max() <= len(ep["object_names"])
        for k, T_world_object in enumerate(ep["T_world_object"][-1]):
            p_cam = np.linalg.solve(T_world_cam, T_world_object[:, 3])[:3]
            u, v = np.rint((K @ p_cam)[:2] / p_cam[2]).astype(int)
            if 0 <= v < 96 and 0 <= u < 128 and not ep[f"{cam}.robot_mask"][-1, v, u]:
                assert seg[v, u] == k + 1, f"camera {cam}: object {k}'s centre shows label {seg[v, u]}"
                hits += 1
    assert hits >= 2, "some object centres should be in view"
