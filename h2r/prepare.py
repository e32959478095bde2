"""Training-clip preparation: robot episodes → fixed-length world-model training examples.

For each episode, camera and window of ``frames`` frames: the target video, the static context (a
fixed camera's first frame repeated, as the paper does for DROID; a moving camera's robot-free render),
the scene depth, the robot streams rendered from the chosen signal (nominal / raw / logged) and the
per-frame state vector (ee xyz + roll-pitch-yaw + hand joints, from the signal's forward kinematics).
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from h2r.errors import H2RError
from h2r.io import save_json
from h2r.robot_streams import render_robot_streams
from h2r.sim.dataset import load_episode
from h2r.sim.nominal import SIGNALS, nominal_trajectory, raw_trajectory
from render.camera import Camera
from render.depth import encode_depth
from worldmodel.data import save_clip

SUMMARY_FILE = "summary.json"


@dataclass(frozen=True)
class PrepareConfig:
    """Clip length and size, the robot signal to render, the held-out share (by episode)."""

    frames: int = 81
    height: int = 480
    width: int = 832
    signal: str = "nominal"
    heldout_fraction: float = 0.1

    def __post_init__(self) -> None:
        if self.signal not in SIGNALS:
            raise H2RError(f"unknown signal {self.signal!r}; choose one of {', '.join(SIGNALS)}")
        if self.frames < 1 or self.height < 1 or self.width < 1:
            raise H2RError(f"--frames and --size must be positive (got {self.frames}, {self.height}x{self.width})")


def split_of(episode: str, heldout_fraction: float) -> str:
    """``"heldout"`` for a stable pseudo-random share of episode names, else ``"train"``."""
    return "heldout" if zlib.crc32(episode.encode()) % 10_000 < heldout_fraction * 10_000 else "train"


def signal_trajectory(robot: Any, ep: dict[str, np.ndarray], signal: str, start: int, frames: int) -> np.ndarray:
    """Joint positions (frames, nq) of the chosen signal for the window starting at ``start``."""
    window = slice(start, start + frames)
    if signal == "logged":
        return ep["q"][window]
    if signal == "raw":
        return raw_trajectory(robot, ep["actions"][window])
    timestep = float(ep["sim_timestep_s"]) if "sim_timestep_s" in ep else None
    return nominal_trajectory(robot, ep["actions"][window], float(ep["fps"]), ep["q"][start],
                              ep["qvel"][start] if "qvel" in ep else None, timestep)


def state_vector(robot: Any, q: np.ndarray) -> np.ndarray:
    """(T, 6 + n_hand) float32: ee position (m), extrinsic xyz roll-pitch-yaw (rad), hand joints."""
    poses = np.stack([robot.frame_pose(qt, robot.ee_frame) for qt in q])
    rpy = Rotation.from_matrix(poses[:, :3, :3]).as_euler("xyz")
    return np.concatenate([poses[:, :3, 3], rpy, q[:, len(robot.arm_joints):]], axis=1).astype(np.float32)


def _resize(frames: np.ndarray, height: int, width: int, nearest: bool = False) -> np.ndarray:
    if frames.shape[1:3] == (height, width):
        return frames
    mode = cv2.INTER_NEAREST if nearest else cv2.INTER_AREA
    return np.stack([cv2.resize(f, (width, height), interpolation=mode) for f in frames])


def _window(frames: np.ndarray, start: int, n: int) -> np.ndarray:
    """Frames ``start..start+n`` of a per-frame stream, or its single frame repeated."""
    return np.repeat(frames[:1], n, axis=0) if len(frames) == 1 else frames[start:start + n]


def episode_clips(robot: Any, ep: dict[str, np.ndarray], name: str, cfg: PrepareConfig) -> list[dict[str, Any]]:
    """The training examples (``save_clip`` keyword arrays) of one episode: every camera, every window."""
    T, F = len(ep["actions"]), cfg.frames
    clips = []
    for start in range(0, T - F + 1, F):
        q = signal_trajectory(robot, ep, cfg.signal, start, F)
        state = state_vector(robot, q)
        for cam in (str(c) for c in ep["cameras"]):
            rgb = ep[f"{cam}.rgb"]
            camera = Camera(ep[f"{cam}.K"], rgb.shape[1], rgb.shape[2]).resized(cfg.height, cfg.width)
            moving = bool(ep.get(f"{cam}.moving", False))
            T_cam_base = _window(ep[f"{cam}.T_cam_base"].reshape(-1, 4, 4), start, F)[0]
            T_world_cam = ep[f"{cam}.T_world_cam"][start:start + F] if moving else None
            streams = render_robot_streams(robot, q, T_cam_base, camera, T_world_cam)
            video = _resize(rgb[start:start + F], cfg.height, cfg.width)
            static = _window(ep[f"{cam}.static_rgb"], start, F) if moving else np.repeat(video[:1], F, axis=0)
            scene_depth = None
            if f"{cam}.scene_depth_m" in ep:
                depth = _resize(_window(ep[f"{cam}.scene_depth_m"], start, F), cfg.height, cfg.width, nearest=True)
                scene_depth = encode_depth(depth)
            clips.append({"name": f"{name}_{cam}_{start:05d}", "video": video,
                          "static_rgb": _resize(static, cfg.height, cfg.width), "robot_rgb": streams.rgb,
                          "eef_depth": encode_depth(streams.eef_depth_m), "scene_depth": scene_depth, "state": state,
                          "text": str(ep.get("text", "")), "split": split_of(name, cfg.heldout_fraction),
                          "episode": name})
    return clips


def prepare_clips(episodes_dir: str | os.PathLike, out_dir: str | os.PathLike, cfg: PrepareConfig,
                  robot_loader: Callable[[str], Any],
                  on_episode: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Write one clip ``.npz`` per (episode, camera, window) and ``summary.json``; returns the summary.

    Episodes shorter than ``cfg.frames`` are skipped and listed; each clip is written atomically.
    """
    paths = sorted(Path(episodes_dir).glob("*.npz"))
    if not paths:
        raise H2RError(f"{episodes_dir}: no episode .npz files; make some with `h2r simdata`")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written, skipped = [], []
    for path in paths:
        ep = load_episode(path)
        if len(ep["actions"]) < cfg.frames:
            skipped.append({"episode": path.stem, "frames": len(ep["actions"]),
                            "reason": f"shorter than --frames {cfg.frames}"})
        else:
            for clip in episode_clips(robot_loader(str(ep["robot"])), ep, path.stem, cfg):
                name = clip.pop("name")
                save_clip(out / f"{name}.npz", **clip)
                written.append({"clip": name, "episode": path.stem, "split": clip["split"]})
        if on_episode:
            on_episode(path.stem)
    summary = {"signal": cfg.signal, "frames": cfg.frames, "size": [cfg.height, cfg.width],
               "clips": written, "skipped": skipped}
    save_json(out / SUMMARY_FILE, summary)
    return summary
