"""Static context of a hand clip: the scene without the hand, as RGB and depth, at the render size.

A fixed camera gets a clean plate (``render.static``); a moving camera (``T_world_cam`` that changes)
gets TSDF fusion rendered along its path (``render.tsdf``). The hand mask is the clip's own
``hand_mask`` when it has one, else a silhouette drawn from its keypoints.
"""

from __future__ import annotations

import numpy as np

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip
from h2r.images import resize_frames
from render import Camera
from render.hand_mask import hand_mask_from_keypoints
from render.static import clean_plate
from render.tsdf import fuse_tsdf, render_scene

MOVING_TOLERANCE_M = 1e-3


def clip_camera(clip: HandClip) -> Camera:
    """The clip's own camera (intrinsics at its image size)."""
    return Camera(clip.K, *clip.image_size)


def is_moving(T_world_cam: np.ndarray) -> bool:
    """Whether the camera poses (T, 4, 4) differ from the first by more than ~1 mm (or ~1 mrad)."""
    delta = np.linalg.inv(T_world_cam[0]) @ T_world_cam
    return bool(np.abs(delta[:, :3, :3] - np.eye(3)).max() > 1e-3 or np.abs(delta[:, :3, 3]).max() > MOVING_TOLERANCE_M)


def static_context(clip: HandClip, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """``static_rgb (T or 1, H, W, 3)`` uint8 and ``scene_depth_m (T or 1, H, W)`` float32 at ``camera``'s size.

    A fixed camera returns one frame of each (the plate, to be repeated over the clip).
    """
    if clip.rgb is None:
        raise H2RError("the clip has no rgb frames, which the static scene context is made from; "
                       "use a clip with rgb (and ideally depth)")
    hand_mask = clip.hand_mask if clip.hand_mask is not None else hand_mask_from_keypoints(clip.keypoints,
                                                                                          clip_camera(clip))
    size = camera.size
    rgb = resize_frames(clip.rgb, *size)
    mask = resize_frames(hand_mask.astype(np.uint8), *size, mode="nearest").astype(bool)
    depth = None if clip.depth is None else resize_frames(clip.depth, *size, mode="nearest")
    if is_moving(clip.T_world_cam):
        if depth is None:
            raise H2RError("a moving-camera clip needs depth for TSDF fusion of the static scene; "
                           "add depth (metres) to the clip")
        scene = fuse_tsdf(rgb, depth, clip.T_world_cam, camera, hand_mask=mask)
        return render_scene(scene, clip.T_world_cam, camera)
    plate = clean_plate(rgb, mask, depth_m=depth)
    scene_depth = plate.depth_m if plate.depth_m is not None else np.zeros(size, np.float32)
    return plate.rgb[None], scene_depth[None]
