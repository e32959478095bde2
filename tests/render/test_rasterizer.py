"""The OpenGL rasteriser against Open3D ray casting and analytic shapes."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from render import Camera, MeshPart, Rasterizer, RenderError, part_from_trimesh

H, W = 480, 832
CAMERA = Camera(np.array([[610.0, 0.0, 415.3], [0.0, 605.0, 238.7], [0.0, 0.0, 1.0]]), H, W)


def _pose(rotvec: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = t
    return T


def _scene_parts() -> list[MeshPart]:
    box = trimesh.creation.box((0.2, 0.12, 0.08))
    box.visual.face_colors = [200, 40, 40, 255]
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.07)
    cylinder = trimesh.creation.cylinder(radius=0.03, height=0.25, sections=48)
    return [part_from_trimesh(box, "box"), part_from_trimesh(sphere, "sphere", is_eef=True),
            part_from_trimesh(cylinder, "cylinder", is_eef=True)]


def _raycast(parts: list[MeshPart], T_cam_part: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Depth (H, W) and part id (H, W) by Open3D ray casting through the pixel centres."""
    scene = o3d.t.geometry.RaycastingScene()
    for part, T in zip(parts, T_cam_part):
        vertices = part.vertices @ T[:3, :3].T + T[:3, 3]
        scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)),
                            o3d.core.Tensor(part.faces.astype(np.uint32)))
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    directions = np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3) @ np.linalg.inv(camera.K).T  # z = 1
    rays = np.hstack([np.zeros_like(directions), directions]).astype(np.float32)
    hit = scene.cast_rays(o3d.core.Tensor(rays))
    t_hit = hit["t_hit"].numpy().reshape(camera.height, camera.width)
    ids = hit["geometry_ids"].numpy().astype(np.int64).reshape(camera.height, camera.width)
    hit_any = np.isfinite(t_hit)
    return np.where(hit_any, t_hit, 0.0), np.where(hit_any, ids, -1)


@pytest.fixture(scope="module")
def rasterizer() -> Rasterizer:
    r = Rasterizer(_scene_parts(), H, W)
    yield r
    r.release()


def test_depth_and_masks_match_open3d_raycasting(rasterizer: Rasterizer) -> None:
    parts = _scene_parts()
    poses = np.stack([np.stack([_pose(np.array([0.3, 0.5, 0.1]), np.array([-0.12, 0.03, 0.9])),
                                _pose(np.array([0.0, 0.0, 0.0]), np.array([0.05, -0.02, 0.8])),
                                _pose(np.array([1.2, 0.2, 0.4]), np.array([0.18, 0.05, 0.75]))]),
                      np.stack([_pose(np.array([-0.4, 0.9, 0.0]), np.array([0.0, 0.1, 1.1])),
                                _pose(np.array([0.0, 0.0, 0.0]), np.array([-0.3, -0.15, 0.6])),
                                _pose(np.array([0.1, 1.5, 0.2]), np.array([0.45, 0.0, 0.7]))]),
                      # partly out of view: across the left and bottom image borders
                      np.stack([_pose(np.array([0.0, 0.3, 0.0]), np.array([-0.62, 0.1, 0.9])),
                                _pose(np.array([0.0, 0.0, 0.0]), np.array([0.1, 0.3, 0.7])),
                                _pose(np.array([0.4, 0.2, 0.9]), np.array([0.2, -0.3, 0.8]))])])
    streams = rasterizer.render(poses, CAMERA)
    assert streams.mask[2][:, 0].any() and streams.mask[2][-1].any()  # cut by the image borders
    for t in range(len(poses)):
        ref_depth, ref_ids = _raycast(parts, poses[t], CAMERA)
        both = (streams.seg[t] >= 0) & (ref_ids >= 0)
        assert both.sum() > 5_000
        assert np.median(np.abs(streams.depth_m[t][both] - ref_depth[both])) <= 1e-3
        assert np.mean(streams.seg[t] == ref_ids) >= 0.99
        assert np.mean((streams.depth_m[t] > 0) == (ref_depth > 0)) >= 0.99


def test_plane_and_sphere_depth_are_analytic() -> None:
    plane = trimesh.Trimesh([[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], [[0, 1, 2], [0, 2, 3]])
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.1)
    camera = CAMERA.resized(120, 208)
    renderer = Rasterizer([part_from_trimesh(plane, "plane"), part_from_trimesh(sphere, "sphere")], 120, 208)
    T_plane = _pose(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.5]))
    centre = np.array([0.05, -0.03, 0.7])
    T_sphere = _pose(np.array([0.0, 0.0, 0.0]), centre)
    streams = renderer.render(np.stack([T_plane, T_sphere])[None], camera)
    renderer.release()
    u, v = np.meshgrid(np.arange(208), np.arange(120))
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(camera.K).T  # (H, W, 3), z = 1
    a, b = np.sum(rays**2, -1), -2 * rays @ centre
    disc = b**2 - 4 * a * (centre @ centre - 0.1**2)
    z_sphere = np.where(disc > 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 1.5)
    inner = (disc > 0.02 * b**2) | (disc <= 0)  # away from the silhouette
    assert np.abs(streams.depth_m[0] - z_sphere)[inner].max() < 5e-4
    assert np.mean((streams.seg[0] == 1) == (disc > 0)) > 0.995
    assert np.all(streams.depth_m[0][streams.seg[0] == 0] == pytest.approx(1.5, abs=1e-5))


def test_projected_point_lands_on_rendered_pixel() -> None:
    marker = trimesh.creation.icosphere(subdivisions=2, radius=0.004)
    renderer = Rasterizer([part_from_trimesh(marker, "marker")], H, W)
    points = np.array([[0.1, -0.05, 0.6], [-0.3, 0.2, 1.2], [0.35, 0.15, 0.8]])
    poses = np.stack([_pose(np.zeros(3), p) for p in points])[:, None]
    streams = renderer.render(poses, CAMERA)
    renderer.release()
    for t, p in enumerate(points):
        v, u = np.nonzero(streams.mask[t])
        assert np.hypot(u.mean() - CAMERA.project(p)[0], v.mean() - CAMERA.project(p)[1]) <= 1.5


def test_eef_depth_only_on_eef_parts(rasterizer: Rasterizer) -> None:
    poses = np.stack([_pose(np.array([0.2, 0.1, 0.0]), np.array([0.0, 0.0, 0.9])),
                      _pose(np.zeros(3), np.array([0.05, 0.0, 0.85])),
                      _pose(np.array([1.5, 0.0, 0.0]), np.array([-0.1, 0.05, 0.8]))])[None]
    streams = rasterizer.render(poses, CAMERA)
    eef_pixels = np.isin(streams.seg, [1, 2])
    assert eef_pixels.any() and (streams.seg == 0).any()
    assert np.array_equal(streams.eef_depth_m > 0, eef_pixels)
    assert np.array_equal(streams.eef_depth_m[eef_pixels], streams.depth_m[eef_pixels])


def test_out_of_view_and_behind_camera_give_empty_streams(rasterizer: Rasterizer) -> None:
    behind = np.stack([_pose(np.zeros(3), np.array([0.0, 0.0, -1.0]))] * 3)
    aside = np.stack([_pose(np.zeros(3), np.array([5.0, 0.0, 1.0]))] * 3)
    streams = rasterizer.render(np.stack([behind, aside]), CAMERA)
    assert not streams.mask.any() and not streams.depth_m.any() and not streams.eef_depth_m.any()
    assert not streams.rgb.any()


def test_near_plane_clips_geometry_straddling_the_camera(rasterizer: Rasterizer) -> None:
    straddle = _pose(np.zeros(3), np.array([0.12, 0.0, 0.02]))  # box: x in [0.02, 0.22], z in [-0.02, 0.06]
    far = _pose(np.zeros(3), np.array([5.0, 0.0, 1.0]))
    streams = rasterizer.render(np.stack([straddle, far, far])[None], CAMERA, near_m=0.01)
    visible = streams.depth_m[streams.mask]
    assert visible.size > 0 and visible.min() >= 0.01 - 1e-6


def test_colours_come_from_the_mesh(rasterizer: Rasterizer) -> None:
    poses = np.stack([_pose(np.zeros(3), np.array([0.0, 0.0, 0.9]))] +
                     [_pose(np.zeros(3), np.array([5.0, 0.0, 1.0]))] * 2)[None]
    streams = rasterizer.render(poses, CAMERA)
    rgb = streams.rgb[0][streams.mask[0]]
    assert np.all(rgb[:, 0] > 2 * rgb[:, 1]) and np.all(rgb[:, 0] > 2 * rgb[:, 2])


@pytest.mark.parametrize("K", [np.eye(4), np.array([[0.0, 0, 10], [0, 100, 10], [0, 0, 1]]),
                               np.array([[100.0, 0, 10], [0, -5, 10], [0, 0, 1]])])
def test_bad_intrinsics_raise_one_line_error(K: np.ndarray) -> None:
    with pytest.raises(RenderError) as err:
        Camera(K, 10, 10)
    assert "\n" not in str(err.value)


def test_size_and_pose_mismatch_raise(rasterizer: Rasterizer) -> None:
    with pytest.raises(RenderError, match="480x832"):
        rasterizer.render(np.tile(np.eye(4), (1, 3, 1, 1)), CAMERA.resized(240, 416))
    with pytest.raises(RenderError, match=r"\(T, 3, 4, 4\)"):
        rasterizer.render(np.tile(np.eye(4), (1, 2, 1, 1)), CAMERA)


def test_forked_process_gets_an_error_not_a_hang(rasterizer: Rasterizer) -> None:
    import multiprocessing

    def child(queue) -> None:
        try:
            Rasterizer(_scene_parts(), 8, 8)
            queue.put("created")
        except RenderError as exc:
            queue.put(str(exc))

    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    process = ctx.Process(target=child, args=(queue,))
    process.start()
    message = queue.get(timeout=60)
    process.join(timeout=10)
    assert "spawn" in message
