"""Moving-camera static context: TSDF fusion of hand-masked RGB-D, checked at a held-out view."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from skimage.metrics import peak_signal_noise_ratio

from render import Camera, MeshPart, Rasterizer, RenderError
from render.tsdf import TSDFConfig, fuse_tsdf, render_scene, scene_changes

H, W = 120, 160
CAMERA = Camera(np.array([[150.0, 0, 79.5], [0, 150, 59.5], [0, 0, 1]]), H, W)


def _coloured(mesh: trimesh.Trimesh, name: str) -> MeshPart:
    vertices, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=0.03)
    x, y, z = vertices.T
    rgb = np.stack([128 + 90 * np.sin(6 * x + 2 * z), 128 + 90 * np.cos(5 * y - 3 * z), 128 + 90 * np.sin(4 * (x + y))], -1)
    return MeshPart(name, vertices, faces, np.clip(rgb, 0, 255).astype(np.uint8))


def _scene(block_at: tuple[float, float, float] = (0.1, 0.19, 0.1)) -> MeshPart:
    floor = trimesh.creation.box((3.0, 0.02, 2.4), trimesh.transformations.translation_matrix([0, 0.3, 0]))
    wall = trimesh.creation.box((3.0, 1.8, 0.02), trimesh.transformations.translation_matrix([0, -0.6, 0.6]))
    block = trimesh.creation.box((0.25, 0.2, 0.25), trimesh.transformations.translation_matrix(block_at))
    parts = [_coloured(m, "x") for m in (floor, wall, block)]
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts])
    return MeshPart("scene", np.concatenate([p.vertices for p in parts]),
                    np.concatenate([p.faces + o for p, o in zip(parts, offsets)]),
                    np.concatenate([p.vertex_rgb for p in parts]))


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """T_world_cam of an OpenCV camera at ``eye`` looking at ``target`` (world y is down)."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
    T[:3, 3] = eye
    return T


def _trajectory(angles: np.ndarray) -> np.ndarray:
    return np.stack([_look_at(np.array([1.1 * np.sin(a), -0.25, 0.2 - 1.1 * np.cos(a)]), np.array([0.0, 0.1, 0.2]))
                     for a in angles])


def _render(parts: list[MeshPart], T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rasterizer = Rasterizer(parts, H, W, ambient=1.0, cull_closed=False)
    T_cam_world = np.linalg.inv(T_world_cam)
    streams = rasterizer.render(np.repeat(T_cam_world[:, None], len(parts), 1), CAMERA)
    rasterizer.release()
    return streams.rgb, streams.depth_m, streams.seg


def test_tsdf_static_view_matches_held_out_truth() -> None:
    scene = _scene()
    poses = _trajectory(np.linspace(-0.5, 0.5, 12))
    # A moving 'hand' in front of the scene; it must not end up in the fused model.
    hand = trimesh.creation.icosphere(subdivisions=3, radius=0.12)
    hand_parts = [scene, MeshPart("hand", hand.vertices, hand.faces, np.full((len(hand.vertices), 3), 250, np.uint8))]
    rgb, depth, seg = [], [], []
    for t, T in enumerate(poses):
        hand_world = T @ np.array([0.15 * np.sin(t), 0.05, 0.5, 1.0])
        world_parts = [hand_parts[0], MeshPart("hand", hand.vertices + hand_world[:3], hand.faces,
                                               hand_parts[1].vertex_rgb)]
        c, d, s = _render(world_parts, T[None])
        rgb.append(c[0]), depth.append(d[0]), seg.append(s[0])
    rgb, depth, seg = np.stack(rgb), np.stack(depth), np.stack(seg)
    assert (seg == 1).mean() > 0.05
    fused = fuse_tsdf(rgb, depth, poses, CAMERA, hand_mask=seg == 1,
                      config=TSDFConfig(voxel_m=0.01, truncation_m=0.04))
    held_out = _trajectory(np.array([0.13, -0.31]))
    true_rgb, true_depth, _ = _render([scene], held_out)
    static_rgb, scene_depth = render_scene(fused, held_out, CAMERA)
    for t in range(len(held_out)):
        psnr = peak_signal_noise_ratio(true_rgb[t], static_rgb[t])
        assert psnr >= 25.0, psnr
        assert np.median(np.abs(scene_depth[t] - true_depth[t])) < 0.01
        assert (static_rgb[t].min(-1) > 240).mean() < 1e-3  # the white 'hand' was not fused


def test_an_object_moved_during_the_clip_stays_where_it_was_first_seen() -> None:
    """Halfway through, the block moves 0.4 m to the side: the fused scene is the scene as first seen (the block
    at its start, the floor where it went), as the clean plate of a fixed camera is; fusing every pixel leaves a
    ghost where it went."""
    start, moved = (-0.25, 0.19, 0.1), (0.2, 0.19, 0.1)
    poses = _trajectory(np.linspace(-0.5, 0.5, 12))
    rgb, depth = [], []
    for t, T in enumerate(poses):
        c, d, _ = _render([_scene(start if t < 6 else moved)], T[None])
        rgb.append(c[0]), depth.append(d[0])
    rgb, depth = np.stack(rgb), np.stack(depth)
    held_out = _trajectory(np.array([0.05]))
    true_rgb, true_depth, _ = _render([_scene(start)], held_out)
    _, moved_depth, _ = _render([_scene(moved)], held_out)
    went = np.abs(moved_depth[0] - true_depth[0]) > 0.05  # where the moved block shows in the held-out view
    errors = {}
    for tolerance in (0.02, None):
        config = TSDFConfig(voxel_m=0.01, truncation_m=0.04, change_tolerance_m=tolerance)
        static_rgb, scene_depth = render_scene(fuse_tsdf(rgb, depth, poses, CAMERA, config=config), held_out, CAMERA)
        errors[tolerance] = float(np.median(np.abs(scene_depth[0] - true_depth[0])[went]))
        if tolerance is not None:
            assert peak_signal_noise_ratio(true_rgb[0], static_rgb[0]) >= 25.0
    assert errors[0.02] < 0.01 < errors[None], errors


def test_a_still_scene_seen_by_a_moving_camera_has_no_changes() -> None:
    """Depth edges (the block's outline, the wall's top) are no change: a point projected across an edge is
    compared with the nearest surface around its pixel."""
    poses = _trajectory(np.linspace(-0.5, 0.5, 12))
    _, depth, _ = _render([_scene()], poses)
    changed = scene_changes(depth, poses, CAMERA, tolerance_m=0.02, references=6)
    assert changed[depth > 0].mean() < 1e-3, changed[depth > 0].mean()


def test_tsdf_bad_input_raises() -> None:
    with pytest.raises(RenderError, match="T_world_cam"):
        fuse_tsdf(np.zeros((2, H, W, 3), np.uint8), np.ones((2, H, W), np.float32), np.eye(4)[None], CAMERA)
    with pytest.raises(RenderError, match="rgb must be"):
        fuse_tsdf(np.zeros((2, 10, 10, 3), np.uint8), np.ones((2, 10, 10), np.float32), np.tile(np.eye(4), (2, 1, 1)),
                  CAMERA)
    with pytest.raises(RenderError, match="nothing to fuse"):
        fuse_tsdf(np.zeros((1, H, W, 3), np.uint8), np.zeros((1, H, W), np.float32), np.eye(4)[None], CAMERA)
