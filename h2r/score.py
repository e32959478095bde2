"""Scoring ``h2r convert`` against ground truth on simulated human clips (``h2r humansim``).

Each clip is retargeted, rendered and (with a model) sampled exactly as ``h2r convert`` does it, its ground
truth is rendered (``h2r.sim.ground_truth``), and every METHOD's video is scored against it:

* ``model``: the world model (``--model``, or the shipped ``checkpoints/default``), sampled as convert samples;
* ``static``: the hand-free static context repeated; ``composite``: the rendered robot over it;
* ``blur``: the static context under a Gaussian blur of standard deviation ``BLUR_PX[i]``; the summary's blur
  is the one with the best mean ``object_psnr`` over the whole set (``blur_px`` says which);
* ``overlay``: the Phantom / Masquerade edit (``h2r.overlay``).

Metrics (``worldmodel.metrics``): ``psnr`` and ``ssim`` over the whole clip; ``object_psnr`` over the pixels of
the objects that move in the clip (their ground-truth masks at frame t united with those at frame 0, ground-truth
robot pixels grown by 2 px excluded), undefined (null, left out of the means) on a clip in which no object moves;
``robot_psnr`` over the ground-truth robot pixels (null if the robot is never in view). The summary gives the
mean over clips of the per-clip values with a 95 % bootstrap interval that resamples clips, and the paired
model-minus-baseline differences likewise. ``grasp_replay`` replays each trajectory in physics
(``h2r.sim.grasp_replay``); clips in which the hand moves no object are left out of its success rate.

A two-arm robot (``--robot bimanual_panda_inspire``) scores two-hand clips (``h2r humansim --tasks bimanual_lift
handover``) the same way: both arms retargeted, rendered and put in the ground truth; the retargeting figures per
arm; no grasp replay (success None, with the reason, `h2r.sim.grasp_replay.NOT_FOR_TWO_ARMS`).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from h2r.errors import H2RError
from h2r.formats.scene_truth import load_scene_truth
from h2r.provenance import provenance
from h2r.robots import DEFAULT_ROBOT
from h2r.sim.grasp_replay import NO_MOVED_OBJECTS
from h2r.sim.ground_truth import GroundTruth

BLUR_PX = (0.5, 1.0, 2.0, 3.0, 4.0)  # standard deviations of the blurred-static control
METRICS = ("psnr", "ssim", "object_psnr", "robot_psnr")
BASELINES = ("static", "composite", "blur", "overlay")
STRIP_FRAMES = 5
BOOTSTRAP_DRAWS = 2000
AGGREGATE = ("mean over clips of the per-clip values (clips where the metric is defined); ci95: 95 % bootstrap "
             f"interval resampling clips ({BOOTSTRAP_DRAWS} draws, seed 0)")


@dataclass(frozen=True)
class ScoreConfig:
    """What to score with: the robot, the grasp terms (``--grasp``: on), the world model (None: no ``model``
    method) and its sampling (``carry``: from the decided carry, as ``h2r convert`` by default)."""

    robot: str = DEFAULT_ROBOT
    grasp: bool = False
    model: str | None = None
    steps: int | None = None
    seed: int = 0
    carry: bool = True


@dataclass(frozen=True, eq=False)
class ClipScore:
    """One clip's record (JSON-ready) and the frames of its strip rows (``STRIP_FRAMES`` each)."""

    record: dict[str, Any]
    strip: dict[str, np.ndarray]


def clip_paths(folders: list[str | os.PathLike], limit: int | None = None) -> list[Path]:
    """The ``.npz`` clips of ``folders`` (sorted per folder), the first ``limit`` of them when given."""
    paths = []
    for folder in map(Path, folders):
        if not folder.is_dir():
            raise H2RError(f"{folder}: not a folder; pass folders of simulated human clips (`h2r humansim -o DIR`)")
        found = sorted(folder.glob("*.npz"))
        if not found:
            raise H2RError(f"{folder}: no .npz clips in it; make some with `h2r humansim -o {folder}`")
        paths += found
    return paths[:limit] if limit is not None else paths


def check_inputs(folders: list[str | os.PathLike], cfg: ScoreConfig, limit: int | None = None) -> list[Path]:
    """Every check before any work: the clips (readable, with scene truth and RGB, one size, as many hands as the
    robot has arms), robot, model."""
    from h2r.pipeline import hands_for_robot, load_any_robot, load_input
    from worldmodel.checkpoint import read_meta

    if limit is not None and limit < 1:
        raise H2RError(f"--limit must be at least 1, got {limit}")
    robot = load_any_robot(cfg.robot)
    if cfg.model is not None:
        read_meta(cfg.model)
    paths = clip_paths(folders, limit)
    sizes: dict[tuple[int, int], Path] = {}
    for path in paths:
        _, clip = load_input(path)
        load_scene_truth(path, clip)
        hands_for_robot(clip, robot, source=path)
        if clip.rgb is None:
            raise H2RError(f"{path}: the clip has no rgb frames to score against")
        sizes.setdefault(clip.image_size, path)
    if len(sizes) > 1:
        listing = ", ".join(f"{p.name} {h}x{w}" for (h, w), p in sizes.items())
        raise H2RError(f"the clips have different image sizes ({listing}); score clips of one size at a time")
    return paths


def object_pixels(gt: GroundTruth, objects: np.ndarray) -> np.ndarray:
    """(T, H, W) bool: pixels of ``objects`` ((N,) bool) at frame t or at frame 0, less the robot's at t grown by
    ``ROBOT_DILATE_PX`` (its anti-aliased edge blends into the pixels around its segmentation)."""
    from render.static import dilate
    from worldmodel.metrics import ROBOT_DILATE_PX

    masks = gt.object_masks[:, objects].any(axis=1)  # (T, H, W)
    return (masks | masks[:1]) & ~dilate(gt.robot_mask, ROBOT_DILATE_PX)


def video_scores(video: np.ndarray, gt: GroundTruth, object_px: np.ndarray) -> dict[str, float]:
    """The METRICS of one (T, H, W, 3) video against the ground truth (NaN where a mask is empty)."""
    from worldmodel.metrics import psnr, ssim

    video = np.broadcast_to(video, gt.rgb.shape)
    return {"psnr": psnr(video, gt.rgb), "ssim": ssim(video, gt.rgb), "object_psnr": psnr(video, gt.rgb, object_px),
            "robot_psnr": psnr(video, gt.rgb, gt.robot_mask)}


def score_clip(path: str | os.PathLike, cfg: ScoreConfig) -> ClipScore:
    """Convert one clip as ``h2r convert`` does (the grasp terms on its objects unless ``cfg.grasp`` is False),
    render its ground truth, score every method, replay its grasp."""
    from h2r.overlay import overlay_video
    from h2r.pipeline import ConvertConfig, load_input, retarget_stage
    from h2r.sim.grasp_replay import replay_grasp
    from h2r.sim.ground_truth import render_ground_truth
    from h2r.stages.conditions import composite_video, render_stage
    from h2r.stages.generation import generate_stage
    from worldmodel.evaluate import blurred

    start = time.perf_counter()
    _, clip = load_input(path)
    truth = load_scene_truth(path, clip)
    convert_cfg = ConvertConfig(robot=cfg.robot, grasp=cfg.grasp, model=cfg.model, steps=cfg.steps, seed=cfg.seed,
                                carry=cfg.carry)
    trajectory, retarget_report = retarget_stage(clip, convert_cfg, source=path)
    bundle = render_stage(trajectory, clip)
    videos = {}
    if cfg.model is not None:
        videos["model"], _ = generate_stage(bundle, trajectory, clip, cfg.model, cfg.steps, cfg.seed,
                                            carry=convert_cfg.carry)
    videos.update(static=bundle.static_rgb, composite=composite_video(bundle), overlay=overlay_video(clip, bundle))
    gt = render_ground_truth(clip, truth, trajectory)
    object_px = object_pixels(gt, truth.moved)
    replay = replay_grasp(clip, truth, trajectory)
    frames = np.linspace(0, clip.num_frames - 1, STRIP_FRAMES).round().astype(int)
    static_frames = np.broadcast_to(bundle.static_rgb, gt.rgb.shape)[frames]
    record = {
        "clip": str(path), "task": truth.task, "frames": clip.num_frames,
        "moved_objects": [n for n, m in zip(truth.object_names, truth.moved) if m],
        "object_px": int(object_px.sum()), "robot_px": int(gt.robot_mask.sum()),
        "retarget": retarget_record(retarget_report),
        "methods": {name: video_scores(video, gt, object_px) for name, video in videos.items()},
        "blur": {f"{s:g}": video_scores(blurred(bundle.static_rgb, s), gt, object_px) for s in BLUR_PX},
        "grasp_replay": replay.to_json(), "seconds": round(time.perf_counter() - start, 2)}
    strip = {"human input": clip.rgb[frames], "ground truth": gt.rgb[frames],
             **{name: np.broadcast_to(v, gt.rgb.shape)[frames] for name, v in videos.items()},
             "static frames": static_frames}
    return ClipScore(record, strip)


def retarget_record(report: dict[str, Any]) -> dict[str, Any]:
    """The retargeting figures a clip's record keeps: mean wrist and fingertip errors (per arm for two arms,
    ``right/...``, ``left/...``) and why the grasp terms were on or off."""
    keys = ("wrist_pos_err_mm", "fingertip_err_mm")
    arms = {f"{side}/": report[side] for side in ("right", "left") if side in report.get("arms", {})} or {"": report}
    return {f"{prefix}{k}": arm[k]["mean"] for prefix, arm in arms.items() for k in keys if k in arm} | {
        "grasp": report["grasp"]["why"]}


def bootstrap_ci(values: np.ndarray, draws: int = BOOTSTRAP_DRAWS, seed: int = 0) -> tuple[float, float]:
    """95 % bootstrap interval of the mean of ``values`` (resampled with replacement, fixed seed)."""
    values = np.asarray(values, dtype=np.float64)
    if not len(values):
        return math.nan, math.nan
    means = values[np.random.default_rng(seed).integers(0, len(values), (draws, len(values)))].mean(axis=1)
    return float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))


def _mean_entry(values: list[float]) -> dict[str, Any]:
    finite = np.array([v for v in values if v is not None and np.isfinite(v)])
    return {"mean": float(finite.mean()) if len(finite) else math.nan, "ci95": bootstrap_ci(finite),
            "clips": len(finite)}


def _method_scores(records: list[dict], method: str, blur_px: str) -> list[dict[str, float]]:
    return [r["blur"][blur_px] if method == "blur" else r["methods"][method] for r in records]


def best_blur(records: list[dict]) -> tuple[str, str]:
    """(radius key, metric it was chosen by): the blur with the best mean object_psnr (psnr if none defined)."""
    def mean(sigma: str, metric: str) -> float:
        values = [r["blur"][sigma][metric] for r in records]
        finite = [v for v in values if np.isfinite(v)]
        return float(np.mean(finite)) if finite else -math.inf

    metric = "object_psnr" if any(np.isfinite(r["blur"][f"{BLUR_PX[0]:g}"]["object_psnr"]) for r in records) \
        else "psnr"
    return max((f"{s:g}" for s in BLUR_PX), key=lambda sigma: mean(sigma, metric)), metric


def summarise(records: list[dict]) -> dict[str, Any]:
    """The aggregate of the per-clip records: methods, model-minus-baseline differences, grasp replay."""
    blur_px, blur_by = best_blur(records)
    methods = [m for m in ("model", "static", "composite", "blur", "overlay") if m == "blur" or m in
               records[0]["methods"]]
    summary = {}
    for method in methods:
        scores = _method_scores(records, method, blur_px)
        summary[method] = {k: _mean_entry([s[k] for s in scores]) for k in METRICS} | {"clips": len(scores)}
    differences = {}
    if "model" in methods:
        model = _method_scores(records, "model", blur_px)
        for base in BASELINES:
            other = _method_scores(records, base, blur_px)
            for k in METRICS:
                differences[f"model - {base}: {k}"] = _mean_entry([a[k] - b[k] for a, b in zip(model, other)])
    replays = [r["grasp_replay"] for r in records]
    judged = [r for r in replays if r["success"] is not None]
    errors = np.array([e for r in judged for e in r["final_err_m"].values()])
    unjudged = [r["why"] for r in replays if r["success"] is None and r["why"] != NO_MOVED_OBJECTS]
    grasp = {"success_rate": float(np.mean([r["success"] for r in judged])) if judged else math.nan,
             "clips": len(judged), "clips_without_moved_objects": sum(r["why"] == NO_MOVED_OBJECTS for r in replays),
             "clips_not_replayed": len(unjudged), "why_not_replayed": sorted(set(unjudged)),
             "object_final_err_m": {"mean": float(errors.mean()) if len(errors) else math.nan,
                                    "p95": float(np.quantile(errors, 0.95)) if len(errors) else math.nan},
             "grasp_terms_on_clips": sum(r["retarget"]["grasp"].startswith("on") for r in records),
             "note": "clips in which the hand moves no object are left out of the rate; grasp_terms_on_clips: "
                     "clips retargeted with the grasp terms (`h2r.stages.retargeting.grasp_truth`)"}
    return {"summary": summary, "blur_px": float(blur_px), "blur_chosen_by": blur_by, "differences": differences,
            "grasp_replay": grasp}


def score(paths: list[Path], cfg: ScoreConfig, workers: int = 1,
          on_clip: Callable[[], None] | None = None) -> tuple[dict[str, Any], np.ndarray]:
    """Score ``paths`` (checked by `check_inputs`); returns the JSON-ready results and the frame strip
    (rows: human input, ground truth, each method; ``STRIP_FRAMES`` columns) of the clip with the most
    moving-object pixels."""
    from worldmodel.evaluate import blurred, frame_strip

    records: dict[Path, dict] = {}
    best: ClipScore | None = None

    def take(path: Path, result: ClipScore) -> None:
        nonlocal best
        records[path] = result.record
        if best is None or result.record["object_px"] > best.record["object_px"]:
            best = result
        if on_clip:
            on_clip()

    if workers <= 1:
        for path in paths:
            take(path, score_clip(path, cfg))
    else:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(score_clip, path, cfg): path for path in paths}
            for future in as_completed(futures):
                take(futures[future], future.result())
    ordered = [records[p] for p in paths]
    results = summarise(ordered)
    rows = {k: v for k, v in best.strip.items() if k != "static frames"}
    rows["blur"] = blurred(best.strip["static frames"], results["blur_px"])
    rows = {k: rows[k] for k in ("human input", "ground truth", "model", "static", "composite", "blur", "overlay")
            if k in rows}
    meta = {"robot": cfg.robot, "grasp": cfg.grasp, "model": cfg.model, "steps": cfg.steps, "seed": cfg.seed,
            "carry": cfg.carry,
            "aggregate": AGGREGATE,
            "strip": {"clip": best.record["clip"], "rows": list(rows)}, "provenance": provenance()}
    return json_ready({"clips": ordered, **results, **meta}), frame_strip(rows, STRIP_FRAMES)


def json_ready(obj: Any) -> Any:
    """``obj`` with NaN floats as None and tuples as lists (strict JSON)."""
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, float) and math.isnan(obj):
        return None
    return obj
