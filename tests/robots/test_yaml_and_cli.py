"""User robot YAML files and the `h2r robots` command, including its one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from h2r.cli import main
from h2r.errors import H2RError
from h2r.robots import load_robot, robot_names
from h2r.robots.bimanual import bimanual_names
from h2r.robots.erd import robots_dir
from tests.robots.conftest import random_q

EXAMPLES = Path(__file__).parents[2] / "examples" / "robots"
PANDA_ALLEGRO_YAML = (EXAMPLES / "custom_panda_allegro.yaml").read_text()


def write(tmp_path, text: str, name: str = "robot.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["robots", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("h2r robots: error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0]


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.yaml")), ids=lambda p: p.name)
def test_every_example_robot_file_loads(path):
    robot = load_robot(str(path))
    assert robot.nq > 0 and robot.fingertip_frames


def test_yaml_robot_equals_the_registered_one():
    mine, registered = load_robot(str(EXAMPLES / "custom_panda_allegro.yaml")), load_robot("panda_allegro")
    assert mine.joint_names == registered.joint_names and mine.side == "right"
    assert mine.intermediate_frames == registered.intermediate_frames
    assert mine.hand_scale == registered.hand_scale
    for q in random_q(registered, 10, seed=11):
        for frame in (registered.ee_frame, *registered.fingertip_frames):
            np.testing.assert_allclose(mine.frame_pose(q, frame), registered.frame_pose(q, frame), atol=1e-12)


def test_yaml_relative_urdf_paths_resolve_against_the_yaml_file(tmp_path):
    (tmp_path / "hand.urdf").write_text(
        (robots_dir() / "allegro_hand_description/urdf/allegro_right_hand.urdf").read_text())
    text = PANDA_ALLEGRO_YAML.replace(
        "package://example-robot-data/robots/allegro_hand_description/urdf/allegro_right_hand.urdf", "hand.urdf")
    assert load_robot(str(write(tmp_path, text))).nq == 23


@pytest.mark.parametrize("edit, needle", [
    (("fingertips: {", "fingertips: {pinkie: link_3.0_tip, "), "unknown fingertips ['pinkie']"),
    (("mount: {xyz: [0, 0, 0.095]", "mount: {xyz: [0, 0]"), "mount.xyz must be a list of 3 numbers"),
    (("hand_scale: 1.6", "hand_scale: -1"), "hand_scale must be positive"),
    (("flange: panda_link8", "flange: panda_link9"), "no link 'panda_link9'"),
    (("side: right", "side: up"), "side 'up'"),
    (("name: custom_panda_allegro", "nmae: x"), "unknown keys ['nmae']"),
    (("link_3.0_tip,", "link_99_tip,"), "no frame 'link_99_tip'"),
])
def test_bad_yaml_gives_a_one_line_error(tmp_path, capsys, edit, needle):
    assert edit[0] in PANDA_ALLEGRO_YAML
    path = write(tmp_path, PANDA_ALLEGRO_YAML.replace(*edit))
    with pytest.raises(H2RError, match=None) as info:
        load_robot(str(path))
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_cli_json_lists_the_robots(capsys):
    code, out, _ = run_cli(capsys, "--json")
    rows = json.loads(out)
    assert code == 0 and len(rows) >= 5 and [r["name"] for r in rows] == robot_names() + bimanual_names()
    keys = {"name", "arm", "hand", "dof_arm", "dof_hand_actuated", "joint_names", "ee_frame", "fingertip_frames"}
    assert all(len(row["arms"]) == 2 for row in rows if row["name"] in bimanual_names())
    for row in (row for row in rows if row["name"] not in bimanual_names()):
        assert keys <= set(row)
        assert row["dof_arm"] + row["dof_hand_actuated"] == len(row["joint_names"])


def test_cli_table_and_details(capsys, tmp_path):
    code, out, _ = run_cli(capsys)
    assert code == 0 and all(name in out for name in robot_names())
    code, out, _ = run_cli(capsys, "panda_inspire")
    assert code == 0 and "index_intermediate_joint = 1.06399 * index_proximal_joint + -0.04545" in out
    code, out, _ = run_cli(capsys, str(write(tmp_path, PANDA_ALLEGRO_YAML)), "--json")
    assert code == 0 and json.loads(out)["name"] == "custom_panda_allegro"


def test_cli_unknown_robot_lists_the_valid_names(capsys):
    code, _, err = run_cli(capsys, "panda_inspyre")
    assert_one_line_error(code, err, "panda_inspyre", *robot_names())


def test_cli_missing_urdf(capsys, tmp_path):
    path = write(tmp_path, PANDA_ALLEGRO_YAML.replace(
        "package://example-robot-data/robots/allegro_hand_description/urdf/allegro_right_hand.urdf", "nowhere.urdf"))
    code, _, err = run_cli(capsys, str(path))
    assert_one_line_error(code, err, "nowhere.urdf", "not found")


def test_cli_malformed_yaml(capsys, tmp_path):
    code, _, err = run_cli(capsys, str(write(tmp_path, "name: [unclosed\narm: {urdf: a.urdf\n")))
    assert_one_line_error(code, err, "malformed YAML")


def test_cli_missing_yaml_file(capsys, tmp_path):
    code, _, err = run_cli(capsys, str(tmp_path / "absent.yaml"))
    assert_one_line_error(code, err, "absent.yaml", "not found")


def test_cli_error_through_the_console_entry_point():
    result = subprocess.run([sys.executable, "-m", "h2r", "robots", "nope"], capture_output=True, text=True,
                            timeout=120)
    assert_one_line_error(result.returncode, result.stderr, "unknown robot 'nope'")
