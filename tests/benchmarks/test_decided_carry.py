"""benchmarks/decided_carry: an object the end effector touches and moves is carried with it, its place filled."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]


def _load():
    spec = importlib.util.spec_from_file_location("decided_carry", REPO / "benchmarks" / "decided_carry.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _red_row(frame: np.ndarray) -> float:
    """Mean row of the red object's pixels."""
    return float(np.argwhere((frame[..., 0] > 150) & (frame[..., 1] < 80))[:, 0].mean())


def test_a_touched_object_moves_with_the_end_effector_and_a_released_one_stays():
    dc = _load()
    frames, size = 12, 40
    static = np.full((size, size, 3), 200, np.uint8)
    static[::4] = 180  # a striped table: one fill from a seed on it covers it all
    static[14:20, 10:16] = (200, 30, 30)
    scene = np.full((size, size), 1.0, np.float32)
    scene[14:20, 10:16] = 0.95
    eef = np.zeros((frames, size, size), np.float32)
    for t in range(1, frames):  # touches the object's top at t = 1 and lifts it 3 px per frame until t = 4,
        lift = 3 * (min(t, 4) - 1)  # then lets go (drawn far nearer than the scene), and goes away from t = 9
        rows, cols = (slice(11 - lift, 14 - lift), slice(11, 15)) if t < 9 else (slice(0, 3), slice(30, 34))
        eef[t, rows, cols] = 0.96 if t <= 4 else 0.5
    out = dc.carry_video(static[None], scene[None], eef)
    assert (out[0] == static).all()
    assert _red_row(out[4]) == _red_row(static) - 9  # carried 9 px up with the end effector
    assert _red_row(out[11]) == _red_row(out[4])  # left where it was released
    assert not ((out[4][17:20, 10:16, 1] < 80).any())  # its old place shows no object
