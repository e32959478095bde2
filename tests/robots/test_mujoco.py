"""The generated MuJoCo model against Pinocchio: body, site and mesh poses; actuators; mimic equalities."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import cKDTree

from h2r.robots.meshes import geometry_mesh
from tests.robots.conftest import random_q

TOL = 1e-6


@functools.cache
def compiled(robot):
    return robot.mujoco_model()


def set_qpos(model, data, robot, q):
    """Independent joints from q, mimic joints from their sources (so the equalities hold)."""
    for name, value in robot.full_configuration(q).items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = value


def pose(pos, mat) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.reshape(mat, (3, 3)), pos
    return T


def test_structure_matches_pinocchio(robot):
    m = compiled(robot)
    assert sorted(m.joint(i).name for i in range(m.njnt)) == sorted(robot.full_joint_names)
    assert [m.actuator(i).name for i in range(m.nu)] == list(robot.joint_names)
    np.testing.assert_allclose(m.actuator_ctrlrange, np.column_stack([robot.q_lower, robot.q_upper]))
    assert m.neq == len(robot.mimic)
    assert {m.site(i).name for i in range(m.nsite)} >= {robot.ee_frame, *robot.fingertip_frames}


def test_body_and_site_poses_equal_pinocchio_on_100_configurations(robot):
    m = compiled(robot)
    d = mujoco.MjData(m)
    pd = robot.model.createData()
    bodies = [(b, robot.frame_id(m.body(b).name)) for b in range(1, m.nbody)]
    sites = [(s, robot.frame_id(m.site(s).name)) for s in range(m.nsite)]
    for q in random_q(robot, 100, seed=1):
        set_qpos(m, d, robot, q)
        mujoco.mj_kinematics(m, d)
        pin.framesForwardKinematics(robot.model, pd, q)
        for b, f in bodies:
            np.testing.assert_allclose(pose(d.xpos[b], d.xmat[b]), pd.oMf[f].homogeneous, atol=TOL)
        for s, f in sites:
            np.testing.assert_allclose(pose(d.site_xpos[s], d.site_xmat[s]), pd.oMf[f].homogeneous, atol=TOL)


def _visual_pieces(m, robot) -> list[tuple[int, str]]:
    """(visual geometry index, MuJoCo geom name) of every colour piece of every visual geometry."""
    names = {m.geom(i).name for i in range(m.ngeom)}
    return [(g, name) for g, obj in enumerate(robot.visual_model.geometryObjects)
            for name in sorted(names) if name == f"visual:{obj.name}" or name.startswith(f"visual:{obj.name}/")]


def test_visual_meshes_sit_where_pinocchio_puts_them(robot):
    """Mesh vertices in the world agree (MuJoCo may re-centre a mesh, so compare vertices, not geom frames)."""
    m = compiled(robot)
    d = mujoco.MjData(m)
    geometries = robot.visual_geometries()
    pieces = _visual_pieces(m, robot)
    assert {g for g, _ in pieces} == set(range(len(geometries)))
    # MuJoCo's geom frame differs from Pinocchio's by a fixed per-mesh offset; find it once at q0 ...
    q0 = random_q(robot, 1, seed=2)[0]
    set_qpos(m, d, robot, q0)
    mujoco.mj_kinematics(m, d)
    T_pin = robot.link_poses(q0[None])[0]
    offsets = []
    for g, name in pieces:
        gid = m.geom(name).id
        mesh = m.geom_dataid[gid]
        local = m.mesh_vert[m.mesh_vertadr[mesh]: m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
        T_mj = pose(d.geom_xpos[gid], d.geom_xmat[gid])
        world_mj = local @ T_mj[:3, :3].T + T_mj[:3, 3]
        world_pin = geometries[g].mesh.vertices @ T_pin[g, :3, :3].T + T_pin[g, :3, 3]
        distance, _ = cKDTree(world_pin).query(world_mj)
        assert distance.max() < TOL, name
        offsets.append(np.linalg.inv(T_pin[g]) @ T_mj)
    # ... then the geom frames must follow Pinocchio's on 100 configurations.
    for q in random_q(robot, 100, seed=3):
        set_qpos(m, d, robot, q)
        mujoco.mj_kinematics(m, d)
        T_pin = robot.link_poses(q[None])[0]
        for (g, name), offset in zip(pieces, offsets):
            gid = m.geom(name).id
            np.testing.assert_allclose(pose(d.geom_xpos[gid], d.geom_xmat[gid]), T_pin[g] @ offset, atol=TOL)


def test_visual_geoms_draw_each_face_in_its_own_colour(robot):
    """Every colour piece has one of its geometry's face colours; together they hold all its faces, by area."""
    m = compiled(robot)
    for g, obj in enumerate(robot.visual_model.geometryObjects):
        mesh = geometry_mesh(obj)
        face_rgba = np.asarray(mesh.visual.face_colors, dtype=np.uint8)
        names = [name for k, name in _visual_pieces(m, robot) if k == g]
        colours = {tuple(np.round(m.geom(name).rgba * 255).astype(int)) for name in names}
        assert colours == {tuple(int(c) for c in rgba) for rgba in face_rgba}, obj.name
        areas = {tuple(int(c) for c in rgba): mesh.area_faces[(face_rgba == rgba).all(axis=1)].sum()
                 for rgba in np.unique(face_rgba, axis=0)}
        for name in names:
            gid = m.geom(name).id
            piece = m.geom_dataid[gid]
            faces = m.mesh_face[m.mesh_faceadr[piece]: m.mesh_faceadr[piece] + m.mesh_facenum[piece]]
            verts = m.mesh_vert[m.mesh_vertadr[piece]: m.mesh_vertadr[piece] + m.mesh_vertnum[piece]]
            area = 0.5 * np.linalg.norm(np.cross(verts[faces[:, 1]] - verts[faces[:, 0]],
                                                 verts[faces[:, 2]] - verts[faces[:, 0]]), axis=1).sum()
            assert area == pytest.approx(areas[tuple(np.round(m.geom(name).rgba * 255).astype(int))], rel=1e-4), name


def _equality_violation(m, d) -> np.ndarray:
    mujoco.mj_forward(m, d)
    return d.efc_pos[d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]


def test_mimic_equalities_hold_exactly_and_detect_violations(robot):
    if not robot.mimic:
        pytest.skip(f"{robot.name} has no mimic joints")
    m = compiled(robot)
    d = mujoco.MjData(m)
    for q in random_q(robot, 20, seed=4):
        set_qpos(m, d, robot, q)
        violation = _equality_violation(m, d)
        assert violation.shape == (len(robot.mimic),)
        np.testing.assert_allclose(violation, 0.0, atol=1e-12)
    d.qpos[m.jnt_qposadr[m.joint(robot.mimic[0].name).id]] += 0.01
    assert np.abs(_equality_violation(m, d)).max() == pytest.approx(0.01, rel=1e-9)


def test_position_actuators_track_and_mimic_joints_follow_in_simulation(robot):
    m = compiled(robot)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(5)
    middle = (robot.q_lower + robot.q_upper) / 2
    set_qpos(m, d, robot, middle)
    target = middle + 0.05 * (robot.q_upper - robot.q_lower) * rng.uniform(-1, 1, robot.nq)
    d.ctrl[:] = target
    for _ in range(1500):  # 3 s
        mujoco.mj_step(m, d)
    adr = {name: m.jnt_qposadr[m.joint(name).id] for name in robot.full_joint_names}
    q = np.array([d.qpos[adr[name]] for name in robot.joint_names])
    np.testing.assert_allclose(q, target, atol=2e-3)
    for mimic in robot.mimic:
        expected = mimic.multiplier * d.qpos[adr[mimic.source]] + mimic.offset
        assert abs(d.qpos[adr[mimic.name]] - expected) < 1e-4, mimic.name
