"""Batch conversion throughput: clips per minute with 1 and 2 local workers (streams only), and the speed-up.

Small clips cut from the shipped example (``--clips`` of ``--frames`` frames at ``--size``) go through
``h2r.batch.run_batch`` with the local engine (spawn pool, one worker process per slot), into a fresh
folder per run, so the timing includes the workers' start-up. The load average of the machine before and
after each run is recorded: on a shared machine a busy neighbour lowers the 2-worker ratio. Writes
``benchmarks/results/batch_speed.json``.

    python benchmarks/batch_speed.py [--clips 6] [--frames 9] [--size 96x128]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2
import numpy as np

from h2r.batch import discover, run_batch
from h2r.cli._common import parse_size
from h2r.formats.hand_clip import HandClip, load_hand_clip, save_hand_clip
from h2r.pipeline import ConvertConfig

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "hand_clip.npz"
RESULTS = Path(__file__).parent / "results" / "batch_speed.json"


def write_clips(folder: Path, count: int, frames: int, size: tuple[int, int]) -> None:
    """``count`` clips of ``frames`` frames from successive parts of the example, resized to ``size``."""
    clip, (H, W) = load_hand_clip(EXAMPLE), size
    K = np.diag([W / clip.image_size[1], H / clip.image_size[0], 1.0]) @ clip.K
    for i in range(count):
        start = (i * frames) % max(1, clip.num_frames - frames)
        part = slice(start, start + frames)

        def resize(images: np.ndarray, interpolation: int) -> np.ndarray:
            return np.stack([cv2.resize(f, (W, H), interpolation=interpolation) for f in images])

        save_hand_clip(folder / f"clip_{i}.npz", HandClip(
            keypoints=clip.keypoints[part], fps=clip.fps, K=K, image_size=size,
            rgb=resize(clip.rgb[part], cv2.INTER_AREA), depth=resize(clip.depth[part], cv2.INTER_NEAREST),
            hand_mask=resize(clip.hand_mask[part].astype(np.uint8), cv2.INTER_NEAREST).astype(bool),
            side=clip.side, text=clip.text))


def timed_batch(clips_dir: Path, out_dir: Path, workers: int) -> dict:
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    summary = run_batch(discover([clips_dir]), out_dir, ConvertConfig(generate=False), workers=workers)
    seconds = time.perf_counter() - start
    if summary.failed:
        raise SystemExit(f"{summary.failed} clips failed; see {out_dir}/manifest.jsonl")
    return {"workers": workers, "clips": summary.done, "seconds": round(seconds, 2),
            "clips_per_min": round(60 * summary.done / seconds, 2), "load_avg_1min_before": load_before,
            "load_avg_1min_after": os.getloadavg()[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=6)
    parser.add_argument("--frames", type=int, default=9)
    parser.add_argument("--size", type=parse_size, default=(96, 128))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        clips_dir = Path(tmp) / "clips"
        clips_dir.mkdir()
        write_clips(clips_dir, args.clips, args.frames, args.size)
        runs = [timed_batch(clips_dir, Path(tmp) / f"out_{n}", n) for n in (1, 2)]
    ratio = runs[1]["clips_per_min"] / runs[0]["clips_per_min"]
    print(f"{args.clips} clips x {args.frames} frames at {args.size[0]}x{args.size[1]}, streams only, "
          f"{os.cpu_count()} CPUs")
    print(f"{'workers':>8} {'seconds':>8} {'clips/min':>10} {'load before':>12} {'load after':>11}")
    for run in runs:
        print(f"{run['workers']:>8} {run['seconds']:>8.1f} {run['clips_per_min']:>10.2f} "
              f"{run['load_avg_1min_before']:>12.2f} {run['load_avg_1min_after']:>11.2f}")
    print(f"speed-up 2 vs 1 worker: {ratio:.2f}x")
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps({"clips": args.clips, "frames": args.frames, "size": list(args.size),
                                   "cpu_count": os.cpu_count(), "runs": runs, "speedup_2_vs_1": round(ratio, 3),
                                   "note": "wall time includes spawning the worker processes; the machine is "
                                           "shared, see the load averages"}, indent=2) + "\n")


if __name__ == "__main__":
    main()
