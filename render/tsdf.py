"""Static context for a moving camera: TSDF fusion of hand-masked RGB-D frames, rendered along the path.

The hand (and anything else masked) is left out of the fusion, so the fused scene model is the static
scene; other frames fill in what the hand hides in one view. The fused surface is rendered unlit from
every camera pose of the clip; pixels the model never saw are filled by the inpainter.

The static scene is the scene as first seen (as the fixed camera's clean plate is, `render.static`): where a
frame disagrees with an earlier one about what is free space, the scene changed there (the hand moved an object),
and the later frame's pixels are left out. A pixel of frame t is a change when its point lay in front of what an
earlier frame saw along the same line of sight (an object moved in), or when an earlier frame's surface point
lies in front of what frame t sees there (an object moved away; a static surface in front would be seen by t).
Each comparison is with the nearest surface seen around the pixel (3x3), so that a point projected across a depth
edge is no change.
Static surfaces that only a later view reveals still fuse: occlusion alone is no disagreement.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from render.camera import Camera
from render.errors import RenderError
from render.mesh import MeshPart
from render.rasterizer import Rasterizer
from render.static import Inpainter, OpenCVInpainter, dilate

DEFAULT_INPAINTER = OpenCVInpainter()


@dataclass(frozen=True)
class TSDFConfig:
    """Fusion settings (metres)."""

    voxel_m: float = 0.005
    truncation_m: float = 0.02
    max_depth_m: float = 3.0
    mask_dilate_px: int = 4
    min_weight: float = 1.0
    """Voxels seen by fewer frames than this are dropped from the surface."""
    block_count: int = 20_000
    """Initial capacity of the sparse voxel-block hash map (8^3 voxels per block); it grows as needed."""
    change_tolerance_m: float | None = 0.02
    """Depth disagreement with an earlier frame that marks a pixel as a scene change (module docstring); None
    fuses every unmasked pixel."""
    change_references: int = 6
    """Earlier frames each frame is checked against (spread over the frames before it, the first included)."""
    change_width_px: int = 240
    """Wider frames are checked for changes at a stride that brings them to about this width."""

    def __post_init__(self) -> None:
        if not 0 < self.voxel_m < self.truncation_m:
            raise RenderError(f"TSDF needs 0 < voxel < truncation, got {self.voxel_m:g} m, {self.truncation_m:g} m")


def _check_frames(rgb: np.ndarray, depth_m: np.ndarray, T_world_cam: np.ndarray, camera: Camera) -> None:
    T, H, W = len(rgb), camera.height, camera.width
    if rgb.shape != (T, H, W, 3) or rgb.dtype != np.uint8:
        raise RenderError(f"rgb must be (T, {H}, {W}, 3) uint8 for a {H}x{W} camera, got {rgb.shape} {rgb.dtype}")
    if depth_m.shape != (T, H, W):
        raise RenderError(f"depth must be (T, H, W) = {(T, H, W)}, got {depth_m.shape}")
    if T_world_cam.shape != (T, 4, 4) or not np.all(np.isfinite(T_world_cam)):
        raise RenderError(f"T_world_cam must be (T, 4, 4) = {(T, 4, 4)} finite poses, got {T_world_cam.shape}")


def _points_world(depth_m: np.ndarray, T_world_cam: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """``(N, 3)`` world points of the pixels with depth > 0 and their ``(N,)`` flat pixel indices."""
    index = np.flatnonzero(depth_m > 0)
    v, u = np.divmod(index, camera.width)
    p_cam = camera.backproject(u, v, depth_m.reshape(-1)[index])
    return p_cam @ T_world_cam[:3, :3].T + T_world_cam[:3, 3], index


def _nearest(depth_m: np.ndarray) -> np.ndarray:
    """``(H, W)`` the nearest known depth in each pixel's 3x3 neighbourhood (inf where none is known)."""
    known = np.where(depth_m > 0, depth_m, np.inf).astype(np.float32)
    return cv2.erode(known, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)


def _seen_from(points_world: np.ndarray, T_world_cam: np.ndarray, depth_m: np.ndarray, nearest_m: np.ndarray,
               camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For world points: ``(N,)`` whether they project into a pixel of the view with depth, that pixel's flat
    index, and the points' depth minus the nearest depth the view saw around that pixel (`_nearest`; negative:
    the point is in front of everything seen there, so a projection rounded across a depth edge is no change)."""
    T_cam_world = np.linalg.inv(T_world_cam)
    p = points_world @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    z = p[:, 2]
    K, H, W = camera.K, camera.height, camera.width
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.rint(K[0, 0] * p[:, 0] / z + K[0, 2])
        v = np.rint(K[1, 1] * p[:, 1] / z + K[1, 2])
    inside = (z > 0) & (u >= 0) & (u < W) & (v >= 0) & (v < H)
    pixel = np.where(inside, v * W + u, 0).astype(np.int64)
    ok = inside & (depth_m.reshape(-1)[pixel] > 0)
    return ok, pixel, z - nearest_m.reshape(-1)[pixel]


def scene_changes(depth_m: np.ndarray, T_world_cam: np.ndarray, camera: Camera, tolerance_m: float,
                  references: int) -> np.ndarray:
    """``(T, H, W)`` bool: the pixels of each frame that disagree with an earlier frame about free space (module
    docstring); ``depth_m (T, H, W)`` is 0 where unknown or masked."""
    T, H, W = depth_m.shape
    changed = np.zeros((T, H * W), dtype=bool)
    points = [_points_world(d, pose, camera) for d, pose in zip(depth_m, T_world_cam)]
    nearest = [_nearest(d) for d in depth_m]
    for t in range(1, T):
        for s in np.unique(np.linspace(0, t - 1, min(references, t)).round().astype(int)):
            ok, _, ahead = _seen_from(points[t][0], T_world_cam[s], depth_m[s], nearest[s], camera)
            changed[t, points[t][1][ok & (ahead < -tolerance_m)]] = True  # t's point was free space at s
            ok, pixel, ahead = _seen_from(points[s][0], T_world_cam[t], depth_m[t], nearest[t], camera)
            changed[t, pixel[ok & (ahead < -tolerance_m)]] = True  # s's surface is free space at t
    return changed.reshape(T, H, W)


def fuse_tsdf(rgb: np.ndarray, depth_m: np.ndarray, T_world_cam: np.ndarray, camera: Camera,
              hand_mask: np.ndarray | None = None, config: TSDFConfig = TSDFConfig()) -> MeshPart:
    """Fuse RGB-D frames ``(T,H,W,3)``/``(T,H,W)`` seen from ``T_world_cam (T,4,4)`` into a coloured mesh.

    The mesh is in the world frame; ``hand_mask (T,H,W)`` pixels and scene changes (`scene_changes`) are excluded
    from the fusion.
    """
    rgb, depth_m, T_world_cam = np.asarray(rgb), np.asarray(depth_m, np.float32), np.asarray(T_world_cam, float)
    _check_frames(rgb, depth_m, T_world_cam, camera)
    depth = np.nan_to_num(depth_m, nan=0.0)
    if hand_mask is not None:
        if np.shape(hand_mask) != depth.shape:
            raise RenderError(f"hand_mask must be (T, H, W) = {depth.shape}, got {np.shape(hand_mask)}")
        depth = np.where(dilate(np.asarray(hand_mask, bool), config.mask_dilate_px), 0.0, depth).astype(np.float32)
    if config.change_tolerance_m is not None:
        k = max(1, round(camera.width / config.change_width_px))  # checked on every k-th pixel, then spread back
        coarse = Camera(np.diag([1 / k, 1 / k, 1.0]) @ camera.K, -(-camera.height // k), -(-camera.width // k))
        changed = scene_changes(depth[:, ::k, ::k], T_world_cam, coarse, config.change_tolerance_m,
                                config.change_references)
        changed = changed.repeat(k, axis=1).repeat(k, axis=2)[:, :camera.height, :camera.width]
        depth = np.where(dilate(changed, config.mask_dilate_px + k // 2), 0.0, depth).astype(np.float32)
    import open3d as o3d  # slow to import; only moving-camera clips need it

    f32 = o3d.core.float32
    grid = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight", "color"), attr_dtypes=(f32, f32, f32), attr_channels=((1), (1), (3)),
        voxel_size=config.voxel_m, block_resolution=8, block_count=config.block_count)
    intrinsic = o3d.core.Tensor(camera.K, o3d.core.float64)
    trunc = config.truncation_m / config.voxel_m
    fused_any = False
    for colour, d, T in zip(rgb, depth, T_world_cam):
        if not np.any((d > 0) & (d < config.max_depth_m)):
            continue  # nothing to fuse (Open3D refuses frames that touch no voxel block)
        extrinsic = o3d.core.Tensor(np.linalg.inv(T), o3d.core.float64)  # T_cam_world
        depth_image = o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(d)))
        colour_image = o3d.t.geometry.Image(o3d.core.Tensor(colour.astype(np.float32) / 255.0))
        blocks = grid.compute_unique_block_coordinates(depth_image, intrinsic, extrinsic, 1.0, config.max_depth_m,
                                                       trunc_voxel_multiplier=trunc)
        grid.integrate(blocks, depth_image, colour_image, intrinsic, extrinsic, 1.0, config.max_depth_m,
                       trunc_voxel_multiplier=trunc)
        fused_any = True
    if not fused_any:
        raise RenderError(f"no valid depth in (0, {config.max_depth_m:g}) m in any frame: nothing to fuse; "
                          "check depth units (metres) and the masks")
    mesh = grid.extract_triangle_mesh(weight_threshold=config.min_weight).to_legacy()
    if len(mesh.triangles) == 0:
        raise RenderError("TSDF fusion produced no surface: check depth units (metres), the poses and the masks")
    rgb_out = np.clip(np.asarray(mesh.vertex_colors) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return MeshPart("tsdf_scene", np.asarray(mesh.vertices), np.asarray(mesh.triangles), rgb_out)


def render_scene(scene: MeshPart, T_world_cam: np.ndarray, camera: Camera,
                 inpainter: Inpainter | None = DEFAULT_INPAINTER) -> tuple[np.ndarray, np.ndarray]:
    """Unlit ``static_rgb (T,H,W,3)`` and ``scene_depth_m (T,H,W)`` of a world-frame scene mesh per pose.

    With an ``inpainter``, pixels the scene does not cover are filled (colour and depth alike).
    """
    T_world_cam = np.asarray(T_world_cam, dtype=np.float64)
    if T_world_cam.ndim != 3 or T_world_cam.shape[1:] != (4, 4):
        raise RenderError(f"T_world_cam must be (T, 4, 4), got {T_world_cam.shape}")
    rasterizer = Rasterizer([scene], camera.height, camera.width, ambient=1.0, cull_closed=False)
    try:
        streams = rasterizer.render(np.linalg.inv(T_world_cam)[:, None], camera)
    finally:
        rasterizer.release()
    rgb, depth = streams.rgb, streams.depth_m
    if inpainter is not None:
        for t in range(len(rgb)):
            holes = ~streams.mask[t]
            if holes.any() and not holes.all():
                rgb[t] = inpainter(rgb[t], holes)
                depth[t] = inpainter(depth[t], holes)
    return rgb, depth
