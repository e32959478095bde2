"""Assemble one URDF from an arm URDF, a hand (or gripper) URDF and a mount transform.

The arm is cut below its flange link, the hand is the subtree under its root link, and a fixed
joint ``h2r_mount`` attaches the hand root to the flange. A fixed frame ``h2r_palm`` is added on the
hand root so that every robot exposes the same palm convention (see ``h2r.robots.spec``). Mesh
file names are rewritten to absolute paths (``package://``, ``file://`` and relative names).
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from h2r.errors import H2RError
from h2r.robots.erd import package_root

MOUNT_JOINT = "h2r_mount"
PALM_FRAME = "h2r_palm"


@dataclass(frozen=True)
class Pose:
    """A rigid transform written as URDF writes it: ``xyz`` in metres, ``rpy`` in radians (fixed-axis X, Y, Z)."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def origin(self) -> ET.Element:
        return ET.Element("origin", xyz=" ".join(repr(float(v)) for v in self.xyz),
                          rpy=" ".join(repr(float(v)) for v in self.rpy))


@dataclass(frozen=True)
class Frame:
    """A fixed frame to add: a massless link ``name`` at ``pose`` (T_parent_frame) on link ``parent``."""

    name: str
    parent: str
    pose: Pose


@dataclass(frozen=True)
class UrdfPart:
    """A piece of a URDF file: the subtree under ``root_link``, cut below ``cut_below`` (if given)."""

    path: Path
    root_link: str | None = None  # None: the file's root link
    cut_below: str | None = None  # drop every link and joint below this link (the arm's flange)


def read_urdf(path: Path) -> ET.Element:
    """Parse a URDF file, with a one-line error when it is missing or not valid XML."""
    path = Path(path)
    if not path.is_file():
        raise H2RError(f"{path}: URDF file not found; check the path in the robot entry")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise H2RError(f"{path}: not valid URDF XML ({exc})") from None
    if root.tag != "robot":
        raise H2RError(f"{path}: not a URDF file (root element <{root.tag}>, expected <robot>)")
    return root


def resolve_mesh_path(filename: str, urdf_dir: Path) -> Path:
    """Turn a URDF mesh file name into an existing absolute path."""
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        candidates = [package_root() / package / rest]
        candidates += [parent / rest for parent in (urdf_dir, *urdf_dir.parents) if parent.name == package]
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://"):])]
    else:
        candidates = [urdf_dir / filename]
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    raise H2RError(f"mesh {filename!r} not found (looked at {', '.join(str(c) for c in candidates)}); "
                   "fix the URDF's mesh filename")


def _children(root: ET.Element) -> dict[str, list[ET.Element]]:
    joints: dict[str, list[ET.Element]] = {}
    for joint in root.findall("joint"):
        joints.setdefault(joint.find("parent").get("link"), []).append(joint)
    return joints


def _root_link(root: ET.Element, path: Path) -> str:
    children = {joint.find("child").get("link") for joint in root.findall("joint")}
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise H2RError(f"{path}: expected one root link, found {roots}")
    return roots[0]


def _subtree(root: ET.Element, part: UrdfPart) -> tuple[list[ET.Element], list[ET.Element]]:
    """Links and joints under ``part.root_link``, stopping below ``part.cut_below``."""
    links = {link.get("name"): link for link in root.findall("link")}
    start = part.root_link or _root_link(root, part.path)
    for name in (start, part.cut_below):
        if name is not None and name not in links:
            raise H2RError(f"{part.path}: no link {name!r}; links are {', '.join(sorted(links))}")
    children = _children(root)
    kept_links, kept_joints, stack = [], [], [start]
    while stack:
        name = stack.pop()
        kept_links.append(links[name])
        if name == part.cut_below:
            continue
        for joint in children.get(name, []):
            kept_joints.append(joint)
            stack.append(joint.find("child").get("link"))
    return kept_links, kept_joints


def _absolute_meshes(element: ET.Element, urdf_dir: Path) -> ET.Element:
    element = copy.deepcopy(element)
    for mesh in element.iter("mesh"):
        mesh.set("filename", str(resolve_mesh_path(mesh.get("filename", ""), urdf_dir)))
    return element


def _fixed_joint(name: str, parent: str, child: str, pose: Pose) -> ET.Element:
    joint = ET.Element("joint", name=name, type="fixed")
    joint.append(pose.origin())
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    return joint


def _part(part: UrdfPart) -> tuple[ET.Element, list[ET.Element], list[ET.Element]]:
    root = read_urdf(part.path)
    links, joints = _subtree(root, part)
    urdf_dir = part.path.resolve().parent
    return root, [_absolute_meshes(link, urdf_dir) for link in links], joints


def assemble_urdf(name: str, arm: UrdfPart, hand: UrdfPart, mount: Pose, palm: Pose,
                  extra_frames: tuple[Frame, ...] = ()) -> tuple[str, list[str]]:
    """One URDF (XML text) of ``hand`` mounted on ``arm``; also returns the hand's link names.

    ``mount`` is T_flange_handroot; ``palm`` is T_handroot_palm (the ``h2r_palm`` frame);
    ``extra_frames`` hang on links of the hand and count as hand links.
    """
    if arm.cut_below is None:
        raise H2RError(f"robot {name!r}: the arm needs a flange link to mount the hand on")
    arm_root, arm_links, arm_joints = _part(arm)
    hand_root, hand_links, hand_joints = _part(hand)
    hand_root_link = hand_links[0].get("name")
    frames = (Frame(PALM_FRAME, hand_root_link, palm), *extra_frames)
    arm_names = {e.get("name") for e in arm_links + arm_joints}
    hand_names = {e.get("name") for e in hand_links + hand_joints}
    clashes = sorted(arm_names & hand_names | (arm_names | hand_names) & {f.name for f in frames})
    if clashes:
        raise H2RError(f"robot {name!r}: arm and hand share link/joint names {clashes}; rename them in one URDF")
    robot = ET.Element("robot", name=name)
    materials = {m.get("name"): m for src in (arm_root, hand_root) for m in src.findall("material")}
    robot.extend(copy.deepcopy(m) for m in materials.values())
    robot.extend(arm_links + arm_joints + hand_links + hand_joints)
    robot.append(_fixed_joint(MOUNT_JOINT, arm.cut_below, hand_root_link, mount))
    hand_link_names = [link.get("name") for link in hand_links]
    for frame in frames:
        if frame.parent not in hand_link_names:
            raise H2RError(f"robot {name!r}: frame {frame.name!r} hangs on {frame.parent!r}, which is not a hand "
                           f"link; hand links are {', '.join(hand_link_names)}")
        robot.append(ET.Element("link", name=frame.name))
        robot.append(_fixed_joint(f"{frame.name}_joint", frame.parent, frame.name, frame.pose))
    hand_link_names += [frame.name for frame in frames]
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode"), hand_link_names

