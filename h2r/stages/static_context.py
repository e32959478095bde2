"""Static context (the paper's ``Π_S(S_0; C_1:F)``): the scene without the hand or robot, as RGB and depth, along
the camera path.

Of a hand clip (`build_static_context`), at the render size: a fixed camera gets a clean plate (``render.static``);
a moving camera (``T_world_cam`` that changes) gets TSDF fusion rendered along its path (``render.tsdf``). The hand
mask is the clip's own ``hand_mask`` when it has one, else a silhouette drawn from its keypoints (both hands'
for a two-hand clip). Clip frames are
read ``CHUNK_FRAMES`` at a time, so a fixed camera's context takes one chunk's memory, not the clip's.

Of a simulated clip (`StaticScene`): the robot-free scene in the clip's start state, rendered along the clip's
camera path. An episode stores its robot-free world as MJCF (``scene_xml``) and its object poses per frame, so a
clip that starts mid-episode sees the objects where they are at its first frame, not where the episode began.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip
from h2r.images import resize_frames
from h2r.sim.camera import SceneCameras
from h2r.sim.scene import SCENE_PREFIX, set_object_poses
from render import Camera
from render.hand_mask import hand_mask_from_keypoints
from render.mesh import MeshPart
from render.static import CleanPlate, PlateBuilder
from render.tsdf import fuse_tsdf, render_scene

MOVING_TOLERANCE_M = 1e-3
CHUNK_FRAMES = 16  # clip frames read (and rendered) at a time
# a fixed camera's static context in training clips: its first frame (robot included) or a robot-free render
STATIC_CONTEXTS = ("first_frame", "robot_free")


def clip_camera(clip: HandClip) -> Camera:
    """The clip's own camera (intrinsics at its image size)."""
    return Camera(clip.K, *clip.image_size)


def is_moving(T_world_cam: np.ndarray) -> bool:
    """Whether the camera poses (T, 4, 4) differ from the first by more than ~1 mm (or ~1 mrad)."""
    delta = np.linalg.inv(T_world_cam[0]) @ T_world_cam
    return bool(np.abs(delta[:, :3, :3] - np.eye(3)).max() > 1e-3 or np.abs(delta[:, :3, 3]).max() > MOVING_TOLERANCE_M)


def require_scene_images(clip: HandClip) -> None:
    """Refuse, before any work, a clip that `h2r convert` cannot render a scene for: no rgb frames (a
    keypoints-only clip), or a moving camera without depth."""
    if clip.rgb is None:
        raise H2RError("the clip has no rgb frames, which the static scene context is made from; use a clip with "
                       "rgb (and ideally depth), or `h2r retarget` for the joints alone")
    if clip.depth is None and is_moving(clip.T_world_cam):
        raise H2RError("a moving-camera clip needs depth for TSDF fusion of the static scene; "
                       "add depth (metres) to the clip")


def chunks(num_frames: int, chunk_frames: int = CHUNK_FRAMES) -> list[slice]:
    """Consecutive frame ranges of at most ``chunk_frames`` covering ``num_frames``."""
    return [slice(start, min(start + chunk_frames, num_frames)) for start in range(0, num_frames, chunk_frames)]


def clip_frames(clip: HandClip, size: tuple[int, int], frames: slice
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``rgb (n, H, W, 3)``, ``hand_mask (n, H, W)`` and ``depth_m (n, H, W)`` (or None) of ``frames`` at ``size``."""
    if clip.rgb is None:
        raise H2RError("the clip has no rgb frames, which the static scene context is made from; "
                       "use a clip with rgb (and ideally depth)")
    hand = clip.hand_mask[frames] if clip.hand_mask is not None else np.logical_or.reduce(
        [hand_mask_from_keypoints(keypoints[frames], clip_camera(clip)) for keypoints in clip.hands.values()])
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


class StaticScene:
    """The robot-free world of one episode, with one renderer for all its cameras."""

    def __init__(self, scene_xml: str, camera_names: Sequence[str], object_names: Sequence[str],
                 height: int, width: int):
        try:
            self.model = mujoco.MjModel.from_xml_string(scene_xml)
        except ValueError as exc:
            raise H2RError(f"the episode's scene_xml does not compile ({exc}); regenerate it with `h2r simdata`") \
                from None
        self.data = mujoco.MjData(self.model)
        self.camera_names = list(camera_names)
        self.qpos_adr = [int(self.model.joint(SCENE_PREFIX + name).qposadr[0]) for name in object_names]
        self.cameras = SceneCameras(self.model, [SCENE_PREFIX + c for c in camera_names], height, width)

    def set_objects(self, T_world_object: np.ndarray | None) -> None:
        """Put the objects at ``T_world_object (N, 4, 4)`` (None: their start poses in ``scene_xml``)."""
        self.data.qpos[:] = self.model.qpos0
        if T_world_object is not None:
            set_object_poses(self.data, self.qpos_adr, T_world_object)
        mujoco.mj_forward(self.model, self.data)

    def render(self, camera: str, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(rgb (F, H, W, 3) uint8, depth_m (F, H, W) float32)`` of ``camera`` at each pose of
        ``T_world_cam (F, 4, 4)``, objects as last set."""
        if camera not in self.camera_names:
            raise H2RError(f"unknown camera {camera!r}; the scene has {', '.join(self.camera_names)}")
        index = self.camera_names.index(camera)
        rgb = np.stack([self.cameras.rgb(self.data, index, T) for T in T_world_cam])
        depth_m = np.stack([self.cameras.depth_m(self.data, index, T) for T in T_world_cam])
        return rgb, depth_m

    def close(self) -> None:
        self.cameras.close()
