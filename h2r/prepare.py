"""Training-clip preparation: robot episodes → fixed-length world-model training examples.

For each episode, camera and window of ``frames`` frames: the target video, the static context (a
fixed camera's first frame repeated, as the paper does for DROID, or with ``static="robot_free"`` the scene
rendered without the robot, as a hand-removed human clip gives it; a moving camera's robot-free render of the
scene as it is at the window's first frame), the scene depth (in that state too), the robot streams rendered
from the chosen signal (nominal / raw / logged) and the per-frame state vector (ee xyz + roll-pitch-yaw +
hand joints, from the signal's forward kinematics); with ``carry``, also the static context with the decided carry
(``carry_rgb``, `h2r.stages.carry`, at the clip size), which `h2r eval` gives a model in its place, as ``h2r convert``
does. A two-arm episode (`h2r.sim.bimanual_episode`) renders both arms in one pass, each from its own signal, and
has no state (as a two-arm conversion).

``summary.json`` also reports how much of the clips the moving objects cover (``moving_objects``, from the
episodes' per-camera object segmentation): an object moves in a clip when it leaves its pose at the clip's first
frame (``h2r.formats.scene_truth.SceneTruth.moved``); its pixels are counted at the clip size (area coverage).
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from h2r.conventions import FRAMES, HEIGHT, WIDTH
from h2r.errors import H2RError
from h2r.formats.scene_truth import SceneTruth
from h2r.images import resize_frames
from h2r.io import atomic_dir, save_json
from h2r.provenance import provenance
from h2r.robots import Robot
from h2r.robots.bimanual import BimanualRobot
from h2r.sim.dataset import load_episode
from h2r.stages.conditions import arms_conditions, state_vector
from h2r.stages.nominalization import SIGNALS, nominal_trajectory, raw_trajectory
from h2r.stages.static_context import STATIC_CONTEXTS, StaticScene
from render.camera import Camera
from worldmodel.data import save_clip

SUMMARY_FILE = "summary.json"


@dataclass(frozen=True)
class PrepareConfig:
    """Clip length and size, the robot signal to render, the held-out share (by episode), the fixed cameras'
    static context (one of ``STATIC_CONTEXTS``), and whether clips with a scene depth also hold the decided carry
    (``carry_rgb``: the static context with what the robot lifts or pushes moved along, `h2r.stages.carry`)."""

    frames: int = FRAMES
    height: int = HEIGHT
    width: int = WIDTH
    signal: str = "nominal"
    heldout_fraction: float = 0.1
    static: str = "first_frame"
    carry: bool = True

    def __post_init__(self) -> None:
        if self.signal not in SIGNALS:
            raise H2RError(f"unknown signal {self.signal!r}; choose one of {', '.join(SIGNALS)}")
        if self.static not in STATIC_CONTEXTS:
            raise H2RError(f"unknown static context {self.static!r}; choose one of {', '.join(STATIC_CONTEXTS)}")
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


def signal_trajectory(robot: Any, ep: dict[str, np.ndarray], signal: str, start: int, frames: int,
                      columns: slice = slice(None)) -> np.ndarray:
    """Joint positions (frames, nq) of the chosen signal for the window starting at ``start``, of the arm whose
    joints are the episode's ``columns`` (all of them for a one-arm episode)."""
    window = slice(start, start + frames)
    if signal == "logged":
        return ep["q"][window, columns]
    if signal == "raw":
        return raw_trajectory(robot, ep["actions"][window, columns])
    timestep = float(ep["sim_timestep_s"]) if "sim_timestep_s" in ep else None
    return nominal_trajectory(robot, ep["actions"][window, columns], float(ep["fps"]), ep["q"][start, columns],
                              ep["qvel"][start, columns] if "qvel" in ep else None, timestep)


def episode_arms(robot: Robot | BimanualRobot) -> list[tuple[Robot, slice, str]]:
    """Each arm of an episode's robot: ``(arm, its columns of q and actions, the suffix of its base key)``
    (``c.T_cam_base`` for one arm; ``c.T_cam_base`` and ``c.T_cam_base_left`` for two, `h2r.sim.bimanual_episode`)."""
    if not isinstance(robot, BimanualRobot):
        return [(robot, slice(None), "")]
    n_right = len(robot.right.joint_names)
    return [(robot.right, slice(0, n_right), ""), (robot.left, slice(n_right, None), "_left")]


def moving_object_coverage(ep: dict[str, np.ndarray], cam: str, start: int, frames: int, height: int,
                           width: int) -> np.ndarray | None:
    """Per frame of a clip, the pixels (area coverage at ``height`` x ``width``) showing an object that moves in
    the clip; None for an episode without object segmentation or scene."""
    if f"{cam}.object_seg" not in ep or "scene_xml" not in ep:
        return None
    window = slice(start, start + frames)
    truth = SceneTruth(scene_xml=str(ep["scene_xml"]), object_names=tuple(str(o) for o in ep["object_names"]),
                       T_world_object=ep["T_world_object"][window], object_seg=ep[f"{cam}.object_seg"][window],
                       task=str(ep.get("task", "")))
    mask = np.isin(truth.object_seg, 1 + np.nonzero(truth.moved)[0]).astype(np.float32)  # (F, H, W)
    return resize_frames(mask, height, width).sum(axis=(1, 2))


def _coverage_summary(px_per_frame: list[np.ndarray], height: int, width: int) -> dict[str, Any] | None:
    """Moving-object pixels over the training clips: their share of all pixels, and the mean per frame of the
    clips in which an object moves."""
    if not px_per_frame:
        return None
    moving = [px for px in px_per_frame if px.sum() > 0]
    all_px = np.concatenate(px_per_frame)
    return {"split": "train", "size": [height, width], "clips": len(px_per_frame),
            "clips_with_moving_objects": len(moving),
            "pixel_share": float(all_px.sum() / (all_px.size * height * width)),
            "px_per_frame_where_moving": float(np.concatenate(moving).mean()) if moving else 0.0}


def _window(frames: np.ndarray, start: int, n: int) -> np.ndarray:
    """Frames ``start..start+n`` of a per-frame stream, or its single frame repeated."""
    return np.repeat(frames[:1], n, axis=0) if len(frames) == 1 else frames[start:start + n]


def episode_clips(robot: Any, ep: dict[str, np.ndarray], name: str, cfg: PrepareConfig) -> list[dict[str, Any]]:
    """The training examples (``save_clip`` keyword arrays) of one episode: every camera, every window."""
    T, F = len(ep["actions"]), cfg.frames
    cameras = [str(c) for c in ep["cameras"]]
    scene = StaticScene(str(ep["scene_xml"]), cameras, [str(o) for o in ep["object_names"]],
                        *ep[f"{cameras[0]}.rgb"].shape[1:3]) if "scene_xml" in ep else None
    if scene is None and cfg.static == "robot_free":
        raise H2RError(f"episode {name} has no scene_xml to render a robot-free static context from; "
                       "use --static first_frame, or remake the episodes with `h2r simdata`")
    clips = []
    try:
        arms = episode_arms(robot)
        for start in range(0, T - F + 1, F):
            qs = [signal_trajectory(arm, ep, cfg.signal, start, F, columns) for arm, columns, _ in arms]
            if scene is not None:
                scene.set_objects(ep["T_world_object"][start])
            for cam in cameras:
                rgb = ep[f"{cam}.rgb"]
                camera = Camera(ep[f"{cam}.K"], rgb.shape[1], rgb.shape[2])
                moving = bool(ep.get(f"{cam}.moving", False))
                poses = [(arm, q, _window(ep[f"{cam}.T_cam_base{key}"].reshape(-1, 4, 4), start, F)[0])
                         for (arm, _, key), q in zip(arms, qs)]
                T_world_cam = ep[f"{cam}.T_world_cam"][start:start + F] if moving else None
                static, scene_depth = _static_context(ep, scene, cam, moving, start, F, cfg.static == "robot_free")
                conditions = arms_conditions(poses, camera, static, scene_depth, cfg.height, cfg.width, T_world_cam,
                                             cfg.carry)
                state = state_vector(robot, qs[0]) if len(arms) == 1 else None  # the state layouts know one arm
                coverage = moving_object_coverage(ep, cam, start, F, cfg.height, cfg.width)
                clips.append({"name": clip_name(name, cam, start),
                              "video": resize_frames(rgb[start:start + F], cfg.height, cfg.width),
                              "static_rgb": conditions["static_rgb"], "carry_rgb": conditions.get("carry_rgb"),
                              "robot_rgb": conditions["robot_rgb"],
                              "eef_depth": conditions["eef_depth"], "scene_depth": conditions.get("scene_depth"),
                              "state": state, "text": str(ep.get("text", "")),
                              "split": split_of(name, cfg.heldout_fraction), "episode": name,
                              "moving_object_px": coverage})
    finally:
        if scene is not None:
            scene.close()
    return clips


def _static_context(ep: dict[str, np.ndarray], scene: StaticScene | None, cam: str, moving: bool, start: int,
                    frames: int, robot_free: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """Static RGB and scene depth of one window: a fixed camera's first frame (robot included, as the paper
    does for DROID) unless ``robot_free``, else the robot-free render. With the episode's ``scene_xml``
    (``scene``, its objects already set to the window's first frame) the scene is rendered in that state;
    without it, the episode's stored context is used."""
    if scene is not None:
        static_rgb, scene_depth = scene.render(cam, ep[f"{cam}.T_world_cam"][start:start + (frames if moving else 1)])
    else:
        static_rgb = _window(ep[f"{cam}.static_rgb"], start, frames) if moving else None
        scene_depth = _window(ep[f"{cam}.scene_depth_m"], start, frames) if f"{cam}.scene_depth_m" in ep else None
    return (static_rgb if moving or robot_free else ep[f"{cam}.rgb"][start:start + 1]), scene_depth


def prepare_clips(episodes_dir: str | os.PathLike, out_dir: str | os.PathLike, cfg: PrepareConfig,
                  robot_loader: Callable[[str], Any],
                  on_episode: Callable[[str, int], None] | None = None, overwrite: bool = False) -> dict[str, Any]:
    """Write one clip ``.npz`` per (episode, camera, window) and ``summary.json``; returns the summary.

    ``on_episode(name, total)`` is called after each episode, with the number of episodes. Episodes shorter
    than ``cfg.frames`` are skipped and listed. The folder appears only when complete (a non-empty
    ``out_dir`` is an error unless ``overwrite``, which replaces it). The summary records the moving-object
    coverage of the training clips (``moving_objects``, None without object segmentation) and the library
    versions that made the clips (``provenance``).
    """
    paths = sorted(Path(episodes_dir).glob("*.npz"))
    if not paths:
        raise H2RError(f"{episodes_dir}: no episode .npz files; make some with `h2r simdata`")
    written, skipped, coverage = [], [], []
    with atomic_dir(out_dir, overwrite) as out:
        for path in paths:
            ep = load_episode(path)
            if len(ep["actions"]) < cfg.frames:
                skipped.append({"episode": path.stem, "frames": len(ep["actions"]),
                                "reason": f"shorter than --frames {cfg.frames}"})
            else:
                for clip in episode_clips(robot_loader(str(ep["robot"])), ep, path.stem, cfg):
                    name, px = clip.pop("name"), clip.pop("moving_object_px")
                    save_clip(out / f"{name}.npz", **clip)
                    entry = {"clip": name, "episode": path.stem, "split": clip["split"]}
                    if px is not None:
                        entry["moving_object_share"] = float(px.mean() / (cfg.height * cfg.width))
                        if clip["split"] == "train":
                            coverage.append(px)
                    written.append(entry)
            if on_episode:
                on_episode(path.stem, len(paths))
        summary = {"signal": cfg.signal, "static": cfg.static, "carry": cfg.carry, "frames": cfg.frames, "size": [cfg.height, cfg.width],
                   "clips": written, "skipped": skipped,
                   "moving_objects": _coverage_summary(coverage, cfg.height, cfg.width), "provenance": provenance()}
        save_json(out / SUMMARY_FILE, summary)
    return summary
