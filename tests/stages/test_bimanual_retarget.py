"""Both arms in one problem: round trips on two-hand clips made from the robots' own motion, the arm-arm
clearance (its gaps against a brute-force distance), and automatic placement of both bases."""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
import pytest

from h2r.stages.retargeting import retargeter_for
from retarget.bimanual import BimanualRetargeter
from retarget.placement import UP_CAM, pose_from_xyz_rpy
from retarget.synthetic import keypoints_from_robot, smooth_joint_motion

FPS, FRAMES = 30.0, 81
T_CAM_WORLD = pose_from_xyz_rpy([0.0, 0.3, 1.3, -np.pi / 2 - 0.5, 0.0, 0.0])  # looking down at the table


@pytest.fixture(scope="module")
def pair() -> BimanualRetargeter:
    return BimanualRetargeter(retargeter_for("panda_inspire"), retargeter_for("panda_inspire_left"))


def bases(separation_m: float) -> dict[str, np.ndarray]:
    """Both bases on the table, facing the same way, ``separation_m`` apart."""
    return {side: T_CAM_WORLD @ pose_from_xyz_rpy([sign * separation_m / 2, 0.0, 0.0, 0.0, 0.0, np.pi / 2])
            for side, sign in (("right", 1.0), ("left", -1.0))}


def two_hand_clip(pair: BimanualRetargeter, separation_m: float, seed: int):
    """(hands, true q per arm, true bases): keypoints from each arm's own smooth motion."""
    T_cam_base = bases(separation_m)
    q = {side: smooth_joint_motion(arm.spec, FRAMES, FPS, seed=seed + 100 * k)
         for k, (side, arm) in enumerate(pair.arms.items())}
    hands = {side: keypoints_from_robot(arm.kin, arm.spec, q[side], T_cam_base[side], side, arm.spec.hand_scale)
             for side, arm in pair.arms.items()}
    return hands, q, T_cam_base


def test_round_trip_tracks_both_wrists_and_keeps_the_arms_apart(pair):
    hands, q_true, T_cam_base = two_hand_clip(pair, 0.6, seed=13)  # the arms pass within 10 cm of each other
    start = time.process_time()
    result = pair.retarget(hands, FPS, T_cam_base=T_cam_base)
    cpu_s = time.process_time() - start
    report = result.report
    for side in ("right", "left"):
        arm = report[side]
        assert arm["wrist_pos_err_mm"]["max"] < 5.0 and arm["wrist_rot_err_deg"]["max"] < 3.0, (side, arm)
        assert arm["joint_limit_violations"] == 0 and arm["velocity_limit_violations"] == 0
        assert result.q[side].shape == q_true[side].shape
    assert report["clearance_pairs"] > 0  # the clearance terms were on
    assert report["arm_gap_mm"]["min"] > 20.0 and report["frames_below_min_gap"] == 0
    assert cpu_s < 3.0, cpu_s


def test_arms_that_would_collide_are_kept_apart(pair):
    hands, q_true, T_cam_base = two_hand_clip(pair, 0.5, seed=13)
    T_right_left = np.linalg.inv(T_cam_base["right"]) @ T_cam_base["left"]
    truth_gap = pair.min_gaps(np.concatenate([q_true["right"], q_true["left"]], axis=1), T_right_left)
    assert truth_gap.min() < 0.02  # the human motion itself brings the robot arms together
    result = pair.retarget(hands, FPS, T_cam_base=T_cam_base)
    q = np.concatenate([result.q["right"], result.q["left"]], axis=1)
    assert pair.min_gaps(q, T_right_left).min() > 0.02
    assert result.report["arm_gap_mm"]["min"] > 20.0


def _segment_points(world_a: np.ndarray, world_b: np.ndarray, n: int = 120) -> np.ndarray:
    return world_a + np.linspace(0.0, 1.0, n)[:, None] * (world_b - world_a)


def _capsule_ends_pinocchio(arm, capsules, q: np.ndarray, T: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Capsule ends by Pinocchio's forward kinematics (not CasADi), posed by ``T``."""
    model = arm.kin.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    ends = []
    for frame_a, a, frame_b, b, _ in capsules:
        points = [data.oMf[model.getFrameId(f)].act(np.array(p)) for f, p in ((frame_a, a), (frame_b, b))]
        ends.append(tuple(T[:3, :3] @ p + T[:3, 3] for p in points))
    return ends


def test_gaps_match_a_brute_force_distance(pair):
    rng = np.random.default_rng(3)
    right, left = pair.arms["right"], pair.arms["left"]
    caps_r, caps_l = pair.geometry.capsules
    for trial in range(2):
        q_r = rng.uniform(right.spec.q_lower, right.spec.q_upper)
        q_l = rng.uniform(left.spec.q_lower, left.spec.q_upper)
        T_right_left = pose_from_xyz_rpy([rng.uniform(0.3, 0.7), rng.uniform(-0.2, 0.2), 0.0, 0.0, 0.0,
                                          rng.uniform(-np.pi, np.pi)])
        gaps = pair.geometry.all_gaps(np.concatenate([q_r, q_l])[None], T_right_left)[0]
        ends_r = _capsule_ends_pinocchio(right, caps_r, q_r, np.eye(4))
        ends_l = _capsule_ends_pinocchio(left, caps_l, q_l, T_right_left)
        for k, (i, j) in enumerate(pair.geometry.all_pairs):
            a, b = _segment_points(*ends_r[i]), _segment_points(*ends_l[j])
            brute = np.linalg.norm(a[:, None] - b[None], axis=2).min() - caps_r[i][4] - caps_l[j][4]
            step = max(np.linalg.norm(np.subtract(*ends_r[i])), np.linalg.norm(np.subtract(*ends_l[j]))) / 119
            # sampling can only overestimate the distance, by at most half a step; 1e-4 for the smoothing epsilon
            assert brute - step / 2 - 1e-4 <= gaps[k] <= brute + 1e-4, (trial, i, j, gaps[k], brute)


def test_automatic_placement_puts_both_bases_on_one_level_plane(pair):
    hands, _, _ = two_hand_clip(pair, 0.6, seed=10)
    result = pair.retarget(hands, FPS, mode="per-frame", table_height_m=-0.2)
    up = UP_CAM
    for side, T in result.T_cam_base.items():
        np.testing.assert_allclose(T[:3, 2], up, atol=1e-9)  # upright
        assert abs(T[:3, 3] @ up + 0.2) < 1e-9, side  # on the table plane
    assert result.report["arm_gap_mm"]["min"] > 20.0
    for side in ("right", "left"):
        assert result.report[side]["joint_limit_violations"] == 0


def _clip_file(tmp_path, two_hands: bool):
    from h2r.formats.hand_clip import HandClip, save_hand_clip

    rng = np.random.default_rng(0)
    right = rng.uniform(-0.05, 0.05, (3, 21, 3)) + np.array([0.1, 0.0, 0.6])
    left = right + np.array([-0.2, 0.0, 0.0])
    K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
    clip = HandClip(keypoints=right, fps=30.0, K=K, image_size=(480, 640), side="right",
                    second_keypoints=left if two_hands else None)
    save_hand_clip(tmp_path / "clip.npz", clip)
    return str(tmp_path / "clip.npz")


@pytest.mark.parametrize("two_hands, robot, needles", [
    (False, "bimanual_panda_inspire", ("one-hand clip (right)", "has two arms", "--robot panda_inspire")),
    (True, "panda_inspire", ("two-hand clip", "has one arm", "--hand right or --hand left", "bimanual_panda_inspire")),
])
def test_cli_hand_count_mismatch_gets_one_line_and_exit_2(tmp_path, capsys, two_hands, robot, needles):
    from h2r.cli import main

    code = main(["retarget", _clip_file(tmp_path, two_hands), "--robot", robot, "-o", str(tmp_path / "q.npz")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert all(needle in err for needle in needles), err
    assert not (tmp_path / "q.npz").exists()


def test_a_handover_is_placed_so_that_the_arms_pass_each_other_on_target():
    """Bases clear at rest can still cross the arms once they move (they would then trade wrist accuracy for
    clearance): the placement checks the gap along its quick fits too."""
    from h2r.pipeline import ConvertConfig, retarget_stage
    from h2r.sim.humansim import HumanSimConfig, plan_clip, render_clip

    cfg = HumanSimConfig(height=64, width=112, n_frames=81, tasks=("handover",))
    clip, _ = render_clip(plan_clip(5, 1, cfg), cfg)
    _, report = retarget_stage(clip, ConvertConfig(robot="bimanual_panda_inspire"))
    for side in ("right", "left"):
        assert report[side]["wrist_pos_err_mm"]["max"] < 5.0 and report[side]["wrist_rot_err_deg"]["max"] < 3.0, side
        assert report[side]["joint_limit_violations"] == report[side]["velocity_limit_violations"] == 0
    assert report["arm_gap_mm"]["min"] > 20.0 and report["frames_below_min_gap"] == 0
