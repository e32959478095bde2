"""The human-to-robot pipeline: hand data → retarget → (nominalize) → render → world model → outputs.

Each stage is a function of its own (the paper's operators, `h2r.stages`), usable from a notebook:

>>> from h2r.stages.conditions import render_stage
>>> from h2r.stages.generation import generate_stage
>>> fmt, clip = load_input("examples/hand_clip.npz")
>>> trajectory, report = retarget_stage(clip, ConvertConfig(), source="examples/hand_clip.npz")
>>> bundle = render_stage(trajectory, clip)
>>> video, info = generate_stage(bundle, trajectory, clip, default_model_path())

A two-arm robot (``bimanual_panda_inspire``, `h2r.robots.bimanual`) takes a two-hand clip: both arms are retargeted
in one problem (`h2r.stages.retargeting.retarget_bimanual_clip`), rendered in one pass, and ``trajectory.npz`` is a
two-arm trajectory (`h2r.formats.bimanual_trajectory`). A clip with another number of hands than the robot has
arms is refused before any work, naming what to use instead (`hands_for_robot`).

``convert`` runs them all and writes ``OUT_DIR`` (its files: `h2r.output_folder`) atomically (a temporary sibling directory renamed
into place), so a failure in a late stage leaves no partial output behind.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from h2r import __version__
from h2r.conventions import DEFAULT_ROBOT
from h2r.errors import H2RError
from h2r.formats.bimanual_trajectory import BimanualTrajectory, save_any_trajectory
from h2r.formats.hand_clip import HandClip
from h2r.formats.streams import StreamsWriter, load_streams
from h2r.formats.video import Mp4Writer, even_size, write_mp4
from h2r.images import resize_frames
from h2r.io import atomic_dir, save_json
from h2r.output_folder import COMPOSITE, OVERLAY, PREVIEW, REPORT, ROBOT_VIDEO, STREAMS, TRAJECTORY
from h2r.robots.bimanual import SIDES, BimanualRobot, bimanual_names, load_any_robot
from h2r.sampler import Sampler
from h2r.stages.conditions import AnyRobot, AnyTrajectory, BundleRenderer, composite_video
from h2r.stages.generation import generate_stage
from h2r.stages.nominalization import nominalize_stage
from h2r.stages.static_context import require_scene_images

DEFAULT_MODEL_DIR = Path(__file__).resolve().parents[1] / "checkpoints" / "default"
PREVIEW_PANEL_HEIGHT = 240  # [px] height of each panel of preview.mp4

#: A progress sink: ``progress(stage, total)`` opens a stage (total units or None), then
#: ``progress(stage, -n)`` advances it by n units. The CLI turns this into progress bars.
Progress = Callable[[str, int | None], None]


@dataclass(frozen=True)
class ConvertConfig:
    """Options of one conversion."""

    robot: str = DEFAULT_ROBOT
    """Registered robot name or a robot YAML file."""
    mode: str = "trajectory"
    """Retargeting solver: ``trajectory`` (whole clip) or ``per-frame``."""
    T_cam_base: tuple | None = None
    """Robot base pose in the camera frame (4x4), for a two-arm robot one per arm (2x4x4: right, left); None places
    the robot automatically."""
    hand: str | None = None
    """Of a two-hand clip, the hand a one-arm robot follows (``right`` or ``left``)."""
    hand_scale: float | None = None
    """Robot hand size / human hand size; None fits it to the clip's hand (see ``retarget.hand_scale``)."""
    grasp: bool = False
    """Close the fingers on the objects the hand holds when the input carries their geometry (a simulated human
    clip; ``--grasp``); False: the hand alone."""
    nominalize: bool = False
    """Replay the retargeted joints through the robot-only MuJoCo controller before rendering."""
    size: tuple[int, int] | None = None
    """Stream size (H, W); default the clip's image size."""
    generate: bool = True
    """Run the world model; False stops after the streams."""
    model: str | None = None
    """World-model checkpoint; None uses the shipped default (``checkpoints/default``)."""
    steps: int | None = None
    """Sampling steps (None: the model's default)."""
    seed: int = 0
    carry: bool = True
    """Give the world model the decided carry as its static context (`h2r.stages.carry`); False (``--no-carry``):
    the scene as it was."""

    def __post_init__(self) -> None:
        if self.steps is not None and self.steps < 1:
            raise H2RError(f"steps must be at least 1 (or None for the model's default), got {self.steps}")
        if self.seed < 0:
            raise H2RError(f"seed must be >= 0, got {self.seed}")


def _noop(stage: str, n: int | None) -> None:
    return None


def default_model_path() -> Path | None:
    """The world-model checkpoint shipped with the repository, or None when there is none."""
    return DEFAULT_MODEL_DIR if (DEFAULT_MODEL_DIR / "config.json").is_file() else None


def load_input(path: str | os.PathLike, **loader_options: Any) -> tuple[str, HandClip]:
    """Detect the hand-data format at ``path`` (npz clip, DexYCB, HO-3D, video) and load it as a clip."""
    from h2r.datasets.detect import load_hand_data

    fmt, clip = load_hand_data(path, **loader_options)
    if not np.isfinite(clip.keypoints).all(axis=(1, 2)).any():
        raise H2RError(f"{path}: the hand is not visible in any frame; nothing to convert")
    return fmt, clip


def hands_for_robot(clip: HandClip, robot: AnyRobot, hand: str | None = None, source: str | os.PathLike = "") -> HandClip:
    """The clip as ``robot`` follows it: both hands for two arms, one hand (``hand`` picks one of two) for one arm;
    a one-line error naming what to use instead when the clip's hands and the robot's arms differ in number."""
    where = f"{source}: " if source else ""
    if isinstance(robot, BimanualRobot):
        if not clip.is_bimanual:
            raise H2RError(f"{where}a one-hand clip ({clip.side}), but {robot.name} has two arms; use --robot "
                           f"{robot.arms[clip.side].name} for one hand, or a two-hand clip")
        if hand is not None:
            raise H2RError(f"{where}--hand picks the hand of a one-arm robot; {robot.name} follows both hands (drop "
                           f"--hand, or use --robot {robot.arms[hand].name} --hand {hand})")
        return clip
    if hand is not None:
        return clip.one_hand(hand)
    if clip.is_bimanual:
        raise H2RError(f"{where}a two-hand clip, but {robot.name} has one arm; pass --hand right or --hand left to "
                       f"follow one hand, or use a two-arm robot ({', '.join(bimanual_names())})")
    return clip


def base_poses(cfg: ConvertConfig, robot: AnyRobot) -> np.ndarray | dict[str, np.ndarray] | None:
    """``cfg.T_cam_base`` for ``robot``: one (4, 4), or for two arms ``{"right": (4, 4), "left": (4, 4)}``; a
    one-line error when their number is not the robot's number of arms."""
    if cfg.T_cam_base is None:
        return None
    poses = np.asarray(cfg.T_cam_base, dtype=np.float64)
    if isinstance(robot, BimanualRobot):
        if poses.shape != (2, 4, 4):
            raise H2RError(f"{robot.name} has two arms: give one base pose per arm (--base-pose twice: right, then "
                           "left)")
        return dict(zip(SIDES, poses))
    if poses.shape != (4, 4):
        raise H2RError(f"{robot.name} has one arm: give one base pose (--base-pose once)")
    return poses


def retarget_stage(clip: HandClip, cfg: ConvertConfig, robot: AnyRobot | None = None,
                   source: str | os.PathLike | None = None) -> tuple[AnyTrajectory, dict[str, Any]]:
    """Hand keypoints → the robot's joint trajectory and the retargeting report, with ``cfg``'s options
    (`h2r.stages.retargeting`); ``robot`` is ``cfg.robot`` when the caller has it (default: looked up). ``source``
    is the file the clip was loaded from: its object geometry, when it has some, turns the grasp terms on
    (``cfg.grasp``; `h2r.stages.retargeting.grasp_truth` decides, as for ``h2r retarget``). A two-arm robot
    follows both hands of a two-hand clip (no grasp terms), a one-arm one the hand `hands_for_robot` picks."""
    from h2r.stages.retargeting import default_config, grasp_truth, retarget_bimanual_clip, retarget_clip

    robot = robot or load_any_robot(cfg.robot)
    clip = hands_for_robot(clip, robot, cfg.hand, source or "")
    T_cam_base = base_poses(cfg, robot)
    if isinstance(robot, BimanualRobot):
        return retarget_bimanual_clip(clip, robot, cfg.mode, T_cam_base, cfg.hand_scale, cfg.robot)
    config = None if cfg.hand_scale is None else default_config(robot, hand_scale=cfg.hand_scale)
    truth, why_off = grasp_truth(source, clip, cfg.grasp)
    trajectory, result = retarget_clip(clip, cfg.robot, mode=cfg.mode, T_cam_base=T_cam_base, config=config,
                                       truth=truth, robot=robot, why_off=why_off)
    return trajectory, result.report


def preview_frames(panels: list[np.ndarray]) -> np.ndarray:
    """Side-by-side frames of equally long videos, each scaled to a common even height."""
    H, W = panels[0].shape[1:3]
    h, w = even_size(PREVIEW_PANEL_HEIGHT, PREVIEW_PANEL_HEIGHT * W / H)
    return np.concatenate([resize_frames(p, h, w) for p in panels], axis=2)


def display_size(frames: np.ndarray) -> np.ndarray:
    """``frames`` at the nearest even size (what H.264 needs), as the videos of a conversion are written."""
    return resize_frames(frames, *even_size(*frames.shape[1:3]))


def convert(input_path: str | os.PathLike, out_dir: str | os.PathLike, cfg: ConvertConfig = ConvertConfig(),
            overwrite: bool = False, progress: Progress = _noop, sampler: Sampler | None = None,
            **loader_options: Any) -> dict[str, Any]:
    """Run the whole pipeline on one input and write every output into ``out_dir``; returns the report.

    ``sampler`` runs the world model (default: loaded in this process; batch conversion passes one
    that a shared model serves). The streams and videos are written chunk by chunk as they are rendered, so
    memory does not grow with the clip's length (the world model, when run, samples the whole clip)."""
    timings: dict[str, float] = {}
    warnings: list[str] = []

    def timed(stage: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        result = fn(*args, **kwargs)
        timings[stage] = round(time.perf_counter() - start, 3)
        return result

    model_path = None
    if cfg.generate:
        model_path = cfg.model or default_model_path()
        if model_path is None:
            warnings.append("no world-model checkpoint ships with this checkout and --model was not given: "
                            "stopped after the streams (robot_video.mp4 not written)")
    with atomic_dir(out_dir, overwrite=overwrite) as tmp:
        progress("load", None)
        robot = load_any_robot(cfg.robot)  # the one lookup: every stage is handed the object
        base_poses(cfg, robot)  # refused before any work, as a clip of the wrong hands below
        fmt, clip = timed("load", load_input, input_path, frames_on_disk=True, **loader_options)
        hands_for_robot(clip, robot, cfg.hand, input_path)  # refused before any work
        require_scene_images(clip)
        progress("retarget", None)
        trajectory, retarget_report = timed("retarget", retarget_stage, clip, cfg, robot, input_path)
        warnings += retarget_report.get("warnings", [])
        nominal_report = None
        if cfg.nominalize:
            progress("nominalize", None)
            trajectory, nominal_report = timed("nominalize", _nominalize, trajectory, robot)
        save_any_trajectory(tmp / TRAJECTORY, trajectory)
        progress("render", clip.num_frames)
        render_report = _render_outputs(tmp, clip, trajectory, robot, cfg.size, timings, model_path is None,
                                        lambda n: progress("render", -n))
        generation = None
        if model_path is not None:
            progress("generate", None)
            bundle = load_streams(tmp / STREAMS)  # the world model samples the whole clip at once
            video, generation = timed("generate", generate_stage, bundle, trajectory, clip, model_path, cfg.steps,
                                      cfg.seed, sampler, robot, cfg.carry)
            warnings += generation["warnings"]
            write_mp4(tmp / ROBOT_VIDEO, display_size(video), trajectory.fps)
            panels = [np.asarray(clip.rgb), bundle.robot_rgb, composite_video(bundle), video]
            write_mp4(tmp / PREVIEW, preview_frames(panels), trajectory.fps)
        report = {
            "h2r_version": __version__, "input": str(input_path), "input_format": fmt, "robot": trajectory.robot,
            "frames": clip.num_frames, "fps": clip.fps, "image_size": render_report.pop("image_size"),
            "retarget": retarget_report, "nominalize": nominal_report, "render": render_report,
            "generate": generation, "timings_s": timings, "warnings": warnings,
            "outputs": sorted(p.name for p in tmp.iterdir()) + [REPORT],
        }
        save_json(tmp / REPORT, report)
    return report


def _nominalize(trajectory: AnyTrajectory, robot: AnyRobot) -> tuple[AnyTrajectory, dict[str, Any]]:
    """`nominalize_stage`, arm by arm for two arms (the report per arm)."""
    if not isinstance(trajectory, BimanualTrajectory):
        return nominalize_stage(trajectory, robot)
    done = {side: nominalize_stage(arm, robot.arms[side]) for side, arm in trajectory.arms.items()}
    return (BimanualTrajectory(trajectory.robot, done["right"][0], done["left"][0]),
            {side: report for side, (_, report) in done.items()})


def _render_outputs(out: Path, clip: HandClip, trajectory: AnyTrajectory, robot: AnyRobot, size: tuple[int, int] | None,
                    timings: dict[str, float], with_preview: bool, on_frames: Callable[[int], None]) -> dict[str, Any]:
    """Render the streams chunk by chunk into ``out``'s streams, composite, overlay and (``with_preview``) preview
    (`h2r.output_folder`), holding one chunk's frames at a time; returns the render report. Adds the render and overlay
    timings to ``timings``."""
    from h2r.overlay import overlay_video
    from h2r.stages.static_context import chunks

    start, overlay_s = time.perf_counter(), 0.0
    renderer = BundleRenderer(trajectory, clip, size, robot)
    uncovered_px = None if renderer.static.plate is None else ~renderer.static.plate.inpainted
    T, (H, W), fps = clip.num_frames, renderer.camera.size, trajectory.fps
    robot_px = eef_px = 0
    with contextlib.ExitStack() as outputs:
        streams = outputs.enter_context(StreamsWriter(out / STREAMS, T, (H, W), T if renderer.moving else 1,
                                                      renderer.meta, overwrite=True))
        composite_mp4 = outputs.enter_context(Mp4Writer(out / COMPOSITE, fps))
        overlay_mp4 = outputs.enter_context(Mp4Writer(out / OVERLAY, fps))
        preview_mp4 = outputs.enter_context(Mp4Writer(out / PREVIEW, fps)) if with_preview else None
        for frames in chunks(T):
            part = renderer.render(frames)
            streams.append(part)
            composite = composite_video(part)
            composite_mp4.append(display_size(composite))
            overlay_start = time.perf_counter()
            overlay_mp4.append(display_size(overlay_video(clip, part, frames, uncovered_px)))
            overlay_s += time.perf_counter() - overlay_start
            if preview_mp4 is not None:
                preview_mp4.append(preview_frames([np.asarray(clip.rgb[frames]), part.robot_rgb, composite]))
            robot_px += int((part.robot_seg >= 0).sum())
            eef_px += int((part.eef_depth > 0).sum())
            on_frames(part.num_frames)
    timings["render"] = round(time.perf_counter() - start - overlay_s, 3)
    timings["overlay"] = round(overlay_s, 3)
    return {"image_size": [H, W], "robot_pixels_mean": robot_px / (T * H * W), "eef_pixels_mean": eef_px / (T * H * W)}
