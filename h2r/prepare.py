"""Training-clip preparation: robot episodes → fixed-length world-model training examples.

For each episode, camera and window of ``frames`` frames: the target video, the static context (a
fixed camera's first frame repeated, as the paper does for DROID; a moving camera's robot-free render of the
scene as it is at the window's first frame), the scene depth (in that state too), the robot streams rendered
from the chosen signal (nominal / raw / logged) and the per-frame state vector (ee xyz + roll-pitch-yaw +
hand joints, from the signal's forward kinematics).
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from h2r.conditioning import model_conditions
from h2r.errors import H2RError
from h2r.images import resize_frames
from h2r.io import atomic_dir, save_json
from h2r.provenance import provenance
from h2r.sim.context import StaticScene
from h2r.sim.dataset import load_episode
from h2r.sim.nominal import SIGNALS, nominal_trajectory, raw_trajectory
from render.camera import Camera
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


def clip_name(episode: str, camera: str, start: int) -> str:
    """A clip's name: ``{episode}_{camera}_{start:05d}`` (camera names hold no underscore)."""
    return f"{episode}_{camera}_{start:05d}"


def episode_of(clip: str) -> str:
    """The episode a clip named by :func:`clip_name` was cut from."""
    return clip.rsplit("_", 2)[0]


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


def _window(frames: np.ndarray, start: int, n: int) -> np.ndarray:
    """Frames ``start..start+n`` of a per-frame stream, or its single frame repeated."""
    return np.repeat(frames[:1], n, axis=0) if len(frames) == 1 else frames[start:start + n]


def episode_clips(robot: Any, ep: dict[str, np.ndarray], name: str, cfg: PrepareConfig) -> list[dict[str, Any]]:
    """The training examples (``save_clip`` keyword arrays) of one episode: every camera, every window."""
    T, F = len(ep["actions"]), cfg.frames
    cameras = [str(c) for c in ep["cameras"]]
    scene = StaticScene(str(ep["scene_xml"]), cameras, [str(o) for o in ep["object_names"]],
                        *ep[f"{cameras[0]}.rgb"].shape[1:3]) if "scene_xml" in ep else None
    clips = []
    try:
        for start in range(0, T - F + 1, F):
            q = signal_trajectory(robot, ep, cfg.signal, start, F)
            if scene is not None:
                scene.set_objects(ep["T_world_object"][start])
            for cam in cameras:
                rgb = ep[f"{cam}.rgb"]
                camera = Camera(ep[f"{cam}.K"], rgb.shape[1], rgb.shape[2])
                moving = bool(ep.get(f"{cam}.moving", False))
                T_cam_base = _window(ep[f"{cam}.T_cam_base"].reshape(-1, 4, 4), start, F)[0]
                T_world_cam = ep[f"{cam}.T_world_cam"][start:start + F] if moving else None
                static, scene_depth = _static_context(ep, scene, cam, moving, start, F)
                conditions, state = model_conditions(robot, q, T_cam_base, camera, static, scene_depth,
                                                     cfg.height, cfg.width, T_world_cam)
                clips.append(dict(name=clip_name(name, cam, start),
                                  video=resize_frames(rgb[start:start + F], cfg.height, cfg.width),
                                  static_rgb=conditions["static_rgb"], robot_rgb=conditions["robot_rgb"],
                                  eef_depth=conditions["eef_depth"], scene_depth=conditions.get("scene_depth"),
                                  state=state, text=str(ep.get("text", "")),
                                  split=split_of(name, cfg.heldout_fraction), episode=name))
    finally:
        if scene is not None:
            scene.close()
    return clips


def _static_context(ep: dict[str, np.ndarray], scene: StaticScene | None, cam: str, moving: bool, start: int,
                    frames: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Static RGB and scene depth of one window: a fixed camera's first frame (robot included, as the paper
    does for DROID) or a moving camera's robot-free render. With the episode's ``scene_xml`` (``scene``, its
    objects already set to the window's first frame) the scene is rendered in that state; without it, the
    episode's stored context is used."""
    if scene is not None:
        static_rgb, scene_depth = scene.render(cam, ep[f"{cam}.T_world_cam"][start:start + (frames if moving else 1)])
    else:
        static_rgb = _window(ep[f"{cam}.static_rgb"], start, frames) if moving else None
        scene_depth = _window(ep[f"{cam}.scene_depth_m"], start, frames) if f"{cam}.scene_depth_m" in ep else None
    return (static_rgb if moving else ep[f"{cam}.rgb"][start:start + 1]), scene_depth


def prepare_clips(episodes_dir: str | os.PathLike, out_dir: str | os.PathLike, cfg: PrepareConfig,
                  robot_loader: Callable[[str], Any],
                  on_episode: Callable[[str, int], None] | None = None, overwrite: bool = False) -> dict[str, Any]:
    """Write one clip ``.npz`` per (episode, camera, window) and ``summary.json``; returns the summary.

    ``on_episode(name, total)`` is called after each episode, with the number of episodes. Episodes shorter
    than ``cfg.frames`` are skipped and listed. The folder appears only when complete (a non-empty
    ``out_dir`` is an error unless ``overwrite``, which replaces it). The summary records the library
    versions that made the clips (``provenance``).
    """
    paths = sorted(Path(episodes_dir).glob("*.npz"))
    if not paths:
        raise H2RError(f"{episodes_dir}: no episode .npz files; make some with `h2r simdata`")
    written, skipped = [], []
    with atomic_dir(out_dir, overwrite) as out:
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
                on_episode(path.stem, len(paths))
        summary = {"signal": cfg.signal, "frames": cfg.frames, "size": [cfg.height, cfg.width],
                   "clips": written, "skipped": skipped, "provenance": provenance()}
        save_json(out / SUMMARY_FILE, summary)
    return summary
