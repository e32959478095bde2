"""A MuJoCo model (``mujoco.MjSpec``) generated from a robot's Pinocchio model and geometry.

One MuJoCo body per Pinocchio joint, named after the link it moves, at the joint placement; the
joints keep their Pinocchio names. Fixed links (tips, ``h2r_palm``, flanges) become sites with
their link names. Visual meshes go in geom group 1 without contacts, one geom per face colour (MuJoCo
draws a mesh in one colour); collision geometries in group 3 collide with the scene but not with the
robot itself (contype 2, conaffinity 1).

Every independent joint gets a position actuator named after it, with the URDF's position limits
as control range and its effort limit as force range (kp = effort / 0.05 rad or m). Each mimic
joint is tied to its source by a joint equality ``q = offset + multiplier · q_source``. Bodies
are gravity-compensated, as the arms' own controllers do. Joint
armature ``4 kp dt²`` and critically damped actuators (``dampratio`` 1) keep the position loops
stable at the time step for the light finger links.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import pinocchio as pin

from h2r.errors import H2RError
from h2r.robots.batch_fk import joint_axis
from h2r.robots.meshes import cached_mesh_file, colour_pieces, geometry_mesh

if TYPE_CHECKING:
    from h2r.robots.spec import Robot

TIMESTEP = 0.002  # s
STIFFNESS_ERROR = 0.05  # rad or m of error at which a position actuator exerts its full effort
MIN_MASS = 1e-4  # kg, for bodies whose URDF gives none
VISUAL_GROUP, COLLISION_GROUP = 1, 3
COLLISION_RGBA = (0.5, 0.5, 0.5, 0.3)


def _quat(R: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    q = pin.Quaternion(np.asarray(R))  # Pinocchio stores (x, y, z, w)
    return np.array([q.w, q.x, q.y, q.z])


def _set_inertia(body: mujoco.MjsBody, inertia: pin.Inertia) -> None:
    if inertia.mass < MIN_MASS:
        body.mass, body.ipos, body.inertia = MIN_MASS, np.zeros(3), np.full(3, 1e-9)
        return
    inertia_com = inertia.inertia  # (3, 3) about the centre of mass, joint-frame axes
    body.mass = inertia.mass
    body.ipos = inertia.lever
    body.fullinertia = [inertia_com[i, j] for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))]


@dataclass(frozen=True)
class _MeshGeom:
    name: str
    joint: int  # Pinocchio parent joint = MuJoCo body index
    file: str  # cached STL
    placement: pin.SE3  # T_joint_geom
    rgba: tuple[float, float, float, float]


@functools.cache
def _mesh_geoms(robot: Robot, visual: bool) -> tuple[_MeshGeom, ...]:
    """The robot's visual or collision meshes written to the cache once per robot and kind."""
    if visual:
        geometry = robot.visual_model
    else:
        try:
            geometry = pin.buildGeomFromUrdfString(robot.model, robot.urdf_xml, pin.GeometryType.COLLISION)
        except (RuntimeError, ValueError) as exc:
            raise H2RError(f"robot {robot.name}: cannot load its collision geometry ({exc})") from None
    out = []
    for obj in geometry.geometryObjects:
        mesh = geometry_mesh(obj)
        pieces = colour_pieces(mesh) if visual else [(mesh, COLLISION_RGBA)]
        for k, (piece, rgba) in enumerate(pieces):
            name = visual_geom_name(obj.name, k, len(pieces)) if visual else f"collision:{obj.name}"
            out.append(_MeshGeom(name, int(obj.parentJoint), str(cached_mesh_file(piece)), obj.placement.copy(),
                                 tuple(float(c) for c in rgba)))
    return tuple(out)


def visual_geom_name(geometry: str, piece: int, pieces: int) -> str:
    """The MuJoCo geom of one colour ``piece`` of a visual geometry drawn in ``pieces`` colours."""
    return f"visual:{geometry}" if pieces == 1 else f"visual:{geometry}/{piece}"


def _add_geoms(spec: mujoco.MjSpec, bodies: list, robot: Robot, visual: bool) -> None:
    for item in _mesh_geoms(robot, visual):
        spec.add_mesh(name=item.name, file=item.file)
        geom = bodies[item.joint].add_geom(name=item.name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=item.name,
                                           pos=item.placement.translation, quat=_quat(item.placement.rotation),
                                           rgba=item.rgba)
        geom.group, geom.contype, geom.conaffinity = (VISUAL_GROUP, 0, 0) if visual else (COLLISION_GROUP, 2, 1)


def build_mujoco_spec(robot: Robot, collisions: bool = True) -> mujoco.MjSpec:
    """The MuJoCo spec of ``robot`` (fixed base at the world origin = the robot's base frame)."""
    model = robot.full_model
    spec = mujoco.MjSpec()
    spec.modelname = robot.name
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.compiler.degree = False  # joint ranges in radians
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    body_frames = {f.parentJoint: f for f in reversed(list(model.frames)) if f.type == pin.BODY}
    bodies = [spec.worldbody]
    independent = set(robot.joint_names)
    for j in range(1, model.njoints):
        name, placement = model.names[j], model.jointPlacements[j]
        body = bodies[model.parents[j]].add_body(name=body_frames[j].name, pos=placement.translation,
                                                 quat=_quat(placement.rotation))
        _set_inertia(body, model.inertias[j])
        body.gravcomp = 1.0  # like the arms' own controllers, actuators work against gravity-free links
        kind, axis = joint_axis(model.joints[j])
        limits = [model.lowerPositionLimit[j - 1], model.upperPositionLimit[j - 1]]
        joint = body.add_joint(name=name, axis=axis, range=limits,
                               type=mujoco.mjtJoint.mjJNT_HINGE if kind == "revolute" else mujoco.mjtJoint.mjJNT_SLIDE)
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        effort = float(model.effortLimit[j - 1]) or 1.0
        kp = effort / STIFFNESS_ERROR
        joint.armature = 4.0 * kp * TIMESTEP**2
        if name in independent:
            actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            actuator.set_to_position(kp=kp, dampratio=1.0)
            actuator.ctrlrange = joint.range
            actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            actuator.forcerange = [-effort, effort]
            actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        bodies.append(body)
    for m in robot.mimic:
        spec.add_equality(name=f"mimic:{m.name}", type=mujoco.mjtEq.mjEQ_JOINT, name1=m.name, name2=m.source,
                          data=[m.offset, m.multiplier] + [0.0] * 10,  # polycoef
                          solref=[2 * TIMESTEP, 1.0])  # as stiff as the time step allows
    moving_links = {body_frames[j].name for j in range(1, model.njoints)}
    for frame in model.frames:
        if frame.type == pin.BODY and frame.name not in moving_links:
            bodies[frame.parentJoint].add_site(name=frame.name, pos=frame.placement.translation,
                                               quat=_quat(frame.placement.rotation), size=[0.004, 0, 0])
    _add_geoms(spec, bodies, robot, visual=True)
    if collisions:
        _add_geoms(spec, bodies, robot, visual=False)
    return spec
