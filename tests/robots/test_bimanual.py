"""Bimanual robots: the registered pairs, the YAML form for any two arms, `h2r robots` and the one-line errors."""

from __future__ import annotations

import json

import pytest

from h2r.cli import main
from h2r.errors import H2RError
from h2r.robots import load_robot
from h2r.robots.bimanual import bimanual_names, is_bimanual, load_bimanual


def test_registered_pairs_hold_a_right_and_a_left_arm():
    inspire = load_bimanual("bimanual_panda_inspire")
    assert (inspire.right.name, inspire.left.name) == ("panda_inspire", "panda_inspire_left")
    assert (inspire.right.side, inspire.left.side) == ("right", "left")
    gripper = load_bimanual("bimanual_panda_gripper")
    assert gripper.right.name == gripper.left.name == "panda_gripper" and gripper.right.side is None
    summary = inspire.summary()
    assert summary["dof_arm"] == 14 and summary["dof_hand_actuated"] == 12
    assert summary["arms"]["left"]["hand"] == "inspire_left"
    assert set(bimanual_names()) == {"bimanual_panda_inspire", "bimanual_panda_gripper"}


def test_yaml_pairs_any_two_arms(tmp_path):
    (tmp_path / "pair.yaml").write_text("name: two_xarms\narms: {right: xarm7_inspire, left: panda_inspire_left}\n")
    pair = load_bimanual(str(tmp_path / "pair.yaml"))
    assert is_bimanual(str(tmp_path / "pair.yaml")) and not is_bimanual("panda_inspire")
    assert (pair.name, pair.right.arm, pair.left.arm, pair.left.side) == ("two_xarms", "xarm7", "panda", "left")


@pytest.mark.parametrize("text, message", [
    ("arms: {right: panda_inspire_left, left: panda_inspire_left}\n", r"right arm 'panda_inspire_left' carries a left"),
    ("arms: {right: panda_inspire}\n", r"arms must map right and left"),
    ("arms: {right: panda_inspire, left: panda_inspire_left}\nbase: 1\n", r"unknown keys \['base'\]"),
    ("arms: [panda_inspire]\n", r"needs arms: \{right: ROBOT, left: ROBOT\}"),
])
def test_bad_bimanual_yaml_gets_one_line(tmp_path, text, message):
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(H2RError, match=message) as info:
        load_bimanual(str(tmp_path / "bad.yaml"))
    assert "\n" not in str(info.value)


def test_a_two_arm_robot_where_one_arm_is_expected_names_the_arms(tmp_path):
    with pytest.raises(H2RError, match=r"two-arm robot.*two-hand clip.*panda_inspire or panda_inspire_left"):
        load_robot("bimanual_panda_inspire")
    (tmp_path / "pair.yaml").write_text("arms: {right: panda_gripper, left: panda_gripper}\n")
    with pytest.raises(H2RError, match=r"a two-arm robot file"):
        load_robot(str(tmp_path / "pair.yaml"))


def test_robots_command_lists_and_describes_pairs(capsys):
    assert main(["robots", "--json"]) == 0
    names = [row["name"] for row in json.loads(capsys.readouterr().out)]
    assert names[-2:] == ["bimanual_panda_gripper", "bimanual_panda_inspire"] and "panda_inspire" in names
    assert main(["robots", "bimanual_panda_inspire"]) == 0
    out = capsys.readouterr().out
    assert "two arms" in out and "right arm:" in out and "hand: inspire_left" in out
