"""``h2r retarget`` and ``h2r render`` with a two-arm robot: a two-hand clip made from each arm's own motion at known
bases retargets to a two-arm trajectory (both wrists back on their targets, the joints of
`h2r.stages.retargeting.retarget_bimanual_clip` for the same options), renders with both arms named and both hands in
the end-effector depth, and the wrong number of base poses or hands is one line, exit 2."""

from __future__ import annotations

import json

import imageio.v2 as imageio
import numpy as np
import pytest

from h2r.cli import main
from h2r.formats.bimanual_trajectory import load_bimanual_trajectory
from h2r.formats.hand_clip import HandClip, load_hand_clip, save_hand_clip
from h2r.formats.streams import load_streams
from h2r.formats.trajectory import report_path
from h2r.formats.video import read_mp4
from h2r.retarget_preview import HUMAN, LEGEND_PX, TILE_PX
from h2r.robots.bimanual import load_bimanual
from h2r.stages.retargeting import retarget_bimanual_clip, retargeter_for
from render import look_at
from retarget.placement import pose_from_xyz_rpy
from retarget.synthetic import keypoints_from_robot, smooth_joint_motion

ROBOT = "bimanual_panda_inspire"
H, W = 120, 160
K = np.array([[125.0, 0.0, 80.0], [0.0, 125.0, 60.0], [0.0, 0.0, 1.0]])
FPS, FRAMES = 16.0, 12


def _pose_option(T: np.ndarray) -> str:
    return "--base-pose=" + ",".join(f"{v:.17g}" for v in T.ravel())


def _joints_filled(keypoints: np.ndarray) -> np.ndarray:
    """``keypoints (T, 21, 3)`` with the joints the robot does not map (NaN) midway between their chain neighbours,
    as a whole hand (`h2r convert` wants every keypoint of some frame)."""
    filled = keypoints.copy()
    for k in np.nonzero(np.isnan(keypoints[0]).any(axis=-1))[0]:
        filled[:, k] = (keypoints[:, k - 1] + keypoints[:, k + 1]) / 2
    return filled


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A two-hand clip (random rgb, both hands in view) of each arm's smooth motion on its base, and the bases in
    the camera frame (right, left)."""
    pair = load_bimanual(ROBOT)
    T_world_base, hands_world = {}, {}
    for k, (side, x_m) in enumerate((("right", 0.35), ("left", -0.35))):
        arm = retargeter_for(pair.arms[side])
        T_world_base[side] = pose_from_xyz_rpy([x_m, 0.0, 0.0, 0.0, 0.0, np.pi / 2])
        q = smooth_joint_motion(arm.spec, FRAMES, FPS, seed=5 + k)
        hands_world[side] = _joints_filled(keypoints_from_robot(arm.kin, arm.spec, q, T_world_base[side], side,
                                                                arm.spec.hand_scale))
    mid = np.nanmean(np.concatenate(list(hands_world.values())), axis=(0, 1))
    T_cam_world = np.linalg.inv(look_at(mid + np.array([0.0, -1.2, 0.6]), mid, np.array([0.0, 0.0, 1.0])))
    hands = {side: kp @ T_cam_world[:3, :3].T + T_cam_world[:3, 3] for side, kp in hands_world.items()}
    rgb = np.random.default_rng(0).integers(0, 256, (FRAMES, H, W, 3), dtype=np.uint8)
    path = tmp_path_factory.mktemp("clip") / "two_hands.npz"
    save_hand_clip(path, HandClip(keypoints=hands["right"], fps=FPS, K=K, image_size=(H, W), side="right",
                                  second_keypoints=hands["left"], rgb=rgb))
    return path, {side: T_cam_world @ T for side, T in T_world_base.items()}


@pytest.fixture(scope="module")
def retargeted(scene, tmp_path_factory):
    """``h2r retarget`` of the two-hand clip at the given bases (``--grasp``: ignored for two arms), its stdout."""
    clip, bases = scene
    out = tmp_path_factory.mktemp("retarget")
    code = main(["retarget", str(clip), "--robot", ROBOT, "-o", str(out / "traj.npz"), _pose_option(bases["right"]),
                 _pose_option(bases["left"]), "--hand-scale", "1.0", "--grasp", "--preview", str(out / "fit.png")])
    assert code == 0
    return out


def test_retarget_writes_a_two_arm_trajectory_whose_wrists_are_on_their_targets(scene, retargeted, capsys):
    _, bases = scene
    trajectory = load_bimanual_trajectory(retargeted / "traj.npz")
    assert trajectory.robot == ROBOT and len(trajectory.q) == FRAMES
    report = json.loads(report_path(retargeted / "traj.npz").read_text())
    assert report["placement"] == "given" and report["arms"] == {"right": "panda_inspire",
                                                                 "left": "panda_inspire_left"}
    assert report["grasp"] == {"why": "off: two-arm retargeting has no grasp terms yet", "enabled": False}
    for side in ("right", "left"):
        np.testing.assert_allclose(trajectory.arms[side].T_cam_base, bases[side], atol=1e-12)
        arm = report[side]
        assert arm["wrist_pos_err_mm"]["max"] < 5.0 and arm["wrist_rot_err_deg"]["max"] < 3.0, arm
        assert arm["joint_limit_violations"] == 0 and arm["hand_scale"]["value"] == 1.0


def test_retarget_gives_the_joints_of_convert_and_of_the_two_arm_problem_for_the_same_options(scene, retargeted,
                                                                                              tmp_path):
    clip, bases = scene
    q = load_bimanual_trajectory(retargeted / "traj.npz").q
    expected, _ = retarget_bimanual_clip(load_hand_clip(clip), load_bimanual(ROBOT), "trajectory", bases, 1.0)
    np.testing.assert_allclose(q, expected.q, atol=1e-9)
    assert main(["convert", str(clip), "--robot", ROBOT, "-o", str(tmp_path / "out"), "--no-generate",
                 _pose_option(bases["right"]), _pose_option(bases["left"]), "--hand-scale", "1.0"]) == 0
    np.testing.assert_allclose(q, load_bimanual_trajectory(tmp_path / "out" / "trajectory.npz").q, atol=1e-9)


def test_the_preview_draws_both_hands(retargeted):
    image = imageio.imread(retargeted / "fit.png")
    tile = image[:TILE_PX, :TILE_PX]
    xs = np.nonzero((tile == HUMAN).all(axis=-1))[1]
    assert image.shape[0] == 2 * TILE_PX + LEGEND_PX
    assert xs.min() < TILE_PX / 3 and xs.max() > 2 * TILE_PX / 3  # a hand on each side of the first tile


def test_render_of_the_two_arm_trajectory_names_both_arms_and_sees_both_hands(scene, retargeted, capsys):
    clip, _ = scene
    out = retargeted / "streams"
    assert main(["render", str(retargeted / "traj.npz"), "--clip", str(clip), "-o", str(out)]) == 0
    bundle = load_streams(out)
    links, is_eef = bundle.meta["seg_links"], np.array(bundle.meta["seg_is_eef"])
    assert {link.split("/")[0] for link in links} == {"right", "left"}
    for side in ("right", "left"):
        eef_parts = [k for k, link in enumerate(links) if link.startswith(side + "/") and is_eef[k]]
        assert ((bundle.eef_depth > 0) & np.isin(bundle.robot_seg, eef_parts)).sum() > 50, side


def test_generate_reads_the_two_arm_trajectory_render_recorded(scene, retargeted, tmp_path):
    from worldmodel.checkpoint import build_model, save_checkpoint
    from worldmodel.config import TinyModelConfig, TrainConfig

    clip, _ = scene
    streams = tmp_path / "streams"
    assert main(["render", str(retargeted / "traj.npz"), "--clip", str(clip), "-o", str(streams)]) == 0
    model = save_checkpoint(tmp_path / "tiny", build_model(TinyModelConfig(frames=4, height=32, width=56, dim=32,
                                                                            depth=1, heads=2)),
                            TrainConfig(), step=0, code_version="test")
    out = tmp_path / "generated.mp4"
    assert main(["generate", str(streams), "--model", str(model), "--clip", str(clip), "-o", str(out),
                 "--steps", "1"]) == 0
    assert read_mp4(out)[0].shape == (FRAMES, H, W, 3)


def test_a_two_arm_robot_yaml_is_recorded_by_its_path_so_render_finds_it(scene, tmp_path):
    clip, bases = scene
    robot = tmp_path / "my_pair.yaml"
    robot.write_text("name: my_pair\narms: {right: panda_inspire, left: panda_inspire_left}\n")
    traj = tmp_path / "traj.npz"
    assert main(["retarget", str(clip), "--robot", str(robot), "-o", str(traj), "--mode", "per-frame",
                 _pose_option(bases["right"]), _pose_option(bases["left"])]) == 0
    assert load_bimanual_trajectory(traj).robot == str(robot)
    assert main(["render", str(traj), "--clip", str(clip), "-o", str(tmp_path / "streams")]) == 0
    assert json.loads((tmp_path / "streams" / "meta.json").read_text())["robot"] == "my_pair"


def test_render_of_a_two_arm_trajectory_on_a_one_hand_clip_is_one_line_exit_2(scene, retargeted, tmp_path, capsys):
    clip, _ = scene
    one_hand = tmp_path / "right.npz"
    save_hand_clip(one_hand, load_hand_clip(clip).one_hand("right"))
    code = main(["render", str(retargeted / "traj.npz"), "--clip", str(one_hand), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "two-arm trajectory" in err, err
    assert "one-hand clip" in err and not (tmp_path / "out").exists()


@pytest.mark.parametrize("robot, poses, needle", [
    (ROBOT, 1, "one base pose per arm"),
    (ROBOT, 3, "given 3 times"),
    ("panda_inspire", 2, "has one arm"),
])
def test_the_wrong_number_of_base_poses_is_one_line_exit_2(scene, tmp_path, capsys, robot, poses, needle):
    clip, bases = scene
    hand = ["--hand", "right"] if robot == "panda_inspire" else []
    code = main(["retarget", str(clip), "--robot", robot, "-o", str(tmp_path / "traj.npz"), *hand,
                 *[_pose_option(bases["right"])] * poses])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err, err
    assert not (tmp_path / "traj.npz").exists()


def test_hand_with_a_two_arm_robot_is_one_line_exit_2(scene, tmp_path, capsys):
    """(A clip whose number of hands is not the robot's number of arms: `test_bimanual_retarget.py`.)"""
    code = main(["retarget", str(scene[0]), "--robot", ROBOT, "-o", str(tmp_path / "traj.npz"), "--hand", "left"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "follows both hands" in err, err
    assert not (tmp_path / "traj.npz").exists()
