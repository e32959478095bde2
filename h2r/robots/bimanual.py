"""Bimanual robots: a right and a left arm (two one-arm robots of the registry), each on its own base.

Registered: ``bimanual_panda_inspire`` (``panda_inspire`` and ``panda_inspire_left``) and
``bimanual_panda_gripper`` (two ``panda_gripper``). Any two arms make a bimanual robot in a YAML file::

    name: my_two_arms
    arms:
      right: panda_inspire        # a registered one-arm robot or a one-arm robot .yaml (relative to this file)
      left: my_left_arm.yaml      # its hand must be a left hand or a gripper

Where each base stands is decided per clip (retargeting places both on the table plane, or ``--base-pose``
gives one pose per arm), so a bimanual robot holds no base poses itself.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import yaml

from h2r.errors import H2RError
from h2r.robots.registry import BIMANUAL_ENTRIES, load_robot, read_robot_yaml
from h2r.robots.spec import Robot

SIDES = ("right", "left")
YAML_KEYS = ("name", "arms")


@dataclass(frozen=True, eq=False)
class BimanualRobot:
    """A right and a left arm; build it with :func:`load_bimanual`."""

    name: str
    right: Robot
    left: Robot

    def __post_init__(self) -> None:
        for side in SIDES:
            arm = getattr(self, side)
            if arm.side not in (side, None):
                raise H2RError(f"robot {self.name!r}: its {side} arm {arm.name!r} carries a {arm.side} hand; give it "
                               f"a {side} hand or a gripper")
            if not arm.arm_joints:
                raise H2RError(f"robot {self.name!r}: its {side} arm {arm.name!r} has no arm joints")

    @property
    def arms(self) -> dict[str, Robot]:
        """``{"right": Robot, "left": Robot}``."""
        return {"right": self.right, "left": self.left}

    def summary(self) -> dict:
        """A JSON-ready description (``h2r robots --json``): the pair's totals and each arm's own summary."""
        arms = {side: robot.summary() for side, robot in self.arms.items()}
        total = {key: sum(a[key] for a in arms.values()) for key in ("dof_arm", "dof_hand_actuated", "dof_mimic")}
        return {"name": self.name, "arm": "+".join(a["arm"] for a in arms.values()),
                "hand": "+".join(a["hand"] for a in arms.values()), "side": "both", **total,
                "ee_frame": self.right.ee_frame,
                "fingertip_frames": [f"{side}/{f}" for side, a in arms.items() for f in a["fingertip_frames"]],
                "arms": arms}


def bimanual_names() -> list[str]:
    """Names of the registered bimanual robots."""
    return sorted(BIMANUAL_ENTRIES)


def is_bimanual(name_or_yaml_path: str) -> bool:
    """Whether ``name_or_yaml_path`` names a bimanual robot (a registered one or a YAML file with ``arms``)."""
    key = str(name_or_yaml_path)
    if key in BIMANUAL_ENTRIES:
        return True
    if not key.endswith((".yaml", ".yml")) or not Path(key).is_file():
        return False
    try:
        doc = yaml.safe_load(Path(key).read_text())
    except yaml.YAMLError:
        return False  # load_robot reports the malformed file
    return isinstance(doc, dict) and "arms" in doc


def load_bimanual(name_or_yaml_path: str) -> BimanualRobot:
    """A registered bimanual robot by name, or one from a ``.yaml`` file (cached per argument)."""
    return _load(str(name_or_yaml_path))


def load_any_robot(name_or_yaml_path: str) -> Robot | BimanualRobot:
    """A one-arm or a two-arm robot by registry name or YAML file."""
    return (load_bimanual if is_bimanual(name_or_yaml_path) else load_robot)(name_or_yaml_path)


@functools.cache
def _load(key: str) -> BimanualRobot:
    if key in BIMANUAL_ENTRIES:
        right, left = BIMANUAL_ENTRIES[key]
        return BimanualRobot(key, load_robot(right), load_robot(left))
    if key.endswith((".yaml", ".yml")):
        return _from_yaml(Path(key))
    raise H2RError(f"unknown bimanual robot {key!r}; choose one of {', '.join(bimanual_names())} or pass a .yaml "
                   "file with arms: {right: ..., left: ...}")


def _from_yaml(path: Path) -> BimanualRobot:
    where = str(path)
    doc = read_robot_yaml(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("arms"), dict):
        raise H2RError(f"{where}: a bimanual robot file needs arms: {{right: ROBOT, left: ROBOT}}")
    unknown = sorted(set(doc) - set(YAML_KEYS))
    if unknown:
        raise H2RError(f"{where}: unknown keys {unknown}; a bimanual robot file has {', '.join(YAML_KEYS)}")
    arms = doc["arms"]
    if sorted(arms) != sorted(SIDES) or not all(isinstance(v, str) for v in arms.values()):
        raise H2RError(f"{where}: arms must map right and left to robot names or .yaml files, got {arms!r}")
    name = doc.get("name", path.stem)
    if not isinstance(name, str):
        raise H2RError(f"{where}: 'name' must be str, got {name!r}")
    base = path.resolve().parent
    robots = {side: load_robot(str(base / v) if v.endswith((".yaml", ".yml")) else v) for side, v in arms.items()}
    return BimanualRobot(name, robots["right"], robots["left"])
