"""``h2r simdata``: files on disk, the index, and episodes independent of the worker count."""

from __future__ import annotations

import json
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from h2r.cli import main
from h2r.robots import load_robot
from h2r.sim.dataset import load_episode
from h2r.sim.episode import EpisodeConfig, generate_episode


@pytest.mark.slow  # two spawned workers: about a minute on a loaded 2-core box
def test_simdata_writes_episodes_in_parallel(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    args = ["simdata", "-o", str(out), "--episodes", "2", "--size", "24x32", "--frames", "6", "--seed", "7"]
    assert main([*args, "--workers", "2"]) == 0
    index = json.loads((out / "episodes.json").read_text())
    assert [e["name"] for e in index["episodes"]] == ["episode_000000", "episode_000001"]
    assert index["provenance"]["packages"]["mujoco"] == metadata.version("mujoco")  # what made the episodes
    assert index["provenance"]["code"].startswith("h2r ")
    assert all((out / f"episode_00000{i}.mp4").stat().st_size > 0 for i in range(2))
    on_disk = load_episode(out / "episode_000001.npz")
    in_process = generate_episode(load_robot("panda_gripper"), 7, 1, EpisodeConfig(n_frames=6, height=24, width=32))
    for key, value in in_process.items():
        np.testing.assert_array_equal(on_disk[key], np.asarray(value), err_msg=key)


def test_simdata_bad_robot_is_one_line(tmp_path: Path, capsys) -> None:
    assert main(["simdata", "-o", str(tmp_path), "--episodes", "1", "--robot", "no_such_robot"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("h2r simdata: error:") and "\n" not in err


def test_simdata_refuses_a_non_empty_folder(tmp_path: Path, capsys) -> None:
    (tmp_path / "episode_000000.npz").write_bytes(b"")
    assert main(["simdata", "-o", str(tmp_path), "--episodes", "1", "--size", "24x32", "--frames", "6"]) == 2
    err = capsys.readouterr().err.strip()
    assert "not empty" in err and "--overwrite" in err and "\n" not in err
    assert [p.name for p in tmp_path.iterdir()] == ["episode_000000.npz"]


def test_simdata_mixes_robots_per_episode(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    args = ["simdata", "-o", str(out), "--episodes", "2", "--size", "16x16", "--frames", "4", "--seed", "3",
            "--robot", "panda_gripper,panda_allegro"]
    assert main(args) == 0
    index = json.loads((out / "episodes.json").read_text())
    assert index["robots"] == ["panda_gripper", "panda_allegro"]
    assert [e["robot"] for e in index["episodes"]] == ["panda_gripper", "panda_allegro"]
    for entry in index["episodes"]:
        ep = load_episode(out / f"{entry['name']}.npz")
        assert str(ep["robot"]) == entry["robot"] and ep["q"].shape[1] == load_robot(entry["robot"]).nq
        assert entry["grasp_weld_frames"] == int(ep["grasp_weld"].any(axis=1).sum())


def test_simdata_bad_robot_list_is_one_line(tmp_path: Path, capsys) -> None:
    assert main(["simdata", "-o", str(tmp_path / "x"), "--episodes", "1", "--robot", "panda_gripper,,"]) == 2
    err = capsys.readouterr().err.strip()
    assert "empty robot name" in err and "\n" not in err and not (tmp_path / "x").exists()
