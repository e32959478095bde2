"""Coloured triangle meshes for rendering, built from trimesh objects and simplified for speed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh

from render.errors import RenderError


@dataclass(frozen=True)
class MeshPart:
    """One rigid, coloured triangle mesh (a robot visual geometry), in its own frame.

    Attributes:
        name: A label (for example the link name).
        vertices: (N, 3) float32 metres, in the geometry frame.
        faces: (M, 3) int32 vertex indices.
        vertex_rgb: (N, 3) uint8 colour of each vertex.
        is_eef: Whether the part belongs to the end effector (it shows in end-effector depth).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    vertex_rgb: np.ndarray
    is_eef: bool = False

    def __post_init__(self) -> None:
        vertices = np.ascontiguousarray(self.vertices, dtype=np.float32)
        faces = np.ascontiguousarray(self.faces, dtype=np.int32)
        rgb = np.ascontiguousarray(self.vertex_rgb, dtype=np.uint8)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise RenderError(f"mesh {self.name!r}: vertices must be (N, 3), got {vertices.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise RenderError(f"mesh {self.name!r}: faces must be (M, 3) triangles, got {faces.shape}")
        if rgb.shape != vertices.shape:
            raise RenderError(f"mesh {self.name!r}: vertex_rgb must be (N, 3) like vertices, got {rgb.shape}")
        if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
            raise RenderError(f"mesh {self.name!r}: face indices out of range 0..{len(vertices) - 1}")
        if not np.all(np.isfinite(vertices)):
            raise RenderError(f"mesh {self.name!r}: vertices are not all finite")
        for key, value in (("vertices", vertices), ("faces", faces), ("vertex_rgb", rgb)):
            value.setflags(write=False)
            object.__setattr__(self, key, value)

    @property
    def num_faces(self) -> int:
        return len(self.faces)


def part_from_trimesh(mesh: trimesh.Trimesh, name: str, is_eef: bool = False,
                      T_frame_mesh: np.ndarray | None = None) -> MeshPart:
    """A ``MeshPart`` from a trimesh (vertex, face, texture or material colours), optionally re-posed.

    Face colours become vertex colours by splitting vertices, so faces keep their exact colour.
    """
    visual = mesh.visual
    if visual.kind == "face":
        vertices = mesh.vertices[mesh.faces].reshape(-1, 3)
        faces = np.arange(len(vertices)).reshape(-1, 3)
        rgb = np.repeat(np.asarray(visual.face_colors)[:, :3], 3, axis=0)
    else:
        vertices, faces = mesh.vertices, mesh.faces
        colours = visual.to_color().vertex_colors if visual.kind is not None else None
        rgb = (np.full((len(vertices), 3), 180, np.uint8) if colours is None or len(colours) != len(vertices)
               else np.asarray(colours)[:, :3])
    if T_frame_mesh is not None:
        T = np.asarray(T_frame_mesh, dtype=np.float64)
        vertices = vertices @ T[:3, :3].T + T[:3, 3]
    return MeshPart(name, vertices, faces, rgb, is_eef)


def simplify(part: MeshPart, max_faces: int) -> MeshPart:
    """Quadric-error decimation (Open3D) to at most ``max_faces`` triangles, keeping vertex colours."""
    if max_faces < 4:
        raise RenderError(f"max_faces must be at least 4, got {max_faces}")
    if part.num_faces <= max_faces:
        return part
    o3d_mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(part.vertices.astype(np.float64)),
                                         o3d.utility.Vector3iVector(part.faces.copy()))
    o3d_mesh.vertex_colors = o3d.utility.Vector3dVector(part.vertex_rgb / 255.0)
    o3d_mesh = o3d_mesh.merge_close_vertices(1e-6)
    small = o3d_mesh.simplify_quadric_decimation(target_number_of_triangles=max_faces)
    small.remove_unreferenced_vertices()
    rgb = np.clip(np.asarray(small.vertex_colors) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return MeshPart(part.name, np.asarray(small.vertices), np.asarray(small.triangles), rgb, part.is_eef)
