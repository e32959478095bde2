"""`h2r generate` builds the model's conditions as `h2r convert` (and training) do: same model, same seed, same video."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from tiny_inputs import save_tiny_checkpoint

from h2r.cli import main
from h2r.formats.video import read_mp4

SAMPLING = ("--steps", "2", "--seed", "3")


@pytest.fixture(scope="module")
def random_checkpoint(tmp_path_factory):
    """A tiny model whose video depends on its conditions."""
    return save_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "random", every_weight_random=True)


def test_generate_on_convert_streams_is_the_video_convert_makes(short_clip, random_checkpoint, tmp_path, capsys):
    model = ("--model", str(random_checkpoint))
    assert main(["convert", str(short_clip), "-o", str(tmp_path / "full"), *model, *SAMPLING]) == 0
    assert main(["convert", str(short_clip), "-o", str(tmp_path / "streams_only"), "--no-generate"]) == 0
    out = tmp_path / "generated.mp4"
    assert main(["generate", str(tmp_path / "streams_only" / "streams"), *model, "-o", str(out), *SAMPLING]) == 0
    converted, fps = read_mp4(tmp_path / "full" / "robot_video.mp4")
    generated, generated_fps = read_mp4(out)
    assert generated.shape == converted.shape and generated_fps == fps
    assert np.abs(generated.astype(int) - converted).max() <= 1

    # the check can fail: the stored streams resized to the model's size (no trajectory: what `generate` did
    # before) are not the conditions the model is given in `convert`
    shutil.copytree(tmp_path / "streams_only" / "streams", tmp_path / "alone")
    resized = tmp_path / "resized.mp4"
    assert main(["generate", str(tmp_path / "alone"), *model, "-o", str(resized), *SAMPLING]) == 0
    assert "no trajectory" in capsys.readouterr().err
    assert np.abs(read_mp4(resized)[0].astype(int) - converted).max() > 1


def test_the_trajectory_is_found_beside_the_streams_or_where_render_recorded_it(tmp_path):
    from types import SimpleNamespace

    from h2r.cli.generate import trajectory_path

    (tmp_path / "run" / "streams").mkdir(parents=True)
    recorded = tmp_path / "elsewhere.npz"
    recorded.write_bytes(b"")
    bundle = SimpleNamespace(meta={"provenance": {"trajectory": str(recorded)}})
    assert trajectory_path(str(tmp_path / "run" / "streams"), bundle) == recorded
    (tmp_path / "run" / "trajectory.npz").write_bytes(b"")
    assert trajectory_path(str(tmp_path / "run" / "streams"), bundle) == tmp_path / "run" / "trajectory.npz"
    assert trajectory_path(str(tmp_path / "alone"), SimpleNamespace(meta={})) is None


def test_a_clip_without_depth_still_gets_a_robot_video_and_a_warning(short_clip, random_checkpoint, tmp_path):
    """A video has no depth: the mesh_depth model gets an all-unknown scene depth, and the report says so."""
    with np.load(short_clip, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "depth_mm"}
    no_depth = tmp_path / "no_depth.npz"
    np.savez(no_depth, **arrays)
    out = tmp_path / "out"
    assert main(["convert", str(no_depth), "-o", str(out), "--model", str(random_checkpoint), *SAMPLING]) == 0
    report = json.loads((out / "report.json").read_text())
    assert (out / "robot_video.mp4").is_file()
    assert any("no scene depth" in w for w in report["warnings"]) and report["generate"]["warnings"]
    with_depth = tmp_path / "with_depth"
    assert main(["convert", str(short_clip), "-o", str(with_depth), "--model", str(random_checkpoint), *SAMPLING]) == 0
    assert json.loads((with_depth / "report.json").read_text())["generate"]["warnings"] == []


def test_carry_is_the_static_context_the_model_is_given(short_clip, random_checkpoint, tmp_path, monkeypatch):
    """By default the model is handed `carry_bundle`'s static frames (one per clip frame) and the report says what
    was carried; with `--no-carry` the model sees the scene as it was."""
    from h2r.formats.streams import load_streams
    from h2r.formats.trajectory import load_trajectory
    from h2r.stages import carry, generation

    seen = []
    original = generation.bundle_conditions
    monkeypatch.setattr(generation, "bundle_conditions", lambda bundle, *a: seen.append(bundle) or original(bundle, *a))
    model = ("--model", str(random_checkpoint))
    for name, extra in (("plain", ("--no-carry",)), ("carried", ())):
        assert main(["convert", str(short_clip), "-o", str(tmp_path / name), *model, *SAMPLING, *extra]) == 0
    plain, carried = (json.loads((tmp_path / n / "report.json").read_text())["generate"] for n in ("plain", "carried"))
    assert plain["carry"] is None
    assert set(carried["carry"]) == {"start", "end", "object_px", "offset_px", "pushed", "pushed_m"}
    stored = load_streams(tmp_path / "carried" / "streams")
    expected, decided = carry.carry_bundle(stored, load_trajectory(tmp_path / "carried" / "trajectory.npz"))
    assert decided.report() == carried["carry"]
    assert (seen[0].static_rgb == stored.static_rgb).all() and (seen[1].static_rgb == expected.static_rgb).all()
