"""A look at a retargeting fit: human keypoints and the robot's wrist frame and fingertips, projected.

Green dots and bones are the human keypoints; red dots the robot fingertips; the wrist frame is drawn
as x red, y green, z blue (5 cm). Drawn over the clip's RGB when it has one, else over grey.
PNG: up to six frames side by side; MP4: every frame.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import imageio.v2 as imageio
import numpy as np

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip
from h2r.formats.trajectory import Trajectory
from h2r.formats.video import write_mp4
from h2r.io import atomic_file
from h2r.robots import Robot
from h2r.stages.robot_rendering import camera_poses_of_base

BONES = [(0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (0, 9), (9, 10), (10, 11), (11, 12),
         (0, 13), (13, 14), (14, 15), (15, 16), (0, 17), (17, 18), (18, 19), (19, 20), (5, 9), (9, 13), (13, 17)]
AXIS_M = 0.05
PNG_FRAMES = 6


def _project(K: np.ndarray, points_cam: np.ndarray) -> np.ndarray:
    """Pixel coordinates (N, 2) of camera-frame points (N, 3); NaN behind the camera."""
    z = np.where(points_cam[:, 2] > 1e-6, points_cam[:, 2], np.nan)
    return (points_cam[:, :2] / z[:, None]) @ K[:2, :2].T + K[:2, 2]


def _line(image: np.ndarray, a: np.ndarray, b: np.ndarray, color: tuple[int, int, int]) -> None:
    if np.isfinite(a).all() and np.isfinite(b).all():
        cv2.line(image, tuple(int(v) for v in a), tuple(int(v) for v in b), color, 2, cv2.LINE_AA)


def _dot(image: np.ndarray, a: np.ndarray, color: tuple[int, int, int]) -> None:
    if np.isfinite(a).all():
        cv2.circle(image, tuple(int(v) for v in a), 4, color, -1, cv2.LINE_AA)


def draw_frame(clip: HandClip, trajectory: Trajectory, robot: Robot, t: int, T_cam_base: np.ndarray) -> np.ndarray:
    """One RGB image (H, W, 3) uint8 of frame ``t``; ``T_cam_base`` is the base in this frame's camera."""
    H, W = clip.image_size
    image = clip.rgb[t].copy() if clip.rgb is not None else np.full((H, W, 3), 96, np.uint8)
    human = _project(clip.K, clip.keypoints[t])
    for i, j in BONES:
        _line(image, human[i], human[j], (40, 200, 40))
    for point in human:
        _dot(image, point, (40, 200, 40))
    T_cam_wrist = T_cam_base @ robot.frame_pose(trajectory.q[t], robot.ee_frame)
    axes = T_cam_wrist[:3, 3] + AXIS_M * T_cam_wrist[:3, :3].T
    wrist_px, axes_px = _project(clip.K, T_cam_wrist[None, :3, 3])[0], _project(clip.K, axes)
    for axis_px, color in zip(axes_px, ((255, 0, 0), (0, 255, 0), (0, 0, 255))):
        _line(image, wrist_px, axis_px, color)
    tips = np.array([(T_cam_base @ robot.frame_pose(trajectory.q[t], f))[:3, 3]
                     for f in robot.fingertip_frames])
    for point in _project(clip.K, tips):
        _dot(image, point, (230, 30, 30))
    return image


def write_preview(path: str | os.PathLike, clip: HandClip, trajectory: Trajectory, robot: Robot) -> None:
    """Write a ``.png`` (a strip of frames) or ``.mp4`` (every frame) preview of the fit."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".png", ".mp4"):
        raise H2RError(f"{path}: preview must be a .png or .mp4 file")
    T = len(trajectory.q)
    T_cam_base = camera_poses_of_base(trajectory.T_cam_base, T, clip.T_world_cam)  # (T, 4, 4)
    if suffix == ".png":
        frames = np.unique(np.linspace(0, T - 1, min(PNG_FRAMES, T)).round().astype(int))
        strip = np.concatenate([draw_frame(clip, trajectory, robot, t, T_cam_base[t]) for t in frames], axis=1)
        with atomic_file(path) as tmp:
            imageio.imwrite(tmp, strip, format="png")
        return
    write_mp4(path, (draw_frame(clip, trajectory, robot, t, T_cam_base[t]) for t in range(T)), clip.fps)
