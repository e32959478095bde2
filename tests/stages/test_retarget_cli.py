"""``h2r retarget`` end to end: a good clip, ``--hand-scale``, and every kind of bad input (exit 2, one line, no
output)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from h2r.cli import main
from h2r.formats.hand_clip import HandClip, save_hand_clip
from h2r.formats.trajectory import load_trajectory, report_path
from retarget.placement import pose_from_xyz_rpy

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "hand_clip.npz"
K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 120.0], [0.0, 0.0, 1.0]])
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])


@pytest.fixture(scope="module")
def keypoints():
    from h2r.robots import load_robot
    from h2r.stages.retargeting import retargeter_for
    from retarget.synthetic import keypoints_from_robot

    robot = load_robot("panda_inspire")
    retargeter = retargeter_for("panda_inspire")
    q = (robot.q_lower + robot.q_upper) / 2 + 0.01 * np.arange(8)[:, None]  # 0.16 rad/s: within every limit
    return keypoints_from_robot(retargeter.kin, retargeter.spec, q, T_CAM_BASE, "right", scale=robot.hand_scale)


def write_clip(path, keypoints, side="right"):
    save_hand_clip(path, HandClip(keypoints=keypoints, fps=16.0, K=K, image_size=(240, 320), side=side))


def test_good_clip_writes_trajectory_report_and_preview(tmp_path, keypoints, capsys):
    clip, out, preview = tmp_path / "clip.npz", tmp_path / "traj.npz", tmp_path / "fit.png"
    write_clip(clip, keypoints)
    base = "--base-pose=" + ",".join(f"{v:.17g}" for v in T_CAM_BASE.ravel())
    code = main(["retarget", str(clip), "--robot", "panda_inspire", "-o", str(out), "--mode", "per-frame",
                 base, "--preview", str(preview)])
    assert code == 0, capsys.readouterr().err
    trajectory = load_trajectory(out)
    assert trajectory.q.shape == (8, 13) and trajectory.robot == "panda_inspire" and trajectory.fps == 16.0
    assert np.allclose(trajectory.T_cam_base, T_CAM_BASE)
    report = json.loads(report_path(out).read_text())
    for key in ("frames", "wrist_pos_err_mm", "wrist_rot_err_deg", "fingertip_err_mm", "joint_limit_violations",
                "velocity_limit_violations", "solve_time_s", "solver", "warnings"):
        assert key in report
    assert report["solver"] == "per-frame" and report["wrist_pos_err_mm"]["max"] < 1.0
    assert preview.stat().st_size > 0


def bad_clips(keypoints) -> dict[str, tuple[dict, str]]:
    base = dict(fps=16.0, K=K, image_size=np.array([240, 320]), side=np.array("right"))
    return {
        "shape": ({**base, "keypoints": keypoints[:, :20]}, "keypoints"),
        "nonfinite": ({**base, "keypoints": np.full_like(keypoints, np.nan)}, "nan"),
        "millimetres": ({**base, "keypoints": keypoints * 1000}, "millimetres"),
        "side": ({**base, "keypoints": keypoints, "side": np.array("middle")}, "side"),
        "empty": ({**base, "keypoints": keypoints[:0]}, "empty"),
        "pickle": ({**base, "keypoints": keypoints, "text": np.array([{"a": 1}], dtype=object)}, "pickle"),
    }


@pytest.mark.parametrize("case", ["shape", "nonfinite", "millimetres", "side", "empty", "pickle"])
def test_bad_clip_is_one_line_exit_2_and_no_output(tmp_path, keypoints, capsys, case):
    arrays, word = bad_clips(keypoints)[case]
    clip, out = tmp_path / "bad.npz", tmp_path / "traj.npz"
    np.savez(clip, **arrays)
    code = main(["retarget", str(clip), "--robot", "panda_inspire", "-o", str(out), "--mode", "per-frame"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("h2r retarget: error:") and word in err.lower(), err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz"]


@pytest.mark.parametrize("extra, word", [
    (["--robot", "no_such_robot"], "panda_inspire"),
    (["--base-pose", "1,2,3"], "base-pose"),
    (["--base-pose", "1,2,x"], "base-pose"),
    (["--preview", "fit.gif"], "preview"),
])
def test_bad_options_are_one_line_exit_2_and_no_output(tmp_path, keypoints, capsys, extra, word):
    clip, out = tmp_path / "clip.npz", tmp_path / "traj.npz"
    write_clip(clip, keypoints)
    code = main(["retarget", str(clip), "-o", str(out), "--mode", "per-frame", *extra])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and word in err, err
    assert not out.exists()


def test_moving_camera_clip_keeps_the_base_fixed_in_the_world(keypoints):
    from h2r.stages.retargeting import retarget_clip
    from retarget.placement import pose_from_xyz_rpy as pose

    T_world_cam = np.array([pose([0.02 * t, -0.01 * t, 0.0, 0.0, 0.01 * t, 0.02 * t]) for t in range(len(keypoints))])
    T_ct_c0 = np.linalg.inv(T_world_cam) @ T_world_cam[0]  # keypoints seen from the moving camera
    moving_kp = np.einsum("tij,tkj->tki", T_ct_c0[:, :3, :3], keypoints) + T_ct_c0[:, None, :3, 3]
    static = HandClip(keypoints=keypoints, fps=16.0, K=K, image_size=(240, 320))
    moving = HandClip(keypoints=moving_kp, fps=16.0, K=K, image_size=(240, 320), T_world_cam=T_world_cam)
    a, _ = retarget_clip(static, "panda_inspire", mode="per-frame", T_cam_base=T_CAM_BASE)
    b, _ = retarget_clip(moving, "panda_inspire", mode="per-frame", T_cam_base=T_CAM_BASE)
    assert np.abs(a.q - b.q).max() < 1e-6


def test_mp4_preview_has_every_frame(tmp_path, keypoints):
    import imageio.v2 as imageio

    clip, out, preview = tmp_path / "clip.npz", tmp_path / "traj.npz", tmp_path / "fit.mp4"
    write_clip(clip, keypoints)
    assert main(["retarget", str(clip), "-o", str(out), "--mode", "per-frame", "--preview", str(preview)]) == 0
    with imageio.get_reader(preview) as reader:
        assert sum(1 for _ in reader) == len(keypoints)


def test_example_clip_auto_scale_beats_the_fixed_one_on_allegro(tmp_path, capsys):
    """Issue 22: mean fingertip error <= 10 mm with the automatic scale (45 mm class at the fixed 1.6); the hand
    alone (the grasp terms are off unless --grasp)."""
    errors = {}
    for scale in ("auto", "1.6"):
        out = tmp_path / f"traj_{scale}.npz"
        assert main(["retarget", str(EXAMPLE), "--robot", "panda_allegro", "-o", str(out), "--hand-scale", scale]) == 0
        report = json.loads(out.with_suffix(".report.json").read_text())
        errors[scale] = report["fingertip_err_mm"]["mean"]
        assert report["hand_scale"]["source"] == ("auto" if scale == "auto" else "given")
        assert report["fingertip_err_human_mm"]["mean"] == pytest.approx(errors[scale] / report["hand_scale"]["value"])
        assert report["wrist_pos_err_mm"]["mean"] < 0.05
        assert report["joint_limit_violations"] == 0 and report["velocity_limit_violations"] == 0
    assert errors["auto"] <= 10.0 < errors["1.6"]
    assert "hand scale" in capsys.readouterr().out


@pytest.mark.parametrize("value", ["-1", "0", "big", "nan"])
def test_bad_hand_scale_is_a_usage_error_exit_2(tmp_path, capsys, value):
    out = tmp_path / "traj.npz"
    code = main(["retarget", str(EXAMPLE), "-o", str(out), f"--hand-scale={value}"])
    err = capsys.readouterr().err
    assert code == 2 and "--hand-scale" in err.splitlines()[0] and "Traceback" not in err, err
    assert not out.exists()
