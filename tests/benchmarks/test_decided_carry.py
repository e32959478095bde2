"""benchmarks/decided_carry: an object the end effector lifts is carried with it until put down; one it only
brushes stays put."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
FRAMES, SIZE = 12, 40


def _load():
    spec = importlib.util.spec_from_file_location("decided_carry", REPO / "benchmarks" / "decided_carry.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _scene() -> tuple[np.ndarray, np.ndarray]:
    static = np.full((SIZE, SIZE, 3), 200, np.uint8)
    static[::4] = 180  # a striped table: one fill from a seed on it covers it all
    static[14:20, 10:16] = (200, 30, 30)
    scene = np.full((SIZE, SIZE), 1.0, np.float32)
    scene[14:20, 10:16] = 0.95
    return static, scene


def _red_row(frame: np.ndarray) -> float:
    """Mean row of the red object's pixels."""
    return float(np.argwhere((frame[..., 0] > 150) & (frame[..., 1] < 80))[:, 0].mean())


def test_a_lifted_object_moves_with_the_end_effector_until_put_down():
    dc = _load()
    static, scene = _scene()
    eef, height = np.zeros((FRAMES, SIZE, SIZE), np.float32), np.zeros(FRAMES)
    for t in range(1, FRAMES):  # touches the object's top at t = 1, lifts it 3 px (2 cm) per frame until t = 4,
        lift = 3 * (min(t, 4) - 1)  # puts it down at t = 5 (back to the grasp height), then goes away from t = 9
        rows, cols = (slice(11 - lift, 14 - lift), slice(11, 15)) if t < 9 else (slice(0, 3), slice(30, 34))
        eef[t, rows, cols] = 0.96 if t <= 4 else 0.5
        height[t] = 0.02 * (min(t, 4) - 1) if t <= 4 else 0.2 * (t >= 9)
    out = dc.carry_video(static[None], scene[None], eef, height)
    assert (out[0] == static).all()
    assert _red_row(out[4]) == _red_row(static) - 9  # carried 9 px up with the end effector
    assert _red_row(out[11]) == _red_row(out[4])  # left where it was put down
    assert not (out[4][17:20, 10:16, 1] < 80).any()  # its old place shows no object


def test_an_object_touched_but_not_lifted_stays_put():
    dc = _load()
    static, scene = _scene()
    eef, height = np.zeros((FRAMES, SIZE, SIZE), np.float32), np.zeros(FRAMES)
    for t in range(1, 4):  # touches the object's side and slides 2 px per frame, at one height, then leaves
        eef[t, 15:19, 7 + 2 * t:10 + 2 * t] = 0.96
    out = dc.carry_video(static[None], scene[None], eef, height)
    assert (out == static).all()
