"""Named robots (arms from example-robot-data with a hand or gripper) and user YAML robots.

A user robot is a YAML file (all poses T_parent_child, metres and radians; relative paths are
relative to the YAML file; ``package://example-robot-data/...`` URIs work too)::

    name: my_arm_inspire
    arm: {urdf: arm.urdf, flange: tool0}            # the hand is mounted on link `flange`
    hand: {urdf: hand.urdf, root: hand_base, side: right}   # side: right | left | null (gripper)
    mount: {xyz: [0, 0, 0], rpy: [0, 0, 0]}          # T_flange_handroot
    palm: {xyz: [0, 0, 0], rpy: [0, 0, 0]}           # T_handroot_palm, see h2r.robots.spec
    fingertips: {thumb: thumb_tip, index: index_tip}  # thumb index middle ring little
    intermediates: {index_pip: index_middle}          # thumb_mcp thumb_ip index_pip middle_pip ring_pip little_pip
    hand_scale: 1.1                                   # optional
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from h2r.errors import H2RError
from h2r.robots.assembly import Frame, Pose, UrdfPart, resolve_mesh_path
from h2r.robots.build import RobotEntry, build_robot
from h2r.robots.erd import erd_path
from h2r.robots.inspire import ROOT_LINK as INSPIRE_ROOT
from h2r.robots.inspire import inspire_urdf
from h2r.robots.spec import Robot

DEFAULT_ROBOT = "panda_inspire"
TIP_KEYPOINTS = {"thumb": 4, "index": 8, "middle": 12, "ring": 16, "little": 20}
INTERMEDIATE_KEYPOINTS = {"thumb_mcp": 2, "thumb_ip": 3, "index_pip": 6, "middle_pip": 10, "ring_pip": 14,
                          "little_pip": 18}
PANDA_URDF = "panda_description/urdf/panda.urdf"
PANDA_FLANGE_YAW = -math.pi / 4  # panda_link8 → panda_hand, as in Franka's own hand mount

INSPIRE_TIPS = (("thumb_tip", 4), ("index_tip", 8), ("middle_tip", 12), ("ring_tip", 16), ("pinky_tip", 20))
INSPIRE_INTERMEDIATES = (("thumb_intermediate", 2), ("thumb_distal", 3), ("index_intermediate", 6),
                         ("middle_intermediate", 10), ("ring_intermediate", 14), ("pinky_intermediate", 18))
INSPIRE_SCALE = 1.15  # dex-retargeting's Inspire scaling factor
ALLEGRO_SCALE = 1.6  # dex-retargeting's Allegro scaling factor
# Inspire RH56DFX finger speed, from a published measurement (the vendor states none in rad/s): the step-response
# characterisation in correlllab/rh56_controller's README (commit e4ef256; Tan, Xie, Correll, arXiv:2603.08988)
# gives, at full speed, 10–90 % rise times of 0.18–0.30 s for a step of half the finger's range (500 of 1000 raw
# units; 0.735 of 1.47 rad here): 0.8 * 0.735 rad / 0.30 s = 1.96 rad/s for the slowest joint, rounded down. The
# authored URDF's 0.5 rad/s (dex-urdf's figure) made the fingers close 0.7 s late. Allegro keeps its URDF's 7 rad/s
# (example-robot-data): no public figure was found to replace it.
INSPIRE_FINGER_SPEED_RAD_S = 1.9
YAML_KEYS = ("name", "arm", "hand", "mount", "palm", "fingertips", "intermediates", "hand_scale")


def _arm(name: str) -> tuple[str, UrdfPart, Pose]:
    """(short name, URDF part cut at the flange, default mount yaw) of a supported arm."""
    arms = {
        "panda": (PANDA_URDF, "panda_link8", Pose(rpy=(0.0, 0.0, PANDA_FLANGE_YAW))),
        "xarm7": ("xarm_description/urdf/xarm7.urdf", "link7", Pose()),
        "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", Pose()),
    }
    path, flange, mount = arms[name]
    return name, UrdfPart(erd_path(path), cut_below=flange), mount


def _inspire(arm: str, side: str) -> RobotEntry:
    arm_name, arm_part, mount = _arm(arm)
    return RobotEntry(
        name=f"{arm_name}_inspire" + ("_left" if side == "left" else ""), arm=arm_name, hand=f"inspire_{side}",
        side=side, arm_part=arm_part, hand_part=UrdfPart(inspire_urdf(side), root_link=INSPIRE_ROOT),
        mount=mount, palm=Pose(), fingertips=INSPIRE_TIPS, intermediates=INSPIRE_INTERMEDIATES,
        hand_scale=INSPIRE_SCALE, hand_v_max=INSPIRE_FINGER_SPEED_RAD_S)


def _panda_allegro() -> RobotEntry:
    arm_name, arm_part, mount = _arm("panda")
    palm_to_wrist = 0.095  # palm_link sits at the knuckles; the wrist is 0.095 m below (the palm box)
    return RobotEntry(
        name="panda_allegro", arm=arm_name, hand="allegro_right", side="right", arm_part=arm_part,
        hand_part=UrdfPart(erd_path("allegro_hand_description/urdf/allegro_right_hand.urdf"), root_link="palm_link"),
        mount=Pose((0.0, 0.0, palm_to_wrist), mount.rpy), palm=Pose((0.0, 0.0, -palm_to_wrist)),
        fingertips=(("link_15.0_tip", 4), ("link_3.0_tip", 8), ("link_7.0_tip", 12), ("link_11.0_tip", 16)),
        intermediates=(("link_14.0", 2), ("link_15.0", 3), ("link_2.0", 6), ("link_6.0", 10), ("link_10.0", 14)),
        hand_scale=ALLEGRO_SCALE)


def _panda_gripper() -> RobotEntry:
    arm_name, arm_part, mount = _arm("panda")
    pad = Pose((0.0, 0.0, 0.0453))  # centre of the rubber pad on each finger (the URDF's tip collision box)
    return RobotEntry(
        name="panda_gripper", arm=arm_name, hand="panda_hand", side=None, arm_part=arm_part,
        hand_part=UrdfPart(erd_path(PANDA_URDF), root_link="panda_hand"), mount=mount, palm=Pose(),
        fingertips=(("h2r_thumb_tip", 4), ("h2r_index_tip", 8)),
        extra_frames=(Frame("h2r_thumb_tip", "panda_leftfinger", pad),
                      Frame("h2r_index_tip", "panda_rightfinger", pad)))


_ENTRIES: dict[str, Callable[[], RobotEntry]] = {
    "panda_inspire": lambda: _inspire("panda", "right"),
    "panda_inspire_left": lambda: _inspire("panda", "left"),
    "panda_allegro": _panda_allegro,
    "panda_gripper": _panda_gripper,
    "xarm7_inspire": lambda: _inspire("xarm7", "right"),
    "ur5_inspire": lambda: _inspire("ur5", "right"),
}


# two-arm robots (h2r.robots.bimanual): name -> (right arm, left arm), both one-arm robots above
BIMANUAL_ENTRIES: dict[str, tuple[str, str]] = {
    "bimanual_panda_inspire": ("panda_inspire", "panda_inspire_left"),
    "bimanual_panda_gripper": ("panda_gripper", "panda_gripper"),
}


def robot_names() -> list[str]:
    """Names of the registered robots (``DEFAULT_ROBOT`` first)."""
    return [DEFAULT_ROBOT] + sorted(n for n in _ENTRIES if n != DEFAULT_ROBOT)


def load_robot(name_or_yaml_path: str = DEFAULT_ROBOT) -> Robot:
    """A registered robot by name, or a user robot from a ``.yaml``/``.yml`` file (cached per argument)."""
    return _load(str(name_or_yaml_path))


@functools.cache
def _load(key: str) -> Robot:
    if key in _ENTRIES:
        return build_robot(_ENTRIES[key]())
    if key in BIMANUAL_ENTRIES:
        raise H2RError(f"{key!r} is a two-arm robot: it needs a two-hand clip (in `h2r retarget`); for one arm use "
                       f"{' or '.join(dict.fromkeys(BIMANUAL_ENTRIES[key]))}")
    if key.endswith((".yaml", ".yml")):
        return build_robot(entry_from_yaml(Path(key)))
    raise H2RError(f"unknown robot {key!r}; choose one of {', '.join(robot_names())} (two arms: "
                   f"{', '.join(sorted(BIMANUAL_ENTRIES))}) or pass a robot .yaml file")


def _get(mapping: dict, key: str, kind: type | tuple[type, ...], where: str, default: Any = ...) -> Any:
    if key not in mapping:
        if default is ...:
            raise H2RError(f"{where}: missing key {key!r}")
        return default
    value = mapping[key]
    if not isinstance(value, kind):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise H2RError(f"{where}: {key!r} must be {names}, got {value!r}")
    return value


def _pose(doc: dict, key: str, where: str) -> Pose:
    spec = _get(doc, key, dict, where, {})
    values = []
    for part in ("xyz", "rpy"):
        v = _get(spec, part, list, f"{where}: {key}", [0.0, 0.0, 0.0])
        if len(v) != 3 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in v):
            raise H2RError(f"{where}: {key}.{part} must be a list of 3 numbers, got {v!r}")
        values.append(tuple(float(x) for x in v))
    return Pose(*values)


def _path(value: str, base: Path) -> Path:
    return resolve_mesh_path(value, base) if value.startswith("package://") else (base / value).resolve()


def _keypoint_frames(doc: dict, key: str, table: dict[str, int], where: str) -> tuple[tuple[str, int], ...]:
    mapping = _get(doc, key, dict, where, {})
    unknown = sorted(set(mapping) - set(table))
    if unknown:
        raise H2RError(f"{where}: unknown {key} {unknown}; use {', '.join(table)}")
    return tuple((str(mapping[k]), table[k]) for k in table if k in mapping)


def read_robot_yaml(path: Path) -> Any:
    """The parsed contents of a robot file; one line when it is missing or not YAML."""
    if not path.is_file():
        raise H2RError(f"{path}: robot file not found")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise H2RError(f"{path}: malformed YAML ({' '.join(str(exc).split())})") from None


def entry_from_yaml(path: Path) -> RobotEntry:
    """Read and validate a user robot file (format in this module's docstring)."""
    where = str(path)
    doc = read_robot_yaml(path)
    if not isinstance(doc, dict):
        raise H2RError(f"{where}: expected a mapping with keys {', '.join(YAML_KEYS)}")
    if "arms" in doc:
        raise H2RError(f"{where}: a two-arm robot file (it has arms): it needs a two-hand clip (in `h2r retarget`); "
                       "for one arm pass one of its arms")
    unknown = sorted(set(doc) - set(YAML_KEYS))
    if unknown:
        raise H2RError(f"{where}: unknown keys {unknown}; valid keys are {', '.join(YAML_KEYS)}")
    base = path.resolve().parent
    arm = _get(doc, "arm", dict, where)
    hand = _get(doc, "hand", dict, where)
    side = _get(hand, "side", (str, type(None)), f"{where}: hand", None)
    scale = _get(doc, "hand_scale", (int, float, type(None)), where, None)
    if scale is not None and not scale > 0:
        raise H2RError(f"{where}: hand_scale must be positive, got {scale!r}")
    arm_urdf = _path(_get(arm, "urdf", str, f"{where}: arm"), base)
    hand_urdf = _path(_get(hand, "urdf", str, f"{where}: hand"), base)
    return RobotEntry(
        name=_get(doc, "name", str, where, path.stem), arm=arm_urdf.stem, hand=hand_urdf.stem, side=side,
        arm_part=UrdfPart(arm_urdf, cut_below=_get(arm, "flange", str, f"{where}: arm")),
        hand_part=UrdfPart(hand_urdf, root_link=_get(hand, "root", (str, type(None)), f"{where}: hand", None)),
        mount=_pose(doc, "mount", where), palm=_pose(doc, "palm", where),
        fingertips=_keypoint_frames(doc, "fingertips", TIP_KEYPOINTS, where),
        intermediates=_keypoint_frames(doc, "intermediates", INTERMEDIATE_KEYPOINTS, where),
        hand_scale=None if scale is None else float(scale))
