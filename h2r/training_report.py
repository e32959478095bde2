"""What ``h2r train`` writes beside the checkpoint: sample videos and the loss-curve picture."""

from __future__ import annotations

import json
import os
import shlex
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from h2r.conventions import FPS
from h2r.formats.video import write_mp4
from h2r.io import atomic_file
from h2r.provenance import code_version


def record_command(run_dir: str | os.PathLike) -> None:
    """Append this invocation (UTC time, code version, command line) to ``RUN_DIR/commands.txt``."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    world = os.environ.get("WORLD_SIZE", "1")
    with (run_dir / "commands.txt").open("a") as f:
        f.write(f"{stamp} [{code_version()}, {world} process(es)] h2r {shlex.join(sys.argv[1:])}\n")


def write_sample(run_dir: str | os.PathLike, step: int, generated: np.ndarray, target: np.ndarray,
                 fps: float = FPS) -> Path:
    """``samples/step_<N>.mp4``: generated | target side by side, upscaled 4x for viewing."""
    pair = np.concatenate([generated, target], axis=2)  # (T, H, 2W, 3)
    big = [cv2.resize(f, (f.shape[1] * 4, f.shape[0] * 4), interpolation=cv2.INTER_NEAREST) for f in pair]
    path = Path(run_dir) / "samples" / f"step_{step:07d}.mp4"
    write_mp4(path, big, fps)
    return path


def write_loss_curve(metrics_path: str | os.PathLike, png_path: str | os.PathLike) -> None:
    """Plot training (and held-out) loss against step, log scale; matplotlib when installed, else OpenCV."""
    records = [json.loads(line) for line in Path(metrics_path).read_text().splitlines() if line]
    train = np.array([(r["step"], r["loss"]) for r in records], dtype=float).reshape(-1, 2)
    held = np.array([(r["step"], r["heldout_loss"]) for r in records if "heldout_loss" in r],
                    dtype=float).reshape(-1, 2)
    if len(train) == 0:
        return
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        image = _draw_curves([(train, (200, 80, 30)), (held, (30, 120, 220))])
        with atomic_file(png_path, ".png") as tmp:
            cv2.imwrite(str(tmp), image[..., ::-1])
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(train[:, 0], train[:, 1], label="train")
    if len(held):
        ax.semilogy(held[:, 0], held[:, 1], "o-", label="held-out")
    ax.set_xlabel("step")
    ax.set_ylabel("flow loss")
    ax.legend()
    with atomic_file(png_path, ".png") as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def _draw_curves(series: list[tuple[np.ndarray, tuple[int, int, int]]], height: int = 400, width: int = 600,
                 margin: int = 40) -> np.ndarray:
    """An RGB (H, W, 3) plot of (step, loss) polylines on a log-loss axis."""
    image = np.full((height, width, 3), 255, np.uint8)
    points = np.concatenate([s for s, _ in series if len(s)])
    x0, x1 = points[:, 0].min(), max(points[:, 0].max(), points[:, 0].min() + 1)
    logs = np.log10(np.maximum(points[:, 1], 1e-8))
    y0, y1 = logs.min(), max(logs.max(), logs.min() + 1e-3)
    cv2.rectangle(image, (margin, margin // 2), (width - margin // 2, height - margin), (0, 0, 0), 1)
    for data, colour in series:
        if len(data) == 0:
            continue
        u = margin + (data[:, 0] - x0) / (x1 - x0) * (width - 1.5 * margin)
        v = height - margin - (np.log10(np.maximum(data[:, 1], 1e-8)) - y0) / (y1 - y0) * (height - 1.5 * margin)
        cv2.polylines(image, [np.stack([u, v], 1).astype(np.int32)], False, colour, 2)
    cv2.putText(image, f"log loss {10 ** y0:.3g} .. {10 ** y1:.3g}, step {x0:.0f} .. {x1:.0f}; "
                "orange train, blue held-out", (margin // 2, height - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.42,
                (0, 0, 0), 1)
    return image
