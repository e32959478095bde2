"""``h2r convert`` with a two-arm robot: a clip whose hands do not match the robot's arms is one line (exit 2)
before any work, given base poses (one per arm) are used as given, and a simulated two-hand clip converts end to
end within the issue's bounds (slow)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from h2r.cli import main
from h2r.formats.bimanual_trajectory import load_bimanual_trajectory
from h2r.formats.hand_clip import HandClip, save_hand_clip
from h2r.pipeline import ConvertConfig, retarget_stage
from h2r.robots.bimanual import load_bimanual
from h2r.stages.retargeting import retargeter_for
from retarget.placement import pose_from_xyz_rpy
from retarget.synthetic import keypoints_from_robot, smooth_joint_motion

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
FPS = 16.0
T_CAM_WORLD = pose_from_xyz_rpy([0.0, 0.3, 1.3, -np.pi / 2 - 0.5, 0.0, 0.0])  # looking down at the table


def _mismatch_clip(tmp_path, two_hands: bool) -> str:
    rng = np.random.default_rng(0)
    right = rng.uniform(-0.05, 0.05, (3, 21, 3)) + np.array([0.1, 0.0, 0.6])
    clip = HandClip(keypoints=right, fps=FPS, K=K, image_size=(480, 640), side="right",
                    second_keypoints=right + np.array([-0.2, 0.0, 0.0]) if two_hands else None)
    save_hand_clip(tmp_path / "clip.npz", clip)
    return str(tmp_path / "clip.npz")


@pytest.mark.parametrize("two_hands, robot, extra, needles", [
    (False, "bimanual_panda_inspire", [], ("one-hand clip (right)", "has two arms", "--robot panda_inspire")),
    (True, "panda_inspire", [], ("two-hand clip", "has one arm", "--hand right or --hand left",
                                 "bimanual_panda_inspire")),
    (True, "bimanual_panda_gripper", ["--hand", "left"], ("follows both hands", "--robot panda_gripper --hand left")),
])
def test_hands_that_do_not_match_the_arms_are_one_line_and_exit_2(tmp_path, capsys, two_hands, robot, extra,
                                                                  needles):
    out = tmp_path / "out"
    code = main(["convert", _mismatch_clip(tmp_path, two_hands), "--robot", robot, "-o", str(out), "--no-generate",
                 *extra])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert all(needle in err for needle in needles), err
    assert not out.exists()


def test_base_pose_once_for_two_arms_is_refused(tmp_path, capsys):
    code = main(["convert", _mismatch_clip(tmp_path, True), "--robot", "bimanual_panda_inspire", "-o",
                 str(tmp_path / "out"), "--no-generate", "--base-pose=0,0,1,0,0,0"])
    err = capsys.readouterr().err
    assert code == 2 and "one base pose per arm" in err and len(err.strip().splitlines()) == 1, err


def test_given_base_poses_place_each_arm_and_its_hand_is_followed():
    """A two-hand clip made from each arm's own motion at known bases: given those bases (right, left), both
    wrists come back within 5 mm and 3 degrees, and the trajectory stands each arm where it was told."""
    pair = load_bimanual("bimanual_panda_inspire")
    frames = 24
    bases, hands = {}, {}
    for k, (side, sign) in enumerate((("right", 1.0), ("left", -1.0))):
        arm = retargeter_for(pair.arms[side].name)
        bases[side] = T_CAM_WORLD @ pose_from_xyz_rpy([sign * 0.35, 0.0, 0.0, 0.0, 0.0, np.pi / 2])
        q = smooth_joint_motion(arm.spec, frames, FPS, seed=5 + k)
        hands[side] = keypoints_from_robot(arm.kin, arm.spec, q, bases[side], side, arm.spec.hand_scale)
    clip = HandClip(keypoints=hands["right"], fps=FPS, K=K, image_size=(480, 640), side="right",
                    second_keypoints=hands["left"])
    given = np.stack([bases["right"], bases["left"]])
    trajectory, report = retarget_stage(clip, ConvertConfig(robot=pair.name, T_cam_base=given.tolist(),
                                                            hand_scale=1.0), pair)
    assert report["placement"] == "given"
    for side in ("right", "left"):
        np.testing.assert_allclose(trajectory.arms[side].T_cam_base, bases[side], atol=1e-12)
        assert report[side]["wrist_pos_err_mm"]["max"] < 5.0 and report[side]["wrist_rot_err_deg"]["max"] < 3.0
        assert report[side]["joint_limit_violations"] == 0


@pytest.fixture(scope="module")
def two_hand_clip(tmp_path_factory):
    from h2r.formats.scene_truth import save_simulated_clip
    from h2r.sim.humansim import HumanSimConfig, simulate_clip

    path = tmp_path_factory.mktemp("clip") / "lift.npz"
    save_simulated_clip(path, *simulate_clip(3, 0, HumanSimConfig(height=120, width=208,
                                                                  tasks=("bimanual_lift",))))
    return path


@pytest.mark.slow  # a simulated 81-frame clip, both arms solved and rendered
def test_a_simulated_two_hand_clip_converts_within_the_issues_bounds(tmp_path, capsys, two_hand_clip):
    out = tmp_path / "out"
    assert main(["convert", str(two_hand_clip), "--robot", "bimanual_panda_inspire", "-o", str(out),
                 "--no-generate"]) == 0
    printed = capsys.readouterr().out
    assert "right arm panda_inspire" in printed and "left arm panda_inspire_left" in printed
    report = json.loads((out / "report.json").read_text())
    r = report["retarget"]
    for side in ("right", "left"):
        assert r[side]["wrist_pos_err_mm"]["max"] < 5.0 and r[side]["wrist_rot_err_deg"]["max"] < 3.0, r[side]
        assert r[side]["joint_limit_violations"] == 0 and r[side]["velocity_limit_violations"] == 0
    assert r["frames"] == 81 and r["arm_gap_mm"]["min"] > 20.0 and r["frames_below_min_gap"] == 0
    assert r["solve_cpu_s"] <= 3.0, r["solve_cpu_s"]
    trajectory = load_bimanual_trajectory(out / "trajectory.npz")
    assert trajectory.robot == "bimanual_panda_inspire" and trajectory.q.shape[0] == 81
    meta = json.loads((out / "streams" / "meta.json").read_text())
    assert meta["seg_links"][0].startswith("right/") and meta["seg_links"][-1].startswith("left/")
    assert report["render"]["eef_pixels_mean"] > 0
