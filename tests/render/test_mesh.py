"""Mesh parts: colours from trimesh, error-bounded simplification, and which parts may be culled."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from render import Camera, MeshPart, Rasterizer, RenderError, decimate, part_from_trimesh, simplify
from render.mesh import outward_faces, surface_deviation_m


def _sphere(subdivisions: int = 5) -> MeshPart:
    return part_from_trimesh(trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.1), "sphere")


def test_face_colours_are_kept_and_shared_corners_merged() -> None:
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    colours = np.zeros((12, 4), np.uint8)
    colours[:, 3] = 255
    colours[:6, 0], colours[6:, 2] = 255, 255
    box.visual.face_colors = colours
    part = part_from_trimesh(box, "box")
    assert len(part.vertices) < 3 * len(part.faces)
    face_rgb = part.vertex_rgb[part.faces]  # (M, 3 corners, 3)
    assert np.all(face_rgb == face_rgb[:, :1]) and np.array_equal(face_rgb[:, 0], colours[:, :3])


def test_simplify_stays_within_tolerance_and_reduces_faces() -> None:
    sphere = _sphere()
    small = simplify(sphere, tolerance_m=1e-3)
    assert small.num_faces < sphere.num_faces / 4
    assert surface_deviation_m(sphere, small) <= 1e-3
    assert simplify(sphere, 1e-9).num_faces == sphere.num_faces  # nothing coarser is good enough
    assert decimate(sphere, 500).num_faces <= 500
    with pytest.raises(RenderError, match="positive"):
        simplify(sphere, 0.0)


def test_only_closed_surfaces_are_culled_and_winding_is_made_outward() -> None:
    sphere = _sphere(2)
    assert np.array_equal(outward_faces(sphere), sphere.faces)
    inward = MeshPart("in", sphere.vertices, sphere.faces[:, ::-1], sphere.vertex_rgb)
    assert np.array_equal(outward_faces(inward), sphere.faces)
    plane = MeshPart("plane", [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]],
                     np.zeros((4, 3), np.uint8))
    assert outward_faces(plane) is None


def test_culled_render_equals_unculled_render_for_closed_parts() -> None:
    camera = Camera(np.array([[150.0, 0, 79.5], [0, 150, 59.5], [0, 0, 1]]), 120, 160)
    parts = [_sphere(3), part_from_trimesh(trimesh.creation.box((0.1, 0.2, 0.05)), "box")]
    parts[1] = MeshPart("inward box", parts[1].vertices, parts[1].faces[:, ::-1], parts[1].vertex_rgb)
    poses = np.tile(np.eye(4), (1, 2, 1, 1))
    poses[0, 0, :3, 3], poses[0, 1, :3, 3] = [0.05, 0, 0.6], [-0.08, 0.02, 0.5]
    culled, plain = Rasterizer(parts, 120, 160), Rasterizer(parts, 120, 160, cull_closed=False)
    a, b = culled.render(poses, camera), plain.render(poses, camera)
    culled.release(), plain.release()
    assert a.mask.mean() > 0.1
    assert np.array_equal(a.seg, b.seg) and np.array_equal(a.depth_m, b.depth_m)


def test_bad_meshes_raise() -> None:
    with pytest.raises(RenderError, match="face indices"):
        MeshPart("x", np.zeros((3, 3)), [[0, 1, 3]], np.zeros((3, 3), np.uint8))
    with pytest.raises(RenderError, match="vertex_rgb"):
        MeshPart("x", np.zeros((3, 3)), [[0, 1, 2]], np.zeros((2, 3), np.uint8))
