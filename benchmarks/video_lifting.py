"""Video loader accuracy on the example clip: MediaPipe Hands landmarks lifted with depth vs a hand-size prior.

The example clip's RGB goes through H.264 (as a user's video would) and MediaPipe Hands 0.10.21 in
its own interpreter (``$H2R_MEDIAPIPE_PYTHON``, see ``h2r.datasets.mediapipe_hands``); its depth goes
in as 16-bit millimetre PNGs. Errors are against the clip's exact keypoints, on frames where the
hand was detected. Writes ``benchmarks/results/video_lifting.json``.

    H2R_MEDIAPIPE_PYTHON=~/.h2r-mediapipe/bin/python python benchmarks/video_lifting.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import cv2
import imageio.v2 as imageio
import numpy as np

from h2r.datasets.mediapipe_hands import MediaPipeDetector
from h2r.datasets.video import load_video
from h2r.formats.hand_clip import load_hand_clip
from h2r.io import save_json

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "video_lifting.json"


def _pixels(points: np.ndarray, K: np.ndarray) -> np.ndarray:
    return points[..., :2] / points[..., 2:] * [K[0, 0], K[1, 1]] + K[:2, 2]


def main() -> None:
    clip = load_hand_clip(ROOT / "examples" / "hand_clip.npz")
    detector = MediaPipeDetector.from_env()
    results = {"clip": "examples/hand_clip.npz", "frames": clip.num_frames, "size": list(clip.image_size)}
    with tempfile.TemporaryDirectory() as tmp:
        video, depth_dir = Path(tmp) / "hand.mp4", Path(tmp) / "depth"
        imageio.mimwrite(str(video), list(clip.rgb), fps=clip.fps, codec="libx264", quality=9, macro_block_size=8)
        depth_dir.mkdir()
        for t, depth_m in enumerate(clip.depth):
            cv2.imwrite(str(depth_dir / f"{t:04d}.png"), np.rint(depth_m * 1000).astype(np.uint16))
        for name, depth in (("hand_size_prior", None), ("depth", depth_dir)):
            start = time.perf_counter()
            lifted = load_video(video, detector, depth_dir=depth, K=clip.K, side=clip.side)
            seconds = time.perf_counter() - start
            seen = lifted.visible
            error_px = np.linalg.norm(_pixels(lifted.keypoints[seen], clip.K) - _pixels(clip.keypoints[seen], clip.K),
                                      axis=-1)
            error_m = np.linalg.norm(lifted.keypoints[seen] - clip.keypoints[seen], axis=-1)
            results[name] = {"detected_frames": int(seen.sum()), "median_error_px": float(np.median(error_px)),
                             "median_error_m": float(np.median(error_m)),
                             "median_wrist_depth_error_m": float(np.median(np.abs(
                                 lifted.keypoints[seen, 0, 2] - clip.keypoints[seen, 0, 2]))),
                             "seconds": seconds}
    prior, depth = results["hand_size_prior"], results["depth"]
    print(f"{'':28}{'prior':>10}{'depth':>10}")
    for key in ("detected_frames", "median_error_px", "median_error_m", "median_wrist_depth_error_m", "seconds"):
        print(f"{key:28}{prior[key]:10.3f}{depth[key]:10.3f}")
    print(f"3D error ratio prior/depth: {prior['median_error_m'] / depth['median_error_m']:.1f}x")
    save_json(RESULTS, results)


if __name__ == "__main__":
    main()
