"""MediaPipe Hands as a `HandDetector`, run by a separate Python environment.

``mediapipe==0.10.21`` is the last wheel that bundles the hand models (so it runs offline), and it
pins ``numpy<2`` and ``protobuf<5``, so it lives in its own environment and never constrains h2r's
install. ``./bootstrap.sh video`` makes it at ``.venv-mediapipe/`` in the repository root, where it is
found by itself; ``$H2R_MEDIAPIPE_PYTHON`` (an interpreter with mediapipe) takes precedence.

`MediaPipeDetector` hands the frames to ``mediapipe_worker.py`` (numpy + mediapipe only) in that
interpreter through temporary ``.npy``/``.npz`` files. ``python -m h2r.datasets.mediapipe_hands`` runs
it on one blank frame, a check of the set-up.

Handedness: the legacy ``mp.solutions.hands.Hands`` "determines handedness assuming the input image is
mirrored, i.e., taken with a front-facing/selfie camera" (its docstring, mediapipe/python/solutions/hands.py).
Videos here are not mirrored, so the worker reads MediaPipe's "Left" as the subject's right hand and "Right"
as the left; every side named here is the subject's own. The worker reports both hands from one pass over the
frames, so `MediaPipeDetector.both_hands` runs it once.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h2r.datasets.video import HandLandmarks
from h2r.errors import H2RError
from h2r.formats.hand_clip import SIDES
from h2r.io import load_npz

PYTHON_ENV = "H2R_MEDIAPIPE_PYTHON"
WORKER = Path(__file__).with_name("mediapipe_worker.py")
DEFAULT_PYTHON = Path(__file__).resolve().parents[2] / ".venv-mediapipe" / "bin" / "python"
SETUP_HINT = (f"run ./bootstrap.sh video (installs mediapipe==0.10.21 in its own venv at {DEFAULT_PYTHON.parents[1]}), "
              f"or set {PYTHON_ENV} to a Python that has mediapipe==0.10.21")


@dataclass(frozen=True)
class MediaPipeDetector:
    """Landmarks of one hand, or both, per frame from MediaPipe Hands (legacy solution, video mode); a
    `TwoHandDetector`."""

    python: str  # interpreter of the environment that has mediapipe installed
    min_confidence: float = 0.5
    timeout_s: float = 1800.0

    @classmethod
    def from_env(cls) -> MediaPipeDetector:
        """The detector whose interpreter ``$H2R_MEDIAPIPE_PYTHON`` names, else ``.venv-mediapipe``'s."""
        python = os.environ.get(PYTHON_ENV)
        if not python:
            if not DEFAULT_PYTHON.is_file():
                raise H2RError(f"no hand-landmark detector for videos: {SETUP_HINT}")
            return cls(python=str(DEFAULT_PYTHON))
        if not Path(python).expanduser().is_file():
            raise H2RError(f"{PYTHON_ENV}={python} is not a file; {SETUP_HINT}")
        return cls(python=str(Path(python).expanduser()))

    def __call__(self, rgb: np.ndarray, side: str) -> HandLandmarks:
        return self.both_hands(rgb)[side]

    def both_hands(self, rgb: np.ndarray) -> dict[str, HandLandmarks]:
        """``{side: landmarks}`` of the subject's right and left hands (NaN where unseen), from one worker run."""
        with tempfile.TemporaryDirectory(prefix="h2r-mediapipe-") as tmp:
            frames, result = Path(tmp) / "frames.npy", Path(tmp) / "landmarks.npz"
            np.save(frames, np.ascontiguousarray(rgb, dtype=np.uint8))
            try:
                done = subprocess.run([self.python, str(WORKER), str(frames), str(result), str(self.min_confidence)],
                                      capture_output=True, text=True, check=False, timeout=self.timeout_s)
            except (OSError, subprocess.TimeoutExpired) as exc:
                raise H2RError(f"MediaPipe worker did not run ({exc}); {SETUP_HINT}") from None
            if done.returncode != 0:
                last = (done.stderr.strip().splitlines() or ["no output"])[-1]
                raise H2RError(f"MediaPipe worker failed: {last}")
            arrays = load_npz(result)
        return {side: HandLandmarks(uv=arrays[f"uv_{side}"], relative_m=arrays[f"relative_m_{side}"])
                for side in SIDES}

if __name__ == "__main__":
    try:
        detector = MediaPipeDetector.from_env()
        detector(np.zeros((1, 64, 64, 3), np.uint8), "right")
    except H2RError as exc:
        raise SystemExit(f"error: {exc}") from None
    print(f"MediaPipe Hands runs ({detector.python}); convert a video: .venv/bin/h2r convert VIDEO.mp4 -o OUT_DIR")
