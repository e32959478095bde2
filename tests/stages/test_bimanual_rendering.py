"""Both arms of a two-arm robot in one rendering pass: against Open3D ray casting of both arms' original meshes
(depth, which arm each pixel shows), the end-effector depth of both hands, and the streams' segmentation names."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest

from h2r.formats.bimanual_trajectory import BimanualTrajectory, load_bimanual_trajectory, save_bimanual_trajectory
from h2r.formats.trajectory import Trajectory
from h2r.robots.bimanual import load_bimanual
from h2r.stages.conditions import segmentation_meta
from h2r.stages.robot_rendering import render_arms_streams, render_robot_streams
from render import Camera, look_at, part_from_trimesh

H, W = 240, 416
CAMERA = Camera(np.array([[300.0, 0, 207.5], [0, 300.0, 119.5], [0, 0, 1]]), H, W)
SEPARATION_M = 0.6


@pytest.fixture(scope="module")
def pair():
    return load_bimanual("bimanual_panda_inspire")


def _q(robot, n: int, phase: float) -> np.ndarray:
    mid, half = (robot.q_lower + robot.q_upper) / 2, (robot.q_upper - robot.q_lower) / 2
    return mid + half * 0.5 * np.sin(phase + np.arange(n)[:, None] + np.arange(robot.nq)[None])


def _arms(pair, n: int = 2) -> list:
    """Both arms facing +x, the right one at y = -0.3, seen from in front (+x) and above."""
    T_cam_world = np.linalg.inv(look_at(np.array([1.8, 0.0, 1.0]), np.array([0.3, 0.0, 0.35]),
                                        np.array([0.0, 0.0, 1.0])))
    arms = []
    for k, (side, robot) in enumerate(pair.arms.items()):
        T_world_base = np.eye(4)
        T_world_base[1, 3] = (-0.5 if side == "right" else 0.5) * SEPARATION_M
        arms.append((robot, _q(robot, n, 1.7 * k), T_cam_world @ T_world_base))
    return arms


def _raycast(arms, t: int) -> tuple[np.ndarray, np.ndarray]:
    """Depth (H, W) and the index of the arm hit (-1 none) by ray casting the original visual meshes."""
    scene = o3d.t.geometry.RaycastingScene()
    arm_of_geometry = []
    for k, (robot, q, T_cam_base) in enumerate(arms):
        for g, T in zip(robot.visual_geometries(), T_cam_base @ robot.link_poses(q[t][None])[0]):
            part = part_from_trimesh(g.mesh, g.link)
            vertices = part.vertices @ T[:3, :3].T + T[:3, 3]
            scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)),
                                o3d.core.Tensor(part.faces.astype(np.uint32)))
            arm_of_geometry.append(k)
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    directions = np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3) @ np.linalg.inv(CAMERA.K).T
    hit = scene.cast_rays(o3d.core.Tensor(np.hstack([np.zeros_like(directions), directions]).astype(np.float32)))
    t_hit = hit["t_hit"].numpy().reshape(H, W)  # along rays with z = 1: the camera-frame depth
    ids = hit["geometry_ids"].numpy().astype(np.int64).reshape(H, W)
    seen = np.isfinite(t_hit)
    return np.where(seen, t_hit, 0.0), np.where(seen, np.array(arm_of_geometry)[np.where(seen, ids, 0)], -1)


def test_one_pass_of_both_arms_matches_ray_casting_and_tells_the_arms_apart(pair):
    arms = _arms(pair)
    streams = render_arms_streams(arms, CAMERA)
    n_right = len(pair.right.visual_geometries())
    for t in range(2):
        depth, arm = _raycast(arms, t)
        ours_arm = np.where(streams.seg[t] < 0, -1, (streams.seg[t] >= n_right).astype(int))
        assert (arm == 0).sum() > 500 and (arm == 1).sum() > 500  # both arms in view
        both = (depth > 0) & (streams.depth_m[t] > 0)
        assert both.sum() / max((depth > 0).sum(), 1) > 0.97  # simplified meshes: ~1% of pixels differ
        assert np.median(np.abs(streams.depth_m[t][both] - depth[both])) < 2e-3
        assert (ours_arm[both] == arm[both]).mean() > 0.99


def test_each_arm_in_the_pair_renders_as_it_does_alone_where_it_is_nearest(pair):
    arms = _arms(pair)
    together = render_arms_streams(arms, CAMERA)
    alone = [render_robot_streams(robot, q, T, CAMERA) for robot, q, T in arms]
    n_right = len(pair.right.visual_geometries())
    depth = np.stack([np.where(s.depth_m > 0, s.depth_m, np.inf) for s in alone])  # (2, T, H, W)
    nearest = np.argmin(depth, axis=0)
    seen = np.isfinite(depth.min(axis=0))
    np.testing.assert_array_equal(together.seg >= 0, seen)
    for k, s in enumerate(alone):
        mine = seen & (nearest == k)
        offset = 0 if k == 0 else n_right
        np.testing.assert_array_equal(together.seg[mine], s.seg[mine] + offset)
        np.testing.assert_array_equal(together.depth_m[mine], s.depth_m[mine])
        np.testing.assert_array_equal(together.eef_depth_m[mine], s.eef_depth_m[mine])
    # both hands are in the end-effector depth
    for k in range(2):
        assert ((together.eef_depth_m > 0) & (nearest == k) & seen).sum() > 100


def test_segmentation_names_each_arm_and_its_end_effector_parts(pair):
    meta = segmentation_meta(pair)
    n_right, n_left = len(pair.right.visual_geometries()), len(pair.left.visual_geometries())
    assert len(meta["seg_links"]) == len(meta["seg_is_eef"]) == n_right + n_left
    assert all(link.startswith("right/") for link in meta["seg_links"][:n_right])
    assert all(link.startswith("left/") for link in meta["seg_links"][n_right:])
    eef = [g.is_eef for g in pair.right.visual_geometries()] + [g.is_eef for g in pair.left.visual_geometries()]
    assert meta["seg_is_eef"] == eef and sum(eef[:n_right]) > 0 and sum(eef[n_right:]) > 0


def test_two_arm_trajectory_file_round_trips(tmp_path, pair):
    arms = _arms(pair, 3)
    trajectory = BimanualTrajectory(pair.name, *(Trajectory(q=q, joint_names=robot.joint_names, fps=16.0,
                                                            robot=robot.name, T_cam_base=T) for robot, q, T in arms))
    save_bimanual_trajectory(tmp_path / "traj.npz", trajectory)
    back = load_bimanual_trajectory(tmp_path / "traj.npz")
    assert back.robot == pair.name and back.joint_names == trajectory.joint_names
    for side in ("right", "left"):
        a, b = trajectory.arms[side], back.arms[side]
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.T_cam_base, b.T_cam_base)
        assert a.robot == b.robot and a.joint_names == b.joint_names
