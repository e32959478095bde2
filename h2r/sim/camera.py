"""Simulated cameras: OpenCV poses and intrinsics, and their MuJoCo counterparts.

A MuJoCo camera looks along its -z axis with y up; OpenCV looks along +z with y down, so
``R_world_cv = R_world_mj @ diag(1, -1, -1)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from render.camera import look_at

CV_FROM_MJ = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraPath:
    """A camera orbiting ``target_m`` (world), from ``azimuth_start`` to ``azimuth_end`` over the episode.

    Angles are radians; azimuth 0 looks from +x toward the robot; a fixed camera has start == end.
    """

    name: str
    target_m: tuple[float, float, float]
    distance_m: float
    elevation: float
    azimuth_start: float
    azimuth_end: float
    fovy: float

    @property
    def moving(self) -> bool:
        return self.azimuth_start != self.azimuth_end

    def poses(self, n_frames: int) -> np.ndarray:
        """Per-frame ``T_world_cam`` (n_frames, 4, 4), OpenCV convention, smooth (cosine) azimuth sweep."""
        s = 0.5 - 0.5 * np.cos(np.linspace(0.0, math.pi, n_frames))
        azimuths = self.azimuth_start + (self.azimuth_end - self.azimuth_start) * s
        target = np.asarray(self.target_m)
        out = np.empty((n_frames, 4, 4))
        for i, az in enumerate(azimuths):
            direction = np.array([math.cos(az) * math.cos(self.elevation),
                                  math.sin(az) * math.cos(self.elevation), math.sin(self.elevation)])
            out[i] = look_at(target + self.distance_m * direction, target, np.array([0.0, 0.0, 1.0]))
        return out


def intrinsics(fovy: float, height: int, width: int) -> np.ndarray:
    """``K`` (3, 3) of a MuJoCo camera with vertical field of view ``fovy`` (rad), square pixels.

    Pixel centres are at integer coordinates (OpenCV), so the principal point is ((W-1)/2, (H-1)/2).
    """
    f = 0.5 * height / math.tan(0.5 * fovy)
    return np.array([[f, 0.0, 0.5 * (width - 1)], [0.0, f, 0.5 * (height - 1)], [0.0, 0.0, 1.0]])


def mujoco_pos_quat(T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo camera ``pos`` and ``quat`` (w, x, y, z) of an OpenCV ``T_world_cam``."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (T_world_cam[:3, :3] @ CV_FROM_MJ).reshape(-1))
    return T_world_cam[:3, 3].copy(), quat


def opencv_pose(data: mujoco.MjData, camera_id: int) -> np.ndarray:
    """OpenCV ``T_world_cam`` (4, 4) of a MuJoCo camera in its current state."""
    T = np.eye(4)
    T[:3, :3] = data.cam_xmat[camera_id].reshape(3, 3) @ CV_FROM_MJ
    T[:3, 3] = data.cam_xpos[camera_id]
    return T


class SceneCameras:
    """Renders the named cameras of one compiled MuJoCo world, each placed at a given OpenCV pose."""

    def __init__(self, model: mujoco.MjModel, camera_names: list[str], height: int, width: int):
        self.model = model
        self.renderer = mujoco.Renderer(model, height, width)
        self.ids = [model.camera(name).id for name in camera_names]
        self.far_m = 0.5 * model.vis.map.zfar * model.stat.extent

    def _place(self, data: mujoco.MjData, index: int, T_world_cam: np.ndarray) -> None:
        pos, quat = mujoco_pos_quat(T_world_cam)
        self.model.cam_pos[self.ids[index]], self.model.cam_quat[self.ids[index]] = pos, quat
        mujoco.mj_camlight(self.model, data)
        self.renderer.update_scene(data, camera=self.ids[index])

    def rgb(self, data: mujoco.MjData, index: int, T_world_cam: np.ndarray) -> np.ndarray:
        """Colour image (H, W, 3) uint8."""
        self._place(data, index, T_world_cam)
        return self.renderer.render().copy()

    def geom_labels(self, data: mujoco.MjData, index: int, T_world_cam: np.ndarray) -> np.ndarray:
        """(H, W) int32: the geom each pixel shows, -1 where none (one render gives every mask)."""
        self.renderer.enable_segmentation_rendering()
        self._place(data, index, T_world_cam)
        seg = self.renderer.render()
        self.renderer.disable_segmentation_rendering()
        return np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1).astype(np.int32)

    def segmentation(self, data: mujoco.MjData, index: int, T_world_cam: np.ndarray,
                     geom_ids: np.ndarray) -> np.ndarray:
        """Mask (H, W) of the pixels showing one of ``geom_ids``."""
        return np.isin(self.geom_labels(data, index, T_world_cam), geom_ids)

    def depth_m(self, data: mujoco.MjData, index: int, T_world_cam: np.ndarray) -> np.ndarray:
        """Depth (H, W) float32 metres along the optical axis, 0 where nothing is hit."""
        self.renderer.enable_depth_rendering()
        self._place(data, index, T_world_cam)
        depth = self.renderer.render().astype(np.float32)
        self.renderer.disable_depth_rendering()
        depth[depth > self.far_m] = 0.0
        return depth

    def close(self) -> None:
        self.renderer.close()
