"""The shared scene randomisation: ranges, layouts without overlap, cameras that see the objects, textures,
and a robot attached at any base pose."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from h2r.robots import load_robot
from h2r.sim.camera import intrinsics
from h2r.sim.scene import (
    ROBOT_PREFIX,
    SCENE_PREFIX,
    TABLES,
    SceneConfig,
    build_world,
    robot_geom_ids,
    sample_layout,
)

CFG = SceneConfig()
LAYOUTS = [sample_layout(np.random.default_rng([11, i]), CFG) for i in range(40)]


def test_layouts_are_deterministic_and_varied():
    assert sample_layout(np.random.default_rng([11, 3]), CFG) == LAYOUTS[3]
    assert len({lay.table for lay in LAYOUTS}) >= 6
    assert {o.shape for lay in LAYOUTS for o in lay.objects} == set(CFG.shapes)
    assert {len(lay.objects) for lay in LAYOUTS} >= {1, 2, 3, 4, 5}
    assert {len(lay.lights) for lay in LAYOUTS} == {1, 2, 3}
    assert any(o.texture != "none" for lay in LAYOUTS for o in lay.objects)
    assert any(TABLES[lay.table].builtin != "none" for lay in LAYOUTS)
    assert any(TABLES[lay.table].builtin == "none" for lay in LAYOUTS)


def test_objects_rest_on_the_table_apart_and_within_the_size_range():
    lo, hi = CFG.half_size_m
    for lay in LAYOUTS:
        for i, a in enumerate(lay.objects):
            assert a.pos_m[2] == a.half_size_m[2]  # resting on z = 0
            assert lo * 0.5 <= min(a.half_size_m) and max(a.half_size_m[:2]) <= 2 * hi
            assert CFG.workspace_x_m[0] <= a.pos_m[0] <= CFG.workspace_x_m[1]
            for b in lay.objects[i + 1:]:
                apart_m = np.linalg.norm(np.subtract(a.pos_m[:2], b.pos_m[:2]))
                assert apart_m - a.footprint_radius_m - b.footprint_radius_m > CFG.min_gap_m - 1e-12


def test_cameras_look_at_the_objects_from_0_4_to_1_m_and_see_every_object():
    height, width = 64, 112
    for lay in LAYOUTS:
        assert [c.name for c in lay.cameras] == ["fixed", "moving"]
        assert not lay.cameras[0].moving and lay.cameras[1].moving
        xy = np.array([o.pos_m[:2] for o in lay.objects])
        np.testing.assert_allclose(lay.target_m[:2], 0.5 * (xy.min(0) + xy.max(0)), atol=1e-12)
        for cam in lay.cameras:
            assert CFG.camera_distance_m[0] <= cam.distance_m <= CFG.camera_distance_m[1]
            poses = cam.poses(5)
            np.testing.assert_allclose(np.linalg.norm(poses[:, :3, 3] - lay.target_m, axis=1), cam.distance_m)
            K = intrinsics(cam.fovy, height, width)
            for T in poses:
                uv = (np.array([o.pos_m for o in lay.objects]) - T[:3, 3]) @ T[:3, :3] @ K.T
                uv = uv[:, :2] / uv[:, 2:]
                assert (uv >= -0.5).all() and (uv <= [width - 0.5, height - 0.5]).all()


def test_textured_world_compiles_with_named_scene_parts():
    lay = next(lay for lay in LAYOUTS if TABLES[lay.table].builtin != "none" and any(
        o.texture != "none" for o in lay.objects))
    model = build_world(lay, None, 48, 64).compile()
    assert model.ntex >= 2 and model.ncam == 2
    table = model.geom(SCENE_PREFIX + "table")
    assert model.mat_texid[table.matid[0], mujoco.mjtTextureRole.mjTEXROLE_RGB] >= 0
    assert all(model.geom(g).name.startswith(SCENE_PREFIX) for g in range(model.ngeom))
    for obj in lay.objects:
        assert model.joint(SCENE_PREFIX + obj.name).type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert all(not model.light_castshadow[i] for i in range(model.nlight))
    again = mujoco.MjModel.from_xml_string(build_world(lay, None, 48, 64).to_xml())  # what scene_xml holds
    assert again.ntex == model.ntex and again.ngeom == model.ngeom


@pytest.mark.parametrize("yaw", [0.0, 2.0])
def test_attach_robot_puts_the_base_at_the_given_pose(yaw):
    robot = load_robot("panda_gripper")
    T_world_base = np.eye(4)
    T_world_base[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    T_world_base[:3, 3] = [-0.1, 0.3, 0.0]
    placed, default = (build_world(LAYOUTS[0], robot.mujoco_spec(), 48, 64, T_world_base=T).compile()
                       for T in (T_world_base, None))
    poses = []
    for model in (placed, default):
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        robot_bodies = [b for b in range(model.nbody) if model.body(b).name.startswith(ROBOT_PREFIX)]
        poses.append([np.block([[data.xmat[b].reshape(3, 3), data.xpos[b][:, None]], [np.zeros((1, 3)), 1.0]])
                      for b in robot_bodies])
    # by default the base frame is the world frame; placed, every robot body is moved by T_world_base
    for T_placed, T_base_body in zip(*poses):
        np.testing.assert_allclose(T_placed, T_world_base @ T_base_body, atol=1e-9)
    geoms = robot_geom_ids(placed)
    assert len(geoms) > 0 and all(not placed.geom(g).name.startswith(SCENE_PREFIX) for g in geoms)
