"""Simulated episode datasets on disk: one lossless ``.npz`` per episode plus an mp4 preview, in parallel."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from h2r.errors import H2RError
from h2r.formats.video import write_mp4
from h2r.io import atomic_dir, load_npz, save_json, save_npz
from h2r.provenance import provenance
from h2r.robots.bimanual import BimanualRobot, load_any_robot
from h2r.sim.bimanual_episode import generate_bimanual_episode
from h2r.sim.episode import EpisodeConfig, generate_episode

INDEX_FILE = "episodes.json"


def episode_name(index: int) -> str:
    return f"episode_{index:06d}"


def save_preview(path: Path, arrays: dict[str, Any]) -> None:
    """An H.264 mp4 of all cameras side by side (for people; the npz is the data)."""
    frames = np.concatenate([arrays[f"{c}.rgb"] for c in arrays["cameras"]], axis=2)
    write_mp4(path, frames, float(arrays["fps"]))


def load_episode(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Load one episode ``.npz`` and check it has the contract's keys."""
    arrays = load_npz(path)
    missing = [k for k in ("actions", "q", "fps", "cameras", "joint_names", "robot") if k not in arrays]
    if missing:
        raise H2RError(f"{path}: not a robot episode (missing {', '.join(missing)}); make one with `h2r simdata`")
    return arrays


def episode_stats(arrays: dict[str, Any]) -> dict[str, Any]:
    """What an episode did to its objects (metres, from their first-frame poses): the highest lift of the task's
    object (of any object when the task handles none), the farthest table-plane shift of any object, and the
    frames in which the grasp weld held one."""
    p = np.asarray(arrays["T_world_object"])[:, :, :3, 3]  # (T, N, 3)
    lift = (p[:, :, 2] - p[0, :, 2]).max(axis=0)
    k = int(arrays.get("task_object", -1))
    return {"lift_m": float(lift[k] if k >= 0 else lift.max()),
            "shift_m": float(np.linalg.norm(p[:, :, :2] - p[0, :, :2], axis=-1).max()),
            "grasp_weld_frames": int(np.asarray(arrays["grasp_weld"]).any(axis=1).sum())}


def _make_episode(robot_name: str, seed: int, index: int, cfg: EpisodeConfig, out_dir: str) -> dict[str, Any]:
    robot = load_any_robot(robot_name)
    arrays = (generate_bimanual_episode if isinstance(robot, BimanualRobot) else generate_episode)(robot, seed, index,
                                                                                                   cfg)
    out = Path(out_dir)
    save_npz(out / f"{episode_name(index)}.npz", arrays)
    save_preview(out / f"{episode_name(index)}.mp4", arrays)
    return {"name": episode_name(index), "robot": str(arrays["robot"]), "task": str(arrays["task"]),
            "frames": len(arrays["actions"]), "contact_frames": int(np.sum(arrays["contact"])),
            **episode_stats(arrays), "text": str(arrays["text"])}


def robot_list(robots: str) -> list[str]:
    """Robot names (or YAML paths) of a comma-separated list; episode i uses robot ``i % len``."""
    names = [r.strip() for r in robots.split(",")]
    if not all(names):
        raise H2RError(f"--robot {robots!r}: an empty robot name; give names separated by commas (a,b,c)")
    return names


def generate_dataset(out_dir: str | os.PathLike, n_episodes: int, robots: str, seed: int = 0,
                     cfg: EpisodeConfig | None = None, workers: int = 1,
                     on_episode: Callable[[dict[str, Any]], None] | None = None,
                     overwrite: bool = False) -> list[dict[str, Any]]:
    """Write episodes ``0..n_episodes-1`` and an index (``episodes.json``) to ``out_dir``.

    ``robots``: one robot, or several separated by commas (a mixed dataset: episode i uses robot
    ``i % len``; each episode and index entry names its robot); a two-arm robot makes two-arm episodes
    (`h2r.sim.bimanual_episode`). Episode i depends only on (seed, i, cfg, its
    robot), whatever the number of workers. The folder appears only when complete (a non-empty ``out_dir``
    is an error unless ``overwrite``, which replaces it).
    """
    if n_episodes < 1:
        raise H2RError(f"--episodes must be at least 1 (got {n_episodes})")
    cfg = cfg or EpisodeConfig()
    names = robot_list(robots)
    for name in names:
        load_any_robot(name)  # fail fast on an unknown robot, before any worker starts
    results: list[dict[str, Any]] = []
    with atomic_dir(out_dir, overwrite) as out:
        jobs = [(names[i % len(names)], seed, i, cfg, str(out)) for i in range(n_episodes)]
        if workers <= 1:
            for job in jobs:
                results.append(_make_episode(*job))
                if on_episode:
                    on_episode(results[-1])
        else:
            with cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                for future in cf.as_completed([pool.submit(_make_episode, *job) for job in jobs]):
                    results.append(future.result())
                    if on_episode:
                        on_episode(results[-1])
        results.sort(key=lambda r: r["name"])
        save_json(out / INDEX_FILE, {"robot": ",".join(names), "robots": names, "seed": seed, "config": asdict(cfg),
                                     "episodes": results, "provenance": provenance()})
    return results
