"""Registry robots: declared joints and frames, mimic couplings read back from the URDF, batched link poses."""

from __future__ import annotations

import dataclasses
import time
import xml.etree.ElementTree as ET

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import cKDTree

from h2r.robots import load_robot, robot_names
from h2r.robots.batch_fk import BatchFK
from h2r.robots.meshes import cached_npz
from tests.robots.conftest import random_q

REQUIRED = {"panda_inspire", "panda_inspire_left", "panda_allegro", "xarm7_inspire", "ur5_inspire", "panda_gripper"}


def test_registry_names_and_default():
    names = robot_names()
    assert names[0] == "panda_inspire" and REQUIRED <= set(names)
    assert load_robot("panda_inspire") is load_robot("panda_inspire")  # cached


def test_declared_joints_limits_and_frames(robot):
    assert robot.nq == len(robot.joint_names) == len(robot.arm_joints) + len(robot.hand_joints)
    assert robot.joint_names == robot.arm_joints + robot.hand_joints
    for array in (robot.q_lower, robot.q_upper, robot.v_max):
        assert array.shape == (robot.nq,) and np.isfinite(array).all()
    assert (robot.q_lower < robot.q_upper).all() and (robot.v_max > 0).all()
    for frame in (robot.ee_frame, *robot.fingertip_frames, *robot.intermediate_frames, *robot.eef_links):
        robot.frame_id(frame)
    assert len(robot.fingertip_frames) == len(robot.fingertip_keypoints)
    assert set(robot.fingertip_keypoints) <= {4, 8, 12, 16, 20} and {4, 8} <= set(robot.fingertip_keypoints)
    assert len(robot.intermediate_frames) == len(robot.intermediate_keypoints)
    assert not set(robot.arm_joints) & {m.name for m in robot.mimic}
    assert robot.hand_scale > 0
    eef = [g.is_eef for g in robot.visual_geometries()]
    assert any(eef) and not all(eef)


def test_mimic_couplings_are_the_urdf_ones(robot):
    """Robot.mimic is read from Pinocchio; check it against the <mimic> tags of the assembled URDF."""
    tags = {j.get("name"): j.find("mimic") for j in ET.fromstring(robot.urdf_xml).iter("joint")
            if j.find("mimic") is not None}
    expected = {name: (tag.get("joint"), float(tag.get("multiplier", 1.0)), float(tag.get("offset", 0.0)))
                for name, tag in tags.items()}
    assert {m.name: (m.source, m.multiplier, m.offset) for m in robot.mimic} == expected


def test_mimic_joints_follow_ratio_and_offset_exactly(robot):
    """Pinocchio's mimic model at q equals the unlocked model at the expanded configuration."""
    data, full_data = robot.model.createData(), robot.full_model.createData()
    for q in random_q(robot, 100, seed=7):
        values = robot.full_configuration(q)
        for m in robot.mimic:
            assert values[m.name] == m.multiplier * values[m.source] + m.offset
        pin.forwardKinematics(robot.model, data, q)
        pin.forwardKinematics(robot.full_model, full_data, np.array([values[n] for n in robot.full_joint_names]))
        for j in range(1, robot.model.njoints):
            np.testing.assert_allclose(data.oMi[j].homogeneous, full_data.oMi[j].homogeneous, atol=1e-12)


def test_link_poses_equal_pinocchio_geometry_placements(robot):
    q = random_q(robot, 100, seed=8)
    poses = robot.link_poses(q)
    assert poses.shape == (100, len(robot.visual_geometries()), 4, 4)
    data, gdata = robot.model.createData(), robot.visual_model.createData()
    for t in range(len(q)):
        pin.forwardKinematics(robot.model, data, q[t])
        pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
        np.testing.assert_allclose(poses[t], [m.homogeneous for m in gdata.oMg], atol=1e-12)
    geometries = robot.visual_geometries()
    for g, geometry in enumerate(geometries):  # T_base_geom = T_base_frame · T_frame_geom
        T_base_frame = robot.frame_pose(q[0], geometry.link)
        np.testing.assert_allclose(poses[0, g], T_base_frame @ geometry.placement, atol=1e-12)


def test_geometry_placements_are_kept_in_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("H2R_CACHE_DIR", str(tmp_path))
    robot = load_robot("panda_inspire")
    q = random_q(robot, 3, seed=11)
    built = dataclasses.replace(robot).link_poses(q)  # a fresh instance: nothing cached in memory
    (entry,) = (tmp_path / "geometry-placements").glob("*.npz")
    cached = dataclasses.replace(robot)
    np.testing.assert_array_equal(cached.link_poses(q), built)
    assert "visual_model" not in cached.__dict__, "the meshes were loaded although the cache had the placements"
    entry.write_bytes(b"damaged")
    np.testing.assert_array_equal(dataclasses.replace(robot).link_poses(q), built)


def test_batch_fk_handles_unaligned_and_prismatic_joints():
    urdf = """<robot name="t"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="r" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.1"/>
        <axis xyz="0.3 -0.5 0.8"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="p" type="prismatic"><parent link="b"/><child link="c"/><origin xyz="0 0.1 0" rpy="1 0 0"/>
        <axis xyz="1 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    q = np.random.default_rng(9).uniform(-1, 1, (50, model.nq))
    poses = BatchFK.from_model(model)(q)
    for t in range(len(q)):
        pin.forwardKinematics(model, data, q[t])
        np.testing.assert_allclose(poses[t], [m.homogeneous for m in data.oMi], atol=1e-12)


def test_link_poses_of_a_clip_take_a_few_milliseconds():
    robot = load_robot("panda_inspire")
    q = random_q(robot, 81, seed=10)
    robot.link_poses(q)
    start = time.perf_counter()
    for _ in range(5):
        robot.link_poses(q)
    per_clip = (time.perf_counter() - start) / 5
    assert per_clip < 0.05, f"{per_clip * 1e3:.1f} ms for 81 frames"  # ~1.5 ms unloaded; generous for shared CPUs


def test_visual_meshes_match_the_independent_coal_loader(robot):
    """trimesh (our loader: DAE units and node transforms, URDF scale) vs coal/assimp (Pinocchio's)."""
    checked = 0
    for obj, geometry in zip(robot.visual_model.geometryObjects, robot.visual_geometries()):
        if not isinstance(obj.geometry, coal.BVHModelOBBRSS):
            continue
        coal_vertices = np.array(obj.geometry.vertices())
        ours = geometry.mesh.vertices
        assert cKDTree(ours).query(coal_vertices)[0].max() < 1e-6, obj.name
        assert cKDTree(coal_vertices).query(ours)[0].max() < 1e-6, obj.name
        checked += 1
    assert checked > 0


def test_cached_npz_builds_once_and_rebuilds_a_damaged_entry(tmp_path):
    path, builds = tmp_path / "entry.npz", []

    def build() -> np.ndarray:
        builds.append(1)
        return np.arange(6.0).reshape(2, 3)

    def load() -> np.ndarray:
        return cached_npz(path, build, lambda value: {"x": value}, lambda data: data["x"])

    np.testing.assert_array_equal(load(), np.arange(6.0).reshape(2, 3))
    np.testing.assert_array_equal(load(), np.arange(6.0).reshape(2, 3))
    assert len(builds) == 1, "a second call rebuilt although the entry was cached"
    path.write_bytes(b"damaged")
    np.testing.assert_array_equal(load(), np.arange(6.0).reshape(2, 3))
    assert len(builds) == 2 and load().shape == (2, 3) and len(builds) == 2
