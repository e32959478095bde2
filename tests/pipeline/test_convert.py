"""`h2r convert` end to end: outputs, videos, robot placement in the image, bad input, atomicity."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from tiny_inputs import EXAMPLE, FRAMES

from h2r.cli import main
from h2r.formats.hand_clip import HandClip, load_hand_clip, save_hand_clip
from h2r.formats.streams import load_streams
from h2r.formats.trajectory import load_trajectory
from h2r.formats.video import read_mp4
from render import Camera


def _convert(*args: str) -> int:
    return main(["convert", *args])


def test_streams_only_conversion_writes_every_output(short_clip, tmp_path, capsys):
    out = tmp_path / "out"
    assert _convert(str(short_clip), "-o", str(out), "--no-generate", "--json") == 0
    summary = json.loads(capsys.readouterr().out)
    assert {"composite.mp4", "preview.mp4", "streams", "trajectory.npz", "report.json"} <= set(summary["outputs"])
    assert "robot_video.mp4" not in summary["outputs"]
    for name in summary["outputs"]:
        assert (out / name).exists(), name
    report = json.loads((out / "report.json").read_text())
    assert report["frames"] == FRAMES and report["robot"] == "panda_inspire"
    assert set(report["timings_s"]) >= {"load", "retarget", "render"}
    composite, fps = read_mp4(out / "composite.mp4")
    assert composite.shape[0] == FRAMES and fps == pytest.approx(16.0)
    trajectory = load_trajectory(out / "trajectory.npz")
    assert trajectory.q.shape[0] == FRAMES


def test_robot_covers_the_projected_wrist_track(short_clip, tmp_path):
    out = tmp_path / "out"
    assert _convert(str(short_clip), "-o", str(out), "--no-generate") == 0
    clip, bundle = load_hand_clip(short_clip), load_streams(out / "streams")
    camera = Camera(clip.K, *clip.image_size)
    uv = np.rint(camera.project(clip.keypoints[:, 0])).astype(int)  # (T, 2) wrist pixels
    H, W = clip.image_size
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)
    assert inside.all()
    robot = bundle.robot_seg >= 0
    # The robot's wrist sits where the human wrist was: within a few pixels of robot pixels every frame.
    for t, (u, v) in enumerate(uv):
        window = robot[t, max(0, v - 3):v + 4, max(0, u - 3):u + 4]
        assert window.any(), f"frame {t}: no robot pixel near the wrist at ({u}, {v})"


def test_generation_with_a_checkpoint(short_clip, tiny_checkpoint, tmp_path):
    out = tmp_path / "out"
    assert _convert(str(short_clip), "-o", str(out), "--model", str(tiny_checkpoint), "--steps", "2") == 0
    video, fps = read_mp4(out / "robot_video.mp4")
    clip = load_hand_clip(short_clip)
    assert video.shape[:3] == (FRAMES, *clip.image_size) and fps == pytest.approx(clip.fps)
    preview, _ = read_mp4(out / "preview.mp4")
    assert preview.shape[0] == FRAMES
    report = json.loads((out / "report.json").read_text())
    assert report["generate"]["layout"] == "mesh_depth" and report["generate"]["native_size"] == [32, 56]


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


def test_the_cli_does_not_import_mesh_libraries():
    """trimesh (with scipy) and Open3D cost seconds to import; a conversion from cached meshes needs neither."""
    code = "import sys, h2r.cli, h2r.pipeline; print(sorted({'trimesh.base', 'open3d'} & set(sys.modules)))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "[]\n"


def test_directory_of_no_known_format(tmp_path, capsys):
    (tmp_path / "stuff").mkdir()
    (tmp_path / "stuff" / "notes.txt").write_text("hello")
    assert _convert(str(tmp_path / "stuff"), "-o", str(tmp_path / "out")) == 2
    assert "not a known hand-data format" in _error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_unreadable_file(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert _convert(str(bad), "-o", str(tmp_path / "out")) == 2
    assert "not an .npz file" in _error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_clip_with_no_visible_frames(short_clip, tmp_path, capsys):
    clip = load_hand_clip(short_clip)
    keypoints = clip.keypoints.copy()
    keypoints[1:] = np.nan
    keypoints[0, 5] = np.nan  # no frame has a complete hand
    path = tmp_path / "hidden.npz"
    save_hand_clip(path, HandClip(keypoints=keypoints, fps=clip.fps, K=clip.K, image_size=clip.image_size))
    assert _convert(str(path), "-o", str(tmp_path / "out"), "--no-generate") == 2
    assert "not visible in any frame" in _error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_existing_output_needs_overwrite(short_clip, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert _convert(str(short_clip), "-o", str(out), "--no-generate") == 2
    assert "--overwrite" in _error_line(capsys)
    assert (out / "keep.txt").read_text() == "mine"


def test_late_failure_leaves_no_output(short_clip, tmp_path, monkeypatch, capsys):
    from h2r import pipeline
    from h2r.errors import H2RError

    def fail(*args, **kwargs):
        raise H2RError("the render stage failed on purpose")

    monkeypatch.setattr(pipeline.BundleRenderer, "render", fail)  # mid-render: streamed outputs are open
    out = tmp_path / "out"
    assert _convert(str(short_clip), "-o", str(out), "--no-generate") == 2
    assert "failed on purpose" in _error_line(capsys)
    assert not out.exists() and not list(tmp_path.glob(".out.*"))


@pytest.mark.slow
def test_example_clip_streams_only(tmp_path):
    """The README's main job on the shipped example, without the world model."""
    out = tmp_path / "example"
    assert _convert(str(EXAMPLE), "-o", str(out), "--no-generate") == 0
    video, fps = read_mp4(out / "composite.mp4")
    assert video.shape[0] == 81 and fps == pytest.approx(16.0)


@pytest.mark.slow
def test_example_clip_with_the_default_model(tmp_path):
    """The README's main command with the shipped model: the generated robot is where the rendered one is."""
    from h2r.pipeline import default_model_path

    if default_model_path() is None:
        pytest.skip("no checkpoints/default in this checkout")
    out = tmp_path / "example"
    assert main(["convert", str(EXAMPLE), "--robot", "panda_inspire", "-o", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["generate"]["model"] == str(default_model_path())
    # the only warning is the retargeting report's: the Inspire-style thumb's pitch sits at its limit all clip long
    assert [w for w in report["warnings"] if "at their position limit" not in w] == []
    video, fps = read_mp4(out / "robot_video.mp4")
    composite, _ = read_mp4(out / "composite.mp4")
    assert video.shape == composite.shape and video.shape[0] == 81 and fps == pytest.approx(16.0)
    bundle = load_streams(out / "streams")
    robot = bundle.robot_seg >= 0  # (T, H, W)
    change = np.abs(video.astype(float) - bundle.static_rgb).mean(axis=-1)  # what the model changed
    assert change[robot].mean() > 2.0 * change[~robot].mean()
    # the robot hand lifts the red can: the decided carry takes it up, and the model draws it there (it stays on the
    # table, mean row 105 at the end, with --no-carry)
    assert report["generate"]["carry"]["start"] is not None
    rgb = video.astype(int)
    red = (rgb[..., 0] > 120) & (rgb[..., 0] - rgb[..., 1] > 60) & (rgb[..., 0] - rgb[..., 2] > 60)  # (T, H, W)
    assert np.nonzero(red[-1])[0].mean() < np.nonzero(red[0])[0].mean() - 20


def test_the_default_model_recipe_matches_the_shipped_checkpoint():
    """examples/default_model.yaml (what train_default_model.sh trains) is the config of checkpoints/default."""
    from h2r.pipeline import default_model_path
    from worldmodel.config import load_run_config, model_config_from_dict, train_config_from_dict

    if default_model_path() is None:
        pytest.skip("no checkpoints/default in this checkout")
    shipped = json.loads((default_model_path() / "config.json").read_text())
    recipe = load_run_config("examples/default_model.yaml")
    # read as the loader does: a field the checkpoint predates takes its default
    assert model_config_from_dict(shipped["model"]) == recipe.model
    assert train_config_from_dict(shipped["train"]) == recipe.train
