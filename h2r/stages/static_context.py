"""Static context of a hand clip: the scene without the hand, as RGB and depth, at the render size.

A fixed camera gets a clean plate (``render.static``); a moving camera (``T_world_cam`` that changes)
gets TSDF fusion rendered along its path (``render.tsdf``). The hand mask is the clip's own
``hand_mask`` when it has one, else a silhouette drawn from its keypoints. Clip frames are read
``CHUNK_FRAMES`` at a time, so a fixed camera's context takes one chunk's memory, not the clip's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip
from h2r.images import resize_frames
from render import Camera
from render.hand_mask import hand_mask_from_keypoints
from render.mesh import MeshPart
from render.static import CleanPlate, PlateBuilder
from render.tsdf import fuse_tsdf, render_scene

MOVING_TOLERANCE_M = 1e-3
CHUNK_FRAMES = 16  # clip frames read (and rendered) at a time


def clip_camera(clip: HandClip) -> Camera:
    """The clip's own camera (intrinsics at its image size)."""
    return Camera(clip.K, *clip.image_size)


def is_moving(T_world_cam: np.ndarray) -> bool:
    """Whether the camera poses (T, 4, 4) differ from the first by more than ~1 mm (or ~1 mrad)."""
    delta = np.linalg.inv(T_world_cam[0]) @ T_world_cam
    return bool(np.abs(delta[:, :3, :3] - np.eye(3)).max() > 1e-3 or np.abs(delta[:, :3, 3]).max() > MOVING_TOLERANCE_M)


def chunks(num_frames: int, chunk_frames: int = CHUNK_FRAMES) -> list[slice]:
    """Consecutive frame ranges of at most ``chunk_frames`` covering ``num_frames``."""
    return [slice(start, min(start + chunk_frames, num_frames)) for start in range(0, num_frames, chunk_frames)]


def clip_frames(clip: HandClip, size: tuple[int, int], frames: slice
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``rgb (n, H, W, 3)``, ``hand_mask (n, H, W)`` and ``depth_m (n, H, W)`` (or None) of ``frames`` at ``size``."""
    if clip.rgb is None:
        raise H2RError("the clip has no rgb frames, which the static scene context is made from; "
                       "use a clip with rgb (and ideally depth)")
    hand = (clip.hand_mask[frames] if clip.hand_mask is not None
            else hand_mask_from_keypoints(clip.keypoints[frames], clip_camera(clip)))
    rgb = resize_frames(np.asarray(clip.rgb[frames]), *size)
    mask = resize_frames(np.asarray(hand).astype(np.uint8), *size, mode="nearest").astype(bool)
    depth = None if clip.depth is None else resize_frames(np.asarray(clip.depth[frames]), *size, mode="nearest")
    return rgb, mask, depth


@dataclass(frozen=True, eq=False)
class StaticContext:
    """The hand-free scene of one clip at ``camera``: a fixed camera's ``plate``, or a moving one's fused
    ``scene`` rendered at ``T_world_cam`` frame by frame (`frames`)."""

    camera: Camera
    plate: CleanPlate | None = None
    scene: MeshPart | None = None
    T_world_cam: np.ndarray | None = None  # (T, 4, 4), moving camera

    def frames(self, frames: slice) -> tuple[np.ndarray, np.ndarray]:
        """``static_rgb (n or 1, H, W, 3)`` uint8 and ``scene_depth_m (n or 1, H, W)`` float32 of ``frames``
        (a fixed camera: its one plate)."""
        if self.plate is None:
            return render_scene(self.scene, self.T_world_cam[frames], self.camera)
        depth = self.plate.depth_m if self.plate.depth_m is not None else np.zeros(self.camera.size, np.float32)
        return self.plate.rgb[None], depth[None]


def build_static_context(clip: HandClip, camera: Camera) -> StaticContext:
    """The clip's `StaticContext` at ``camera``'s size."""
    if is_moving(clip.T_world_cam):
        if clip.depth is None:
            raise H2RError("a moving-camera clip needs depth for TSDF fusion of the static scene; "
                           "add depth (metres) to the clip")
        rgb, mask, depth = clip_frames(clip, camera.size, slice(None))
        scene = fuse_tsdf(rgb, depth, clip.T_world_cam, camera, hand_mask=mask)
        return StaticContext(camera, scene=scene, T_world_cam=clip.T_world_cam)
    builder = PlateBuilder()
    for frames in chunks(clip.num_frames):
        builder.add(*clip_frames(clip, camera.size, frames))
    return StaticContext(camera, plate=builder.plate())


def static_context(clip: HandClip, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """``static_rgb (T or 1, H, W, 3)`` uint8 and ``scene_depth_m (T or 1, H, W)`` float32 at ``camera``'s size.

    A fixed camera returns one frame of each (the plate, to be repeated over the clip).
    """
    return build_static_context(clip, camera).frames(slice(0, clip.num_frames))
