"""A look at a retargeting fit: the human hand, the robot's fingertips and their targets, the robot's wrist frame.

PNG: a grid of up to six frames, each zoomed on the hand, with each frame's errors and a legend; MP4: every frame
whole. The errors are the retargeting report's (`retarget.report`): the robot wrist to the human wrist, and the
robot fingertips to their targets (the human fingertips, scaled about the wrist by the hand scale), in millimetres.
A two-arm fit draws both arms, each on its own side's hand (captions: right arm, then left).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import imageio.v2 as imageio
import numpy as np

from h2r.errors import H2RError
from h2r.formats.bimanual_trajectory import AnyTrajectory, BimanualTrajectory
from h2r.formats.hand_clip import HandClip
from h2r.formats.trajectory import Trajectory
from h2r.formats.video import write_mp4
from h2r.io import atomic_file
from h2r.robots import Robot
from h2r.robots.bimanual import BimanualRobot
from h2r.stages.retargeting import default_config, keypoints_in_first_camera, retargeter_for
from h2r.stages.robot_rendering import camera_poses_of_base
from retarget.targets import hand_targets

BONES = [(0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (0, 9), (9, 10), (10, 11), (11, 12),
         (0, 13), (13, 14), (14, 15), (15, 16), (0, 17), (17, 18), (18, 19), (19, 20), (5, 9), (9, 13), (13, 17)]
AXIS_M = 0.03
GRID = (2, 3)  # rows, columns of the PNG
TILE_PX = 400
LEGEND_PX = 44
HEADER_PX = 30
MARGIN = 0.2  # of the hand's box, on each side of a tile
MIN_CROP_PX = 48  # the most a tile zooms: this many image pixels across
GREY = (96, 96, 96)
HUMAN = (40, 230, 40)
TIP = (255, 40, 255)
AXES = ((255, 50, 50), (20, 140, 20), (60, 120, 255))  # robot wrist x, y, z (y darker than HUMAN)
FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True)
class FrameFit:
    """One frame of a fit in that frame's camera (metres), and its errors (mm; NaN where the hand is not seen)."""

    human_cam: np.ndarray  # (21, 3)
    T_cam_wrist: np.ndarray  # (4, 4) the robot's palm frame
    tips_cam: np.ndarray  # (F, 3) robot fingertips
    targets_cam: np.ndarray  # (F, 3) their targets
    wrist_err_mm: float
    tip_err_mm: float  # mean over the fingertips


def fit_frames(clip: HandClip, trajectory: Trajectory, robot: Robot, hand_scale: float | None = None,
               report: dict | None = None) -> tuple[list[FrameFit], float]:
    """Every frame's `FrameFit`, and the hand scale. ``hand_scale``: the one the fit was given (``--hand-scale``);
    None: fitted to the clip, as the retargeter fits it. ``report``: the fit's own (one arm's), when at hand: its
    hand scale is taken from it, not found again."""
    config = None if hand_scale is None else default_config(robot, hand_scale=hand_scale)
    retargeter = retargeter_for(robot, config)  # the fit's own, cached
    hand = retargeter.observe(keypoints_in_first_camera(clip), clip.fps, clip.side)
    scale = hand.scale.value if report is None else report["hand_scale"]["value"]
    targets = hand_targets(hand.keypoints, hand.T_cam_palm, hand.valid, trajectory.T_cam_base, retargeter.spec,
                           retargeter.config, scale, hand.mirror_fingers)
    F = len(robot.fingertip_frames)
    targets_base = targets.wrist_base[:, None] + np.einsum("tij,tfj->tfi", targets.R_base_palm,
                                                           targets.vectors_palm[:, :F])  # (T, F, 3)
    targets_base[~targets.valid] = np.nan  # no hand, no target
    T_cam_base = camera_poses_of_base(trajectory.T_cam_base, len(trajectory.q), clip.T_world_cam)  # (T, 4, 4)
    fits = []
    for t, q in enumerate(trajectory.q):
        T_base_wrist = robot.frame_pose(q, robot.ee_frame)
        tips_base = np.array([robot.frame_pose(q, f)[:3, 3] for f in robot.fingertip_frames])
        seen = bool(targets.valid[t])
        fits.append(FrameFit(
            human_cam=clip.keypoints[t], T_cam_wrist=T_cam_base[t] @ T_base_wrist,
            tips_cam=_transform(T_cam_base[t], tips_base), targets_cam=_transform(T_cam_base[t], targets_base[t]),
            wrist_err_mm=1e3 * float(np.linalg.norm(T_base_wrist[:3, 3] - targets.wrist_base[t])) if seen else math.nan,
            tip_err_mm=1e3 * float(np.linalg.norm(tips_base - targets_base[t], axis=1).mean()) if seen else math.nan))
    return fits, scale


def arm_fits(clip: HandClip, trajectory: AnyTrajectory, robot: Robot | BimanualRobot, hand_scale: float | None = None,
             report: dict | None = None) -> list[tuple[list[FrameFit], float]]:
    """`fit_frames` of each arm (one, or right then left, each on its side's hand of the clip); ``report`` is the
    fit's, for two arms the pair's (each arm's figures under ``right`` and ``left``)."""
    if not isinstance(trajectory, BimanualTrajectory):
        return [fit_frames(clip, trajectory, robot, hand_scale, report)]
    return [fit_frames(clip.one_hand(side), arm, robot.arms[side], hand_scale,
                       None if report is None else {**report[side], "grasp": report["grasp"]})
            for side, arm in trajectory.arms.items()]


def _transform(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def _project(K: np.ndarray, points_cam: np.ndarray) -> np.ndarray:
    """Pixel coordinates (N, 2) of camera-frame points (N, 3); NaN behind the camera."""
    z = np.where(points_cam[:, 2] > 1e-6, points_cam[:, 2], np.nan)
    return (points_cam[:, :2] / z[:, None]) @ K[:2, :2].T + K[:2, 2]


def _pt(a: np.ndarray) -> tuple[int, int]:
    return round(float(a[0])), round(float(a[1]))


def _finite(*points: np.ndarray) -> bool:
    return all(np.isfinite(p).all() and np.abs(p).max() < 1e5 for p in points)


def _line(image: np.ndarray, a: np.ndarray, b: np.ndarray, color: tuple[int, int, int], width: int = 2) -> None:
    if _finite(a, b):
        cv2.line(image, _pt(a), _pt(b), color, width, cv2.LINE_AA)


def _dot(image: np.ndarray, a: np.ndarray, color: tuple[int, int, int], radius: int) -> None:
    """A filled dot with a dark rim, visible on any background."""
    if _finite(a):
        cv2.circle(image, _pt(a), radius + 1, (20, 20, 20), -1, cv2.LINE_AA)
        cv2.circle(image, _pt(a), radius, color, -1, cv2.LINE_AA)


def _ring(image: np.ndarray, a: np.ndarray, color: tuple[int, int, int], radius: int) -> None:
    if _finite(a):
        cv2.circle(image, _pt(a), radius, color, 2, cv2.LINE_AA)


def _draw_fit(image: np.ndarray, fit: FrameFit, to_px) -> None:
    """Draw one frame's fit onto ``image``; ``to_px`` maps camera points (N, 3) to its pixels (N, 2)."""
    human = to_px(fit.human_cam)
    for i, j in BONES:
        _line(image, human[i], human[j], HUMAN)
    for point in human:
        _dot(image, point, HUMAN, 3)
    for tip, target in zip(to_px(fit.tips_cam), to_px(fit.targets_cam)):
        _line(image, tip, target, TIP, 1)
        _ring(image, target, TIP, 7)
        _dot(image, tip, TIP, 4)
    wrist, *axes = to_px(np.vstack([fit.T_cam_wrist[:3, 3], fit.T_cam_wrist[:3, 3] + AXIS_M * fit.T_cam_wrist[:3, :3].T]))
    for axis, color in zip(axes, AXES):
        _line(image, wrist, axis, color, 3)
    _dot(image, wrist, (255, 255, 255), 5)


def _header(image: np.ndarray, text: str) -> None:
    band = image[:HEADER_PX]
    band[:] = (0.35 * band).astype(np.uint8)
    cv2.putText(image, text, (8, HEADER_PX - 9), FONT, 0.6, (255, 255, 255), 1, cv2.LINE_AA)


def _caption(t: int, fits: Sequence[FrameFit]) -> str:
    """One arm: ``frame t: wrist W mm, tips F mm``; two: ``frame t wrist/tips: R W/F, L W/F mm``."""
    if len(fits) == 1:
        fit = fits[0]
        return f"frame {t}: no hand" if math.isnan(fit.tip_err_mm) else \
            f"frame {t}: wrist {fit.wrist_err_mm:.0f} mm, tips {fit.tip_err_mm:.0f} mm"
    arms = ", ".join(f"{side} -" if math.isnan(fit.tip_err_mm) else
                     f"{side} {fit.wrist_err_mm:.0f}/{fit.tip_err_mm:.0f}" for side, fit in zip("RL", fits))
    return f"frame {t} wrist/tips: {arms} mm"


def hand_box(points_px: np.ndarray, image_size: tuple[int, int]) -> tuple[float, float, float]:
    """``(x0, y0, side)``: the square of image pixels a tile shows, around the finite points (N, 2) with a margin;
    the whole image when none is finite."""
    H, W = image_size
    points = points_px[np.isfinite(points_px).all(axis=1)]
    if not len(points):
        side = float(max(H, W))
        return (W - side) / 2, (H - side) / 2, side
    lo, hi = points.min(axis=0), points.max(axis=0)
    side = float(np.clip((hi - lo).max() * (1 + 2 * MARGIN), MIN_CROP_PX, max(H, W)))
    centre = (lo + hi) / 2
    return centre[0] - side / 2, centre[1] - side / 2, side


def draw_tile(image: np.ndarray, K: np.ndarray, fits: Sequence[FrameFit], caption: str) -> np.ndarray:
    """A ``TILE_PX`` square (TILE_PX, TILE_PX, 3) uint8 of ``image`` zoomed on the hands, each arm's fit drawn,
    captioned."""
    points = _project(K, np.vstack([p for fit in fits
                                    for p in (fit.human_cam, fit.tips_cam, fit.T_cam_wrist[None, :3, 3])]))
    x0, y0, side = hand_box(points, image.shape[:2])
    s = TILE_PX / side
    M = np.array([[s, 0.0, -s * x0], [0.0, s, -s * y0]])
    tile = cv2.warpAffine(image, M, (TILE_PX, TILE_PX), flags=cv2.INTER_CUBIC, borderValue=GREY)
    for fit in fits:
        _draw_fit(tile, fit, lambda p: (_project(K, p) - (x0, y0)) * s)
    _header(tile, caption)
    return tile


def legend(width: int, hand_scales: Sequence[float]) -> np.ndarray:
    """The legend bar (LEGEND_PX, width, 3) uint8; ``hand_scales`` one per arm."""
    bar = np.full((LEGEND_PX, width, 3), 32, np.uint8)
    y, x = LEGEND_PX // 2, 16

    def label(text: str) -> None:
        nonlocal x
        cv2.putText(bar, text, (x, y + 5), FONT, 0.5, (235, 235, 235), 1, cv2.LINE_AA)
        x += cv2.getTextSize(text, FONT, 0.5, 1)[0][0] + 22

    _line(bar, np.array([x - 6, y]), np.array([x + 14, y]), HUMAN)
    _dot(bar, np.array([x + 4, y]), HUMAN, 3)
    x += 24
    label("human hand")
    _dot(bar, np.array([x, y]), TIP, 4)
    x += 12
    label("robot fingertip")
    _ring(bar, np.array([x, y]), TIP, 7)
    x += 14
    label(f"its target (human tip, x{'/'.join(f'{scale:.2f}' for scale in hand_scales)} about the wrist)")
    for k, color in enumerate(AXES):
        _line(bar, np.array([x, y]), np.array([x + 16, y - 8 + 8 * k]), color, 3)
    _dot(bar, np.array([x, y]), (255, 255, 255), 5)
    x += 26
    label("robot wrist x y z")
    return bar


def _grid(tiles: list[np.ndarray]) -> np.ndarray:
    rows, cols = GRID
    canvas = np.full((rows * TILE_PX, cols * TILE_PX, 3), 32, np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, cols)
        canvas[r * TILE_PX:(r + 1) * TILE_PX, c * TILE_PX:(c + 1) * TILE_PX] = tile
    return canvas


def _image(clip: HandClip, t: int) -> np.ndarray:
    H, W = clip.image_size
    return clip.rgb[t].copy() if clip.rgb is not None else np.full((H, W, 3), GREY, np.uint8)


def write_preview(path: str | os.PathLike, clip: HandClip, trajectory: AnyTrajectory, robot: Robot | BimanualRobot,
                  hand_scale: float | None = None, report: dict | None = None) -> None:
    """Write a ``.png`` (a grid of frames zoomed on the hands, with a legend) or ``.mp4`` (every frame) preview of
    the fit of one arm or two; ``hand_scale`` and ``report`` as in `arm_fits`."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".png", ".mp4"):
        raise H2RError(f"{path}: preview must be a .png or .mp4 file")
    T = len(trajectory.q)
    arms = arm_fits(clip, trajectory, robot, hand_scale, report)
    fits = list(zip(*(arm for arm, _ in arms)))  # (T,) of one FrameFit per arm
    if suffix == ".mp4":
        write_mp4(path, (_full_frame(clip, t, frame_fits) for t, frame_fits in enumerate(fits)), clip.fps)
        return
    frames = np.unique(np.linspace(0, T - 1, min(GRID[0] * GRID[1], T)).round().astype(int))
    grid = _grid([draw_tile(_image(clip, t), clip.K, fits[t], _caption(t, fits[t])) for t in frames])
    image = np.concatenate([grid, legend(grid.shape[1], [scale for _, scale in arms])], axis=0)
    with atomic_file(path) as tmp:
        imageio.imwrite(tmp, image, format="png")


def _full_frame(clip: HandClip, t: int, fits: Sequence[FrameFit]) -> np.ndarray:
    image = _image(clip, t)
    for fit in fits:
        _draw_fit(image, fit, lambda p: _project(clip.K, p))
    _header(image, _caption(t, fits))
    return image
