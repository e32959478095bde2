"""Generation: the world model's robot video from the conditions of one clip (`h2r.stages.conditions`)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from h2r.errors import H2RError
from h2r.formats.bimanual_trajectory import BimanualTrajectory
from h2r.formats.hand_clip import HandClip
from h2r.formats.streams import StreamsBundle
from h2r.formats.trajectory import Trajectory
from h2r.images import resize_frames
from h2r.robots import Robot
from h2r.robots.bimanual import BimanualRobot
from h2r.sampler import Sampler, local_sampler
from h2r.stages.carry import carry_bundle
from h2r.stages.conditions import bundle_conditions


def generate_stage(bundle: StreamsBundle, trajectory: Trajectory | BimanualTrajectory | None, clip: HandClip | None,
                   model_path: str | os.PathLike, steps: int | None = None, seed: int = 0,
                   sampler: Sampler | None = None, robot: Robot | BimanualRobot | None = None,
                   carry: bool = True) -> tuple[np.ndarray, dict[str, Any]]:
    """The world model's robot video (T, H, W, 3) at the bundle's size, and what was run.

    The model samples at its own training resolution from conditions built exactly as for training
    (`bundle_conditions`: the robot rendered at that size along ``trajectory``; ``clip``
    gives a moving camera's path); the result is resized to the bundle's size for viewing. ``sampler`` runs
    the model (default: `local_sampler`, which loads it in this process); ``robot`` is the trajectory's robot when
    the caller has it (default: looked up). ``carry``: the model's static context is the decided carry
    (`h2r.stages.carry`: the object the end effector lifts moved with it), not the scene as it was.
    """
    from worldmodel.checkpoint import read_meta  # torch: only when a model runs
    from worldmodel.config import model_config_from_dict
    from worldmodel.layouts import get_layout

    meta = read_meta(model_path)
    model_cfg = model_config_from_dict(meta["model"])
    uses_state = get_layout(model_cfg.layout).uses_state
    if trajectory is None and uses_state:
        raise H2RError(f"{model_path}: layout {model_cfg.layout!r} needs the robot trajectory, which was not given")
    if isinstance(trajectory, BimanualTrajectory) and uses_state:
        raise H2RError(f"{model_path}: layout {model_cfg.layout!r} conditions on one arm's state; a two-arm robot "
                       "needs a rendering-only model (mesh_depth, as checkpoints/default) or --no-generate")
    carried = None
    if carry:
        if trajectory is None:
            raise H2RError("the decided carry needs the trajectory the streams were rendered from; give it "
                           "(--trajectory), or turn the carry off (--no-carry)")
        bundle, carried = carry_bundle(bundle, trajectory, clip)
    T_world_cam = clip.T_world_cam if clip is not None and bundle.meta.get("camera") == "moving" else None
    conditions, state = bundle_conditions(bundle, model_cfg.height, model_cfg.width, trajectory, T_world_cam, robot)
    warnings = []
    if "scene_depth" in get_layout(model_cfg.layout).required and "scene_depth" not in conditions:
        conditions["scene_depth"] = np.zeros_like(conditions["static_rgb"])  # depth code 0: unknown everywhere
        warnings.append(f"no scene depth (a video without --depth): the model ({model_cfg.layout!r} layout) was given "
                        "an all-unknown scene depth, which it never saw in training; give --depth for a better video")
    sampled = (sampler or local_sampler(model_path))(conditions, state if uses_state else None, steps, seed)
    resized = resize_frames(sampled.video, *bundle.robot_rgb.shape[1:3], mode="cubic")
    info = {"model": str(model_path), "layout": model_cfg.layout, "native_size": [model_cfg.height, model_cfg.width],
            "steps": sampled.steps, "seed": seed, "train_step": meta.get("step"), "served": sampled.served,
            "carry": None if carried is None else carried.report(), "warnings": warnings}
    return resized, info
