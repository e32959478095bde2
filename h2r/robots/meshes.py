"""Visual meshes of a robot: loading (with colours), primitives, and the on-disk cache.

The cache folder is ``$H2R_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/h2r`` or ``~/.cache/h2r``.
Files in it are named by a content hash and written atomically, so concurrent runs are safe.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import coal
import numpy as np
import pinocchio as pin

from h2r.errors import H2RError
from h2r.io import atomic_file, load_npz, save_npz
from h2r.lazy import lazy_import

trimesh = lazy_import("trimesh")  # 1-2 s to import; only needed when meshes are (re)built

DEFAULT_RGBA = (0.75, 0.75, 0.78, 1.0)

Value = TypeVar("Value")


def cache_dir(*parts: str) -> Path:
    """A folder under the h2r cache (created)."""
    base = os.environ.get("H2R_CACHE_DIR") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "h2r"
    folder = Path(base).joinpath(*parts)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise H2RError(f"cannot create the cache folder {folder} ({exc.strerror}); "
                       "set H2R_CACHE_DIR to a writable folder") from None
    return folder


def digest(*items: object) -> str:
    """A short stable hash of the reprs of ``items`` (for cache keys)."""
    return hashlib.sha256("\x1f".join(repr(i) for i in items).encode()).hexdigest()[:16]


def cached_npz(path: Path, build: Callable[[], Value], encode: Callable[[Value], dict[str, np.ndarray]],
               decode: Callable[[dict[str, np.ndarray]], Value],
               damaged: tuple[type[Exception], ...] = (H2RError, KeyError, ValueError)) -> Value:
    """``decode`` of the cached ``.npz`` at ``path``; else ``build()``, saved there with ``encode``.
    An entry that fails to decode with one of ``damaged`` is deleted and rebuilt."""
    if path.is_file():
        try:
            return decode(load_npz(path))
        except damaged:
            path.unlink(missing_ok=True)
    value = build()
    save_npz(path, encode(value))
    return value


def colored(mesh: trimesh.Trimesh, rgba: tuple[float, ...] | np.ndarray) -> trimesh.Trimesh:
    """``mesh`` with every face set to one colour (RGBA in [0, 1])."""
    mesh = mesh.copy()
    mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=np.round(np.asarray(rgba) * 255).astype(np.uint8))
    return mesh


@functools.lru_cache(maxsize=256)
def _load_file(path: str) -> trimesh.Trimesh:
    try:
        loaded = trimesh.load(path, force="scene")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise H2RError(f"{path}: cannot read mesh ({exc}); use an STL, OBJ, PLY or DAE file") from None
    parts = []
    for node in loaded.graph.nodes_geometry:
        transform, name = loaded.graph[node]
        geometry = loaded.geometry[name]
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            continue
        if geometry.visual.kind == "texture":  # one colour per part: the material's main colour
            geometry = colored(geometry, np.asarray(geometry.visual.material.main_color) / 255.0)
        else:
            geometry = geometry.copy()
        geometry.apply_transform(transform)
        parts.append(geometry)
    if not parts:
        raise H2RError(f"{path}: mesh file has no triangles")
    return trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]


def _has_colors(mesh: trimesh.Trimesh) -> bool:
    return mesh.visual.kind in ("vertex", "face")


def geometry_mesh(obj: pin.GeometryObject) -> trimesh.Trimesh:
    """A coloured triangle mesh, in the geometry's own frame, of one Pinocchio visual geometry."""
    shape = obj.geometry
    if isinstance(shape, coal.Box):
        mesh = trimesh.creation.box(extents=2 * np.asarray(shape.halfSide))
    elif isinstance(shape, coal.Cylinder):
        mesh = trimesh.creation.cylinder(radius=shape.radius, height=2 * shape.halfLength)
    elif isinstance(shape, coal.Capsule):
        mesh = trimesh.creation.capsule(height=2 * shape.halfLength, radius=shape.radius)
    elif isinstance(shape, coal.Sphere):
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=shape.radius)
    elif obj.meshPath:
        mesh = _load_file(obj.meshPath).copy()
        mesh.apply_scale(np.asarray(obj.meshScale))
    else:
        raise H2RError(f"visual geometry {obj.name!r}: unsupported shape {type(shape).__name__}")
    if obj.overrideMaterial or not _has_colors(mesh):
        rgba = obj.meshColor if obj.overrideMaterial else DEFAULT_RGBA
        mesh = colored(mesh, rgba)
    return mesh


def cached_mesh_file(mesh: trimesh.Trimesh) -> Path:
    """Write ``mesh`` (geometry only, binary STL) into the cache under its content hash; returns the path."""
    data = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(file_type="stl")
    name = hashlib.sha256(data).hexdigest()[:24]
    path = cache_dir("meshes", name[:2]) / f"{name}.stl"
    if not path.is_file():
        with atomic_file(path) as tmp:
            tmp.write_bytes(data)
    return path


def colour_pieces(mesh: trimesh.Trimesh) -> list[tuple[trimesh.Trimesh, np.ndarray]]:
    """``mesh`` split into one piece per face colour, each with that colour (RGBA in [0, 1]), for renderers that
    take one colour per mesh (MuJoCo)."""
    face_rgba = np.asarray(mesh.visual.face_colors, dtype=np.uint8)  # (F, 4)
    colours, piece_of_face = np.unique(face_rgba, axis=0, return_inverse=True)
    pieces = []
    for k, rgba in enumerate(colours):
        faces = np.flatnonzero(piece_of_face.reshape(-1) == k)
        piece = trimesh.Trimesh(mesh.vertices, mesh.faces[faces], process=False)
        piece.remove_unreferenced_vertices()
        pieces.append((piece, rgba / 255.0))
    return pieces
