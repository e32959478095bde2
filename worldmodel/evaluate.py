"""Evaluating a world model and the two model-free baselines on the clips of one split.

Methods, each scored against the clip's target ``video`` with ``worldmodel.metrics``:

* ``model``: the video the checkpoint generates from the clip's streams (and state), one seed for all
  clips, on the first ``model.config.frames`` frames;
* ``static``: the static context (``static_rgb``) as is: a scene that never changes;
* ``composite``: the rendered robot pasted over the static context wherever ``robot_rgb`` is not black.

With ``carry`` the model is given the clip's ``carry_rgb`` (the static context with what the robot lifts or pushes
moved along by a fixed rule, as ``h2r convert`` gives it) in place of ``static_rgb``, and ``composite carried`` scores
the rendered robot over it: the rule without a model. The other baselines keep the static context as it was.

``blurred`` makes a control for the moving-object metric: the static context under a Gaussian blur. On
those pixels the static frame is wrong by construction, and blurring it hedges between an object's old
place and its neighbourhood, so a method that only blurs can beat the static frame there.

The moving-object mask excludes the rendered robot of every frame; when the static context is one
repeated frame (a fixed camera's first frame, which shows the robot) it also excludes the robot of
frame 0, whose pixels change as the robot leaves them. The robot it excludes is the clip's own
``robot_rgb`` unless ``mask_dir`` names clips of the same episodes rendered from another signal
(the logged states, i.e. where the robot really is), which makes the mask the same whatever signal
the evaluated clips were rendered from.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from torch import nn

from worldmodel.data import ClipDataset, load_clip
from worldmodel.errors import WorldModelError
from worldmodel.layouts import CARRY_STREAM, LAYOUTS, STATIC_STREAM
from worldmodel.metrics import (
    MOVING_THRESHOLD,
    PSNR_CAP_DB,
    ROBOT_DILATE_PX,
    LpipsFn,
    clip_moving_mask,
    psnr,
    ssim,
)
from worldmodel.sample import default_noise_scale, generate

BASELINES = ("static", "composite")
CARRIED = "composite carried"
OnClip = Callable[[str, dict[str, np.ndarray], np.ndarray], None]  # name, videos, (T, H, W) moving mask


def composite(static_rgb: np.ndarray, robot_rgb: np.ndarray) -> np.ndarray:
    """(T, H, W, 3) uint8: the rendered robot (non-black pixels) over the static context."""
    return np.where(np.asarray(robot_rgb).any(axis=-1, keepdims=True), robot_rgb, static_rgb)


def blurred(video: np.ndarray, sigma_px: float) -> np.ndarray:
    """(T, H, W, 3) uint8: each frame under a Gaussian blur of standard deviation ``sigma_px`` (edges reflected)."""
    return np.stack([cv2.GaussianBlur(np.ascontiguousarray(frame), (0, 0), sigma_px) for frame in video])


def baselines(clip: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The model-free predictions for one clip, by name."""
    return {"static": clip["static_rgb"], "composite": composite(clip["static_rgb"], clip["robot_rgb"])}


def clip_metrics(pred: np.ndarray, target: np.ndarray, moving: np.ndarray,
                 lpips_fn: LpipsFn | None = None) -> dict[str, float]:
    """PSNR, SSIM, moving-pixel PSNR (NaN without moving pixels) and LPIPS when a scorer is given."""
    scores = {"psnr": psnr(pred, target), "ssim": ssim(pred, target), "psnr_moving": psnr(pred, target, moving)}
    if lpips_fn is not None:
        scores["lpips"] = lpips_fn(pred, target)
    return scores


def evaluate(clips_dir: str | os.PathLike, split: str = "heldout", model: nn.Module | None = None,
             steps: int | None = None, seed: int = 0, lpips: tuple[LpipsFn | None, str] = (None, "LPIPS off"),
             on_clip: OnClip | None = None, mask_dir: str | os.PathLike | None = None,
             blur_px: tuple[float, ...] = (), noise_scale: float | None = None,
             frames: int | None = None, subset: int | None = None, carry: bool = False) -> dict[str, Any]:
    """Per-clip and mean metrics of the model (when given) and the baselines on ``split``'s clips.

    ``carry``: give the model each clip's ``carry_rgb`` as its static context, and score ``composite carried``.

    ``subset``: score only this many clips, spread evenly over the split (None: all).

    ``noise_scale`` scales the model's initial noise (`worldmodel.sample.generate`; None: the model's own). ``blur_px`` adds a
    ``blurred`` static context per standard deviation, named ``static blurred {s:g} px``. ``frames``: the leading
    frames of each clip to score without a model (None: all), so that baselines match a model's scores; a model
    scores its own number of frames.

    ``on_clip(name, videos, moving)`` receives the target (``"target"``) and every method's video of each clip,
    and its moving-object mask;
    ``mask_dir`` holds clips of the same names whose ``robot_rgb`` gives the mask's robot pixels.
    The result is JSON-ready (NaN written as ``None``).
    """
    paths = spread(ClipDataset(clips_dir, split, LAYOUTS["mesh"]).paths, subset)  # the baselines need robot_rgb
    if model is not None:
        data = ClipDataset(clips_dir, split, model.layout)
        frames = _check_size(model, data.shape)
        noise_scale = default_noise_scale(model) if noise_scale is None else noise_scale
    lpips_fn, lpips_note = lpips
    controls = {f"static blurred {sigma:g} px": sigma for sigma in blur_px}
    per_clip: dict[str, dict[str, dict[str, float]]] = {
        m: {} for m in (("model",) if model else ()) + BASELINES + (CARRIED,) * carry + tuple(controls)}
    motion = {}
    for path in paths:
        clip = {k: v[:frames] if np.ndim(v) >= 1 else v for k, v in load_clip(path).items()}
        videos = baselines(clip) | {name: blurred(clip["static_rgb"], sigma) for name, sigma in controls.items()}
        if carry:
            if CARRY_STREAM not in clip:
                raise WorldModelError(f"{path}: no {CARRY_STREAM} (the decided carry); prepare the clips again with "
                                      "`h2r prepare --carry` (they need a scene depth), or evaluate with --no-carry")
            videos[CARRIED] = composite(clip[CARRY_STREAM], clip["robot_rgb"])
        if model is not None:
            conditions = {name: clip[CARRY_STREAM if carry and name == STATIC_STREAM else name]
                          for name in model.layout.required}
            videos = {"model": generate(model, conditions, clip["state"] if model.layout.uses_state else None,
                                        steps=steps, seed=seed, noise_scale=noise_scale), **videos}
        moving = clip_moving_mask(clip, _mask_robot(mask_dir, path.relative_to(clips_dir), clip, frames))
        motion[path.stem] = float(moving.mean())
        for method, video in videos.items():
            per_clip[method][path.stem] = clip_metrics(video, clip["video"], moving, lpips_fn)
        if on_clip:
            on_clip(path.stem, {"target": clip["video"], **videos}, moving)
    return _json_ready({
        "split": split, "clips": len(paths), "carry": carry, "seed": seed, "steps": steps, "noise_scale": noise_scale,
        "frames": frames,
        "mask_robot_from": str(mask_dir) if mask_dir else "the evaluated clips",
        "moving_threshold": MOVING_THRESHOLD, "robot_dilate_px": ROBOT_DILATE_PX, "psnr_cap_db": PSNR_CAP_DB,
        "lpips": lpips_note, "moving_fraction": motion,
        "clips_with_motion": sum(v > 0 for v in motion.values()),
        "methods": {m: {"mean": _means(scores), "clips": scores} for m, scores in per_clip.items()},
    })


def spread(paths: list[Path], count: int | None) -> list[Path]:
    """``count`` of ``paths`` at evenly spaced positions, first and last included (all when None or more)."""
    if count is None or count >= len(paths):
        return list(paths)
    if count < 1:
        raise WorldModelError(f"a subset of {count} clips is empty; ask for at least 1")
    return [paths[i] for i in np.linspace(0, len(paths) - 1, count).round().astype(int)]


def _mask_robot(mask_dir: str | os.PathLike | None, name: Path, clip: dict[str, np.ndarray],
                frames: int | None) -> np.ndarray | None:
    if mask_dir is None:
        return None
    path = Path(mask_dir) / name
    if not path.is_file():
        raise WorldModelError(f"{path}: no such clip; --mask-data must hold clips prepared from the same "
                              "episodes at the same size (e.g. with --signal logged)")
    robot_rgb = load_clip(path)["robot_rgb"][:frames]
    if robot_rgb.shape != clip["video"].shape:
        raise WorldModelError(f"{path}: robot_rgb is {robot_rgb.shape} but the evaluated clip is "
                              f"{clip['video'].shape}; prepare the mask clips with the same --frames and --size")
    return robot_rgb


def _check_size(model: nn.Module, shape: tuple[int, ...]) -> int:
    cfg = model.config
    t, h, w, _ = shape
    if (h, w) != (cfg.height, cfg.width) or t < cfg.frames:
        raise WorldModelError(f"clips are {t}x{h}x{w} (frames x height x width) but the checkpoint expects "
                              f"at least {cfg.frames}x{cfg.height}x{cfg.width}; prepare clips with "
                              f"--frames {cfg.frames} --size {cfg.height}x{cfg.width}")
    return cfg.frames


def _means(scores: dict[str, dict[str, float]]) -> dict[str, float]:
    means = {}
    for name in next(iter(scores.values())):
        values = np.array([s[name] for s in scores.values()])
        means[name] = float(np.nanmean(values)) if not np.isnan(values).all() else math.nan
    return means


def _json_ready(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, float) and math.isnan(obj):
        return None
    return obj


def frame_strip(videos: dict[str, np.ndarray], n_frames: int = 6) -> np.ndarray:
    """One row per video (in dict order) of ``n_frames`` evenly spaced frames: (rows*H, n*W, 3) uint8."""
    lengths = {len(v) for v in videos.values()}
    if len(lengths) != 1:
        raise WorldModelError(f"frame strip videos must have one length, got {sorted(lengths)}")
    index = np.linspace(0, lengths.pop() - 1, n_frames).round().astype(int)
    return np.concatenate([np.concatenate(list(np.asarray(v)[index]), axis=1) for v in videos.values()], axis=0)
