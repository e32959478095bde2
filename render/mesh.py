"""Coloured triangle meshes for rendering, built from trimesh objects and simplified for speed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from render.errors import RenderError

if TYPE_CHECKING:
    import trimesh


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


def outward_faces(part: MeshPart, max_open_edges: float = 0.05) -> np.ndarray | None:
    """The faces (M, 3), wound counter-clockwise seen from outside, if the part is a (nearly) closed,
    consistently oriented surface, else None. Only such parts are back-face culled; "nearly" allows
    the hairline seams between the sub-meshes of CAD exports (at most ``max_open_edges`` of the edges
    without a reversed twin once vertices are merged by position)."""
    if part.num_faces == 0:
        return None
    _, vertex_id = np.unique(np.round(part.vertices, 6), axis=0, return_inverse=True)
    faces = vertex_id.reshape(-1)[part.faces]
    edges = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    n = int(vertex_id.max()) + 1
    directed, reverse = edges[:, 0] * n + edges[:, 1], edges[:, 1] * n + edges[:, 0]
    sorted_directed = np.sort(directed)
    repeated = np.mean(sorted_directed[1:] == sorted_directed[:-1])  # same edge, same direction: flipped faces
    if repeated > 0.01 * max_open_edges or np.mean(~np.isin(directed, reverse)) > max_open_edges:
        return None
    v = part.vertices.astype(np.float64)[part.faces]
    signed_volume = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0
    return part.faces if signed_volume > 0 else part.faces[:, ::-1].copy()


def part_from_trimesh(mesh: trimesh.Trimesh, name: str, is_eef: bool = False,
                      T_frame_mesh: np.ndarray | None = None) -> MeshPart:
    """A ``MeshPart`` from a trimesh (vertex, face, texture or material colours), optionally re-posed.

    Face colours become vertex colours by splitting vertices only where colours meet, so faces keep
    their exact colour.
    """
    visual = mesh.visual
    if visual.kind == "face":
        corners = mesh.vertices[mesh.faces].reshape(-1, 3)
        corner_rgb = np.repeat(np.asarray(visual.face_colors)[:, :3], 3, axis=0)
        keys = np.hstack([np.round(corners, 7), corner_rgb])
        _, first, corner_vertex = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        vertices, rgb = corners[first], corner_rgb[first]
        faces = corner_vertex.reshape(-1, 3)
    else:
        vertices, faces = mesh.vertices, mesh.faces
        colours = visual.to_color().vertex_colors if visual.kind is not None else None
        rgb = (np.full((len(vertices), 3), 180, np.uint8) if colours is None or len(colours) != len(vertices)
               else np.asarray(colours)[:, :3])
    if T_frame_mesh is not None:
        T = np.asarray(T_frame_mesh, dtype=np.float64)
        vertices = vertices @ T[:3, :3].T + T[:3, 3]
    return MeshPart(name, vertices, faces, rgb, is_eef)


def decimate(part: MeshPart, max_faces: int) -> MeshPart:
    """Quadric-error decimation (Open3D) to at most ``max_faces`` triangles, keeping vertex colours."""
    if max_faces < 4:
        raise RenderError(f"max_faces must be at least 4, got {max_faces}")
    if part.num_faces <= max_faces:
        return part
    import open3d as o3d  # slow to import; only needed when meshes are (re)built

    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(part.vertices.astype(np.float64)),
                                     o3d.utility.Vector3iVector(part.faces.copy()))
    mesh.vertex_colors = o3d.utility.Vector3dVector(part.vertex_rgb / 255.0)
    mesh = mesh.merge_close_vertices(1e-6).simplify_quadric_decimation(target_number_of_triangles=max_faces)
    mesh.remove_unreferenced_vertices()
    rgb = np.clip(np.asarray(mesh.vertex_colors) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return MeshPart(part.name, np.asarray(mesh.vertices), np.asarray(mesh.triangles), rgb, part.is_eef)


def surface_deviation_m(original: MeshPart, simplified: MeshPart, quantile: float = 0.99) -> float:
    """The ``quantile`` of distances (metres) from the original vertices to the simplified surface."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(simplified.vertices), o3d.core.Tensor(simplified.faces.astype(np.uint32)))
    distance = scene.compute_distance(o3d.core.Tensor(original.vertices)).numpy()
    return float(np.quantile(distance, quantile))


def simplify(part: MeshPart, tolerance_m: float = 1e-3, min_faces: int = 64) -> MeshPart:
    """The coarsest decimation (face budgets growing by 1.5x from ``min_faces``) whose surface stays
    within ``tolerance_m`` of the original for 99% of its vertices; 1 mm is sub-pixel at 480x832 for a
    robot a metre or so away."""
    if tolerance_m <= 0:
        raise RenderError(f"simplification tolerance must be positive, got {tolerance_m:g} m")
    budget = min_faces
    while budget < 0.75 * part.num_faces:
        candidate = decimate(part, budget)
        if surface_deviation_m(part, candidate) <= tolerance_m:
            return candidate
        budget = int(budget * 1.5)
    return part
