"""``h2r convert`` closes the fingers on a simulated human clip's objects (issue 22), as ``h2r retarget`` does;
without ``--grasp`` the trajectory is the hand-alone one bit for bit; a plain hand clip says no geometry is known."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from tiny_inputs import EXAMPLE

from h2r.cli import main
from h2r.formats.hand_clip import load_hand_clip
from h2r.formats.scene_truth import load_scene_truth, save_simulated_clip
from h2r.formats.trajectory import load_trajectory
from h2r.pipeline import ConvertConfig, retarget_stage
from h2r.stages.retargeting import GRASP_OFF, GRASP_UNKNOWN, grasp_truth, retarget_clip

STEP = 4
FRAMES = np.arange(36, 81, STEP)  # the example's lift (object2 leaves the table at frame 48), every 4th frame


@pytest.fixture(scope="module")
def lift_clip(tmp_path_factory):
    """The example's lift, 12 frames at half its image size, with its scene truth."""
    clip, truth = load_hand_clip(EXAMPLE), load_scene_truth(EXAMPLE)
    short = dataclasses.replace(
        clip, keypoints=clip.keypoints[FRAMES], fps=clip.fps / STEP, rgb=clip.rgb[FRAMES, ::2, ::2],
        depth=clip.depth[FRAMES, ::2, ::2], hand_mask=clip.hand_mask[FRAMES, ::2, ::2],
        T_world_cam=clip.T_world_cam[FRAMES], K=clip.K / np.array([[2.0], [2.0], [1.0]]),
        image_size=(clip.image_size[0] // 2, clip.image_size[1] // 2))
    truth = dataclasses.replace(truth, T_world_object=truth.T_world_object[FRAMES],
                                object_seg=truth.object_seg[FRAMES, ::2, ::2])
    path = tmp_path_factory.mktemp("humansim") / "lift.npz"
    save_simulated_clip(path, short, truth)
    return path


@pytest.fixture(scope="module")
def converted(lift_clip, tmp_path_factory):
    """``h2r convert --no-generate`` of the lift, with and without ``--grasp``: (report, trajectory) each."""
    out = {}
    for name, flags in (("on", ["--grasp"]), ("off", [])):
        folder = tmp_path_factory.mktemp(f"convert_{name}") / "out"
        assert main(["convert", str(lift_clip), "-o", str(folder), "--no-generate", *flags]) == 0
        out[name] = json.loads((folder / "report.json").read_text()), load_trajectory(folder / "trajectory.npz")
    return out


def test_convert_report_says_whether_the_grasp_terms_were_on(converted):
    on, off = converted["on"][0]["retarget"]["grasp"], converted["off"][0]["retarget"]["grasp"]
    assert on["enabled"] is True and on["objects"] == 3 and on["why"] == "on: 3 objects of the clip's scene"
    assert on["held_frames"] > 0 and on["held_objects"] == ["object2"]
    assert off["enabled"] is False and off["why"] == GRASP_OFF


def test_without_grasp_it_is_the_hand_alone_trajectory_bit_for_bit(converted, lift_clip):
    """The trajectory convert wrote before the grasp terms reached it: the clip retargeted with no objects."""
    alone, _ = retarget_clip(load_hand_clip(lift_clip), ConvertConfig().robot)
    off, on = converted["off"][1], converted["on"][1]
    assert np.array_equal(off.q, alone.q) and np.array_equal(off.T_cam_base, alone.T_cam_base)
    assert np.abs(on.q - off.q).max() > 1e-3  # the grasp terms did reach the solver


def test_a_plain_hand_clip_has_no_geometry_known(short_clip, tmp_path):
    """A hand clip with no scene truth, a folder, a video and a clip with no source file: grasp terms off, said so."""
    clip = load_hand_clip(short_clip)
    _, report = retarget_stage(clip, ConvertConfig(mode="per-frame", grasp=True), source=short_clip)
    assert report["grasp"]["enabled"] is False and report["grasp"]["why"] == GRASP_UNKNOWN
    (tmp_path / "clip.mp4").write_bytes(b"")
    for source in (short_clip, tmp_path, tmp_path / "clip.mp4", None):
        assert grasp_truth(source, clip, grasp=True) == (None, GRASP_UNKNOWN)
    assert grasp_truth(short_clip, clip, grasp=False) == (None, GRASP_OFF)


def test_retarget_decides_as_convert_does(converted, lift_clip, tmp_path, capsys):
    """``h2r retarget`` on the same clip: the same grasp decision, so the same trajectory."""
    out = tmp_path / "traj.npz"
    assert main(["retarget", str(lift_clip), "-o", str(out), "--grasp"]) == 0
    assert "grasp: on: 3 objects of the clip's scene" in capsys.readouterr().out
    assert np.array_equal(load_trajectory(out).q, converted["on"][1].q)
