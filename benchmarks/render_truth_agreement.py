"""How much of the simulated ground truth's robot the interface render explains, pixel for pixel.

For each `h2r simdata` episode, the robot is rendered (`h2r.stages.robot_rendering`, as `h2r prepare` renders it) at
its logged joint states, every 6th frame of the fixed camera, and compared with the episode's video on the pixels
where both the render and the ground truth's robot mask are drawn: the correlation of their grey levels, and the
contrast (grey-level standard deviation) that the best affine colour map of the render (3x4, least squares, one per
episode) keeps of the truth's. A model trained on a mean-squared error that relights the render by such a map can
draw the robot with no more contrast than that, whatever its size. Writes one JSON (default
``benchmarks/results/render_truth_agreement.json``)::

    python benchmarks/render_truth_agreement.py data/default_model/episodes [more episode folders] [--episodes 8] \\
        [--strip PNG]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from h2r.io import atomic_file, save_json
from h2r.robots.registry import load_robot
from h2r.stages.robot_rendering import render_robot_streams
from render import Camera
from worldmodel.evaluate import frame_strip

RESULTS = Path(__file__).resolve().parent / "results" / "render_truth_agreement.json"
EVERY = 6  # frames
CAMERA = "fixed"
STRIP_FRAMES = 4


def episode_paths(folder: Path) -> list[Path]:
    paths = sorted(folder.glob("episode_*.npz"))
    if not paths:
        raise SystemExit(f"{folder}: no episode_*.npz; make episodes with `h2r simdata`")
    return paths


def render_and_truth(path: Path) -> tuple[dict[str, str], np.ndarray, np.ndarray, np.ndarray]:
    """An episode's robot and name, and its robot render, video (T, H, W, 3) and robot mask (T, H, W) every EVERY
    frames of the fixed camera."""
    ep = np.load(path, allow_pickle=False)
    robot = load_robot(str(ep["robot"]))
    frames = np.arange(0, len(ep["q"]), EVERY)
    truth = ep[f"{CAMERA}.rgb"][frames]
    camera = Camera(ep[f"{CAMERA}.K"], *truth.shape[1:3])
    render = render_robot_streams(robot, ep["q"][frames], ep[f"{CAMERA}.T_cam_base"][0], camera).rgb
    return {"episode": path.stem, "robot": str(ep["robot"])}, render, truth, ep[f"{CAMERA}.robot_mask"][frames]


def episode_agreement(path: Path) -> dict[str, float | str]:
    names, render, truth, truth_mask = render_and_truth(path)
    render, truth = render.astype(np.float64), truth.astype(np.float64)
    both = (render.max(axis=-1) > 2) & truth_mask.astype(bool)
    grey_render, grey_truth = render.mean(axis=-1)[both], truth.mean(axis=-1)[both]
    design = np.column_stack([render[both], np.ones(both.sum())])
    fit, *_ = np.linalg.lstsq(design, truth[both], rcond=None)
    return names | {"pixels": int(both.sum()), "correlation": float(np.corrcoef(grey_render, grey_truth)[0, 1]),
                    "affine_contrast_ratio": float((design @ fit).mean(axis=-1).std() / grey_truth.std())}


def write_strip(folders: list[Path], png: Path) -> None:
    """The first episode of each folder: its render (once, from the first folder), then each folder's video."""
    rows = {}
    for folder in folders:
        _, render, truth, _ = render_and_truth(episode_paths(folder)[0])
        rows.setdefault("render", render)
        rows[str(folder)] = truth
    with atomic_file(png, ".png") as tmp:
        if not cv2.imwrite(str(tmp), frame_strip(rows, STRIP_FRAMES)[..., ::-1]):
            raise SystemExit(f"could not write {png}")
    print("wrote", png, "rows:", ", ".join(rows))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("episodes", nargs="+", type=Path, help="h2r simdata episode folders")
    p.add_argument("--episodes", dest="count", type=int, default=8, help="first N episodes of each (default 8)")
    p.add_argument("-o", "--output", type=Path, default=RESULTS)
    p.add_argument("--strip", type=Path, help="also write a PNG: the first episode's render and each folder's video")
    args = p.parse_args()
    results = {}
    for folder in args.episodes:
        rows = [episode_agreement(path) for path in episode_paths(folder)[:args.count]]
        for row in rows:
            print(folder, row, flush=True)
        results[str(folder)] = {
            "mean": {key: float(np.mean([r[key] for r in rows])) for key in ("correlation", "affine_contrast_ratio")},
            "episodes": rows}
        print(folder, "mean", results[str(folder)]["mean"], flush=True)
    save_json(args.output, {"every": EVERY, "camera": CAMERA, "folders": results})
    print("wrote", args.output)
    if args.strip:
        write_strip(args.episodes, args.strip)


if __name__ == "__main__":
    main()
