"""An Inspire-style six-actuator hand (RH56-like), right and left, authored here.

Kinematics follow the public facts collected in ``reference/retargeting.md`` §2 (from the joint
origins of dexsuite/dex-urdf's ``inspire_hand_{right,left}.urdf``, snapshot 93505db); no third-party
URDF or mesh is copied. The meshes are generated with trimesh primitives (a rounded palm, capsule
phalanges, knuckle cylinders, rubber pads).

The hand root link ``hand_base_link`` is the h2r palm frame (see ``h2r.robots.spec``): origin at the
wrist mount, z wrist→fingers, x the palm normal (fingers flex toward +x), y toward the thumb (right
hand). The left hand is the right hand reflected through its xz plane (y → −y; its thumb is at −y),
so all frames stay right-handed and the same joint angles flex toward +x.

Facts used (right hand, metres / radians): 6 actuated + 6 mimic revolute joints; limits thumb yaw
[0, 1.308], thumb pitch [0, 0.6], fingers [0, 1.47]; thumb intermediate = 1.334·pitch, thumb
distal = 0.667·pitch, finger intermediate = 1.06399·proximal − 0.04545; velocity 0.5 rad/s, effort
1; MCP axes at z 0.136, index-to-pinky MCP span 0.058 (y +0.032 … −0.026); proximal segments 0.032;
intermediate-to-tip 0.045 / 0.048 / 0.045 / 0.037; tip y +0.029 / +0.007 / −0.016 / −0.039; thumb
yaw axis at (0.017, 0.021, 0.069); thumb tip at q = 0 at (0.044, 0.113, 0.119).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h2r.errors import H2RError
from h2r.io import atomic_dir
from h2r.lazy import lazy_import
from h2r.robots.meshes import cache_dir, colored, digest

trimesh = lazy_import("trimesh")  # 1-2 s to import; only needed when meshes are (re)built

ROOT_LINK = "hand_base_link"
FINGERS = ("index", "middle", "ring", "pinky")
VELOCITY_LIMIT = 0.5  # rad/s, all joints
EFFORT_LIMIT = 1.0
MCP_Z = 0.136
MCP_Y = {"index": 0.032, "middle": 0.0127, "ring": -0.0067, "pinky": -0.026}
TIP_Y = {"index": 0.029, "middle": 0.007, "ring": -0.016, "pinky": -0.039}
PROXIMAL_LENGTH = 0.032
DISTAL_LENGTH = {"index": 0.045, "middle": 0.048, "ring": 0.045, "pinky": 0.037}  # intermediate joint → tip
FINGER_UPPER = 1.47
FINGER_MIMIC = (1.06399, -0.04545)
THUMB_YAW_ORIGIN = np.array([0.017, 0.021, 0.069])
THUMB_TIP_AT_ZERO = np.array([0.044, 0.113, 0.119])
THUMB_YAW_UPPER, THUMB_PITCH_UPPER = 1.308, 0.6
THUMB_INTERMEDIATE_MIMIC, THUMB_DISTAL_MIMIC = 1.334, 0.667
# Thumb segment lengths along its axis (yaw axis → pitch joint → intermediate → distal); the distal
# segment takes the rest of |tip − yaw origin|, so the q = 0 tip lands on the public position. Chosen
# so the fully closed thumb tip lands within 1 cm of the public (0.021, 0.020, 0.151).
THUMB_SEGMENTS = (0.022, 0.036, 0.025)
DENSITY = 1200.0  # kg/m³, a plastic-and-aluminium hand of about 0.5 kg

PALM_RGBA = (0.22, 0.23, 0.25, 1.0)
SHELL_RGBA = (0.80, 0.81, 0.83, 1.0)
JOINT_RGBA = (0.12, 0.12, 0.13, 1.0)
PAD_RGBA = (0.05, 0.05, 0.05, 1.0)


@dataclass(frozen=True)
class _Joint:
    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] | None = None  # None: a fixed joint
    limits: tuple[float, float] = (0.0, 0.0)
    mimic: tuple[str, float, float] | None = None  # (source joint, multiplier, offset)

    def mirrored(self) -> _Joint:
        """This joint in the hand reflected through the xz plane (M = diag(1, −1, 1))."""
        x, y, z = self.xyz
        r, p, w = self.rpy
        axis = None if self.axis is None else (-self.axis[0], self.axis[1], -self.axis[2])
        return _Joint(self.name, self.parent, self.child, (x, -y, z), (-r, p, -w), axis, self.limits, self.mimic)


def _segment(p0, p1, radius: float, rgba) -> trimesh.Trimesh:
    """A capsule between two points."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.linalg.norm(p1 - p0))
    transform = trimesh.geometry.align_vectors([0, 0, 1], (p1 - p0) / length)
    transform[:3, 3] = (p0 + p1) / 2
    return colored(trimesh.creation.capsule(height=length, radius=radius, count=[12, 12], transform=transform), rgba)


def _knuckle(radius: float, width: float, rgba) -> trimesh.Trimesh:
    """A cylinder along y at the joint origin."""
    transform = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
    return colored(trimesh.creation.cylinder(radius=radius, height=width, sections=20, transform=transform), rgba)


def _pad(center, radii, rgba) -> trimesh.Trimesh:
    sphere = trimesh.creation.icosphere(subdivisions=2)
    sphere.apply_scale(radii)
    sphere.apply_translation(center)
    return colored(sphere, rgba)


def _palm_mesh() -> trimesh.Trimesh:
    """A rounded box from the wrist to the knuckles, with a wrist flange disc."""
    lo, hi, radius = np.array([-0.014, -0.032, 0.012]), np.array([0.010, 0.036, MCP_Z - 0.004]), 0.008
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    ball = trimesh.creation.icosphere(subdivisions=2, radius=radius).vertices
    palm = trimesh.convex.convex_hull((corners[:, None, :] + ball[None]).reshape(-1, 3))
    flange = trimesh.creation.cylinder(radius=0.032, height=0.012, sections=32,
                                       transform=trimesh.transformations.translation_matrix([0, 0, 0.006]))
    return trimesh.util.concatenate([colored(palm, PALM_RGBA), colored(flange, JOINT_RGBA)])


def _finger_meshes(distal_length: float) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    proximal = trimesh.util.concatenate([
        _knuckle(0.0092, 0.018, JOINT_RGBA),
        _segment([0, 0, 0.004], [0, 0, PROXIMAL_LENGTH - 0.004], 0.0088, SHELL_RGBA)])
    distal = trimesh.util.concatenate([
        _knuckle(0.0086, 0.017, JOINT_RGBA),
        _segment([0, 0, 0.004], [0, 0, distal_length - 0.008], 0.0080, SHELL_RGBA),
        _pad([0.0042, 0, distal_length - 0.017], [0.0048, 0.0068, 0.012], PAD_RGBA)])
    return proximal, distal


def _thumb_rotation() -> np.ndarray:
    """R_palm_thumb at q = 0: z along the thumb, y its bending axis (bending moves the tip toward +x_thumb)."""
    z_axis = THUMB_TIP_AT_ZERO - THUMB_YAW_ORIGIN
    z_axis /= np.linalg.norm(z_axis)
    y_axis = np.cross(z_axis, [0.0, 0.0, 1.0])
    y_axis /= np.linalg.norm(y_axis)
    return np.column_stack([np.cross(y_axis, z_axis), y_axis, z_axis])


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation matrix (R = Rz Ry Rx)."""
    return (float(np.arctan2(R[2, 1], R[2, 2])), float(np.arcsin(-R[2, 0])), float(np.arctan2(R[1, 0], R[0, 0])))


Part = "tuple[list[_Joint], dict[str, trimesh.Trimesh]]"  # joints, and meshes by link name


def _finger(finger: str) -> Part:
    length = PROXIMAL_LENGTH + DISTAL_LENGTH[finger]
    roll = float(np.arcsin((MCP_Y[finger] - TIP_Y[finger]) / length))  # splay so the tip lands at TIP_Y
    proximal, intermediate, tip = f"{finger}_proximal", f"{finger}_intermediate", f"{finger}_tip"
    joints = [
        _Joint(f"{proximal}_joint", ROOT_LINK, proximal, (0.0, MCP_Y[finger], MCP_Z), (roll, 0.0, 0.0),
               (0.0, 1.0, 0.0), (0.0, FINGER_UPPER)),
        _Joint(f"{intermediate}_joint", proximal, intermediate, (0.0, 0.0, PROXIMAL_LENGTH), axis=(0.0, 1.0, 0.0),
               limits=(FINGER_MIMIC[1], 1.56), mimic=(f"{proximal}_joint", *FINGER_MIMIC)),
        _Joint(f"{tip}_joint", intermediate, tip, (0.0, 0.0, DISTAL_LENGTH[finger]))]
    return joints, dict(zip((proximal, intermediate), _finger_meshes(DISTAL_LENGTH[finger])))


def _thumb() -> Part:
    base, l1, l2 = THUMB_SEGMENTS
    l3 = float(np.linalg.norm(THUMB_TIP_AT_ZERO - THUMB_YAW_ORIGIN)) - sum(THUMB_SEGMENTS)
    R_thumb = _thumb_rotation()
    pitch = "thumb_proximal_pitch_joint"
    joints = [
        _Joint("thumb_proximal_yaw_joint", ROOT_LINK, "thumb_proximal_base", tuple(THUMB_YAW_ORIGIN),
               axis=(0.0, 0.0, -1.0), limits=(0.0, THUMB_YAW_UPPER)),
        _Joint(pitch, "thumb_proximal_base", "thumb_proximal", tuple(base * R_thumb[:, 2]),
               _rpy(R_thumb), (0.0, 1.0, 0.0), (0.0, THUMB_PITCH_UPPER)),
        _Joint("thumb_intermediate_joint", "thumb_proximal", "thumb_intermediate", (0.0, 0.0, l1),
               axis=(0.0, 1.0, 0.0), limits=(0.0, 0.8), mimic=(pitch, THUMB_INTERMEDIATE_MIMIC, 0.0)),
        _Joint("thumb_distal_joint", "thumb_intermediate", "thumb_distal", (0.0, 0.0, l2),
               axis=(0.0, 1.0, 0.0), limits=(0.0, 0.4), mimic=(pitch, THUMB_DISTAL_MIMIC, 0.0)),
        _Joint("thumb_tip_joint", "thumb_distal", "thumb_tip", (0.0, 0.0, l3))]
    upright = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])  # the yaw knuckle stands along z
    meshes = {
        "thumb_proximal_base": trimesh.util.concatenate([
            _knuckle(0.010, 0.014, JOINT_RGBA).apply_transform(upright),
            _segment([0, 0, 0], base * R_thumb[:, 2], 0.0095, PALM_RGBA)]),
        "thumb_proximal": trimesh.util.concatenate([
            _knuckle(0.009, 0.018, JOINT_RGBA), _segment([0, 0, 0.004], [0, 0, l1 - 0.004], 0.0088, SHELL_RGBA)]),
        "thumb_intermediate": trimesh.util.concatenate([
            _knuckle(0.0085, 0.017, JOINT_RGBA), _segment([0, 0, 0.004], [0, 0, l2 - 0.003], 0.0082, SHELL_RGBA)]),
        "thumb_distal": trimesh.util.concatenate([
            _knuckle(0.008, 0.016, JOINT_RGBA), _segment([0, 0, 0.004], [0, 0, l3 - 0.007], 0.0078, SHELL_RGBA),
            _pad([0.0038, 0, l3 - 0.013], [0.0048, 0.0065, 0.010], PAD_RGBA)])}
    return joints, meshes


def _right_hand() -> Part:
    """Joints and link meshes of the right hand."""
    joints: list[_Joint] = []
    meshes = {ROOT_LINK: _palm_mesh()}
    for part_joints, part_meshes in [_finger(f) for f in FINGERS] + [_thumb()]:
        joints += part_joints
        meshes.update(part_meshes)
    return joints, meshes


def _mirror_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    mirrored = mesh.copy()
    mirrored.apply_transform(np.diag([1.0, -1.0, 1.0, 1.0]))  # trimesh flips the winding of reflections
    return mirrored


def _inertial(link: ET.Element, mesh: trimesh.Trimesh | None) -> None:
    inertial = ET.SubElement(link, "inertial")
    if mesh is None:  # a tip frame: a tiny point mass keeps every body physical in simulators
        ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(inertial, "mass", value="0.001")
        ET.SubElement(inertial, "inertia", ixx="1e-08", iyy="1e-08", izz="1e-08", ixy="0", ixz="0", iyz="0")
        return
    hull = mesh.convex_hull
    mass = hull.volume * DENSITY
    inertia = hull.moment_inertia * DENSITY
    ET.SubElement(inertial, "origin", xyz=" ".join(repr(float(v)) for v in hull.center_mass), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(float(mass)))
    ET.SubElement(inertial, "inertia", **{f"i{a}{b}": repr(float(inertia[i, j]))
                                          for i, j, a, b in [(0, 0, "x", "x"), (1, 1, "y", "y"), (2, 2, "z", "z"),
                                                             (0, 1, "x", "y"), (0, 2, "x", "z"), (1, 2, "y", "z")]})


def _urdf(side: str, joints: list[_Joint], mesh_files: dict[str, Path], meshes: dict[str, trimesh.Trimesh]) -> str:
    robot = ET.Element("robot", name=f"inspire_hand_{side}")
    links = [ROOT_LINK] + [j.child for j in joints]
    for name in links:
        link = ET.SubElement(robot, "link", name=name)
        for tag in ("visual", "collision") if name in mesh_files else ():
            element = ET.SubElement(link, tag)
            ET.SubElement(element, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(ET.SubElement(element, "geometry"), "mesh", filename=str(mesh_files[name]))
        _inertial(link, meshes.get(name))
    for j in joints:
        joint = ET.SubElement(robot, "joint", name=j.name, type="fixed" if j.axis is None else "revolute")
        ET.SubElement(joint, "origin", xyz=" ".join(repr(float(v)) for v in j.xyz),
                      rpy=" ".join(repr(float(v)) for v in j.rpy))
        ET.SubElement(joint, "parent", link=j.parent)
        ET.SubElement(joint, "child", link=j.child)
        if j.axis is not None:
            ET.SubElement(joint, "axis", xyz=" ".join(repr(float(v)) for v in j.axis))
            ET.SubElement(joint, "limit", lower=repr(j.limits[0]), upper=repr(j.limits[1]),
                          effort=repr(EFFORT_LIMIT), velocity=repr(VELOCITY_LIMIT))
        if j.mimic is not None:
            ET.SubElement(joint, "mimic", joint=j.mimic[0], multiplier=repr(j.mimic[1]), offset=repr(j.mimic[2]))
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode")


def inspire_urdf(side: str) -> Path:
    """Path of the generated Inspire-style hand URDF (``"right"`` or ``"left"``), built once into the cache."""
    if side not in ("right", "left"):
        raise H2RError(f"unknown hand side {side!r}; choose 'right' or 'left'")
    folder = cache_dir("inspire") / f"{side}-{digest(Path(__file__).read_bytes())}"
    urdf_path = folder / f"inspire_hand_{side}.urdf"
    if urdf_path.is_file():
        return urdf_path
    joints, meshes = _right_hand()
    if side == "left":
        joints = [j.mirrored() for j in joints]
        meshes = {name: _mirror_mesh(mesh) for name, mesh in meshes.items()}
    with atomic_dir(folder, overwrite=True) as tmp:
        for name, mesh in meshes.items():
            mesh.export(tmp / f"{name}.ply")
        files = {name: folder / f"{name}.ply" for name in meshes}
        (tmp / urdf_path.name).write_text(_urdf(side, joints, files, meshes))
    return urdf_path
