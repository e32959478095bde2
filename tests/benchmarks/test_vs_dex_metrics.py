"""benchmarks/vs_dex_retargeting: the human-motion metrics (correlation, closing onset, pinch and aperture)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("vs_dex", REPO / "benchmarks" / "vs_dex_retargeting.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # dex_retargeting is imported only by the functions that run it
    return module


def closing(shift: int = 0, frames: int = 81) -> np.ndarray:
    """An aperture (m) that opens from 0.10 to 0.15 by frame 20, holds, closes to 0.11 over frames 30-50 (+ shift)."""
    t = np.arange(frames, dtype=float)
    return np.interp(t, [0, 20, 30 + shift, 50 + shift, frames], [0.10, 0.15, 0.15, 0.11, 0.11])


def test_pearson_matches_numpy_and_is_zero_for_a_constant_signal(bench):
    a, b = np.random.default_rng(0).normal(size=(2, 50))
    centred = a - a.mean(), b - b.mean()
    r = centred[0] @ centred[1] / np.sqrt((centred[0] @ centred[0]) * (centred[1] @ centred[1]))
    assert bench.pearson(a, b) == pytest.approx(r, abs=1e-12)
    assert bench.pearson(a, np.full(50, 0.3)) == 0.0


def test_closing_onset_is_where_a_quarter_of_the_drop_is_done(bench):
    # peak 0.15 (first reached at frame 20), minimum 0.11 at frame 50: a quarter of the 0.04 drop at 0.14,
    # 10 / 40 of the way through the closing ramp of frames 30-50, i.e. frame 35
    onset, t_min, drop = bench.closing_onset(closing(), 80, 80)
    assert (onset, t_min) == (35, 50) and drop == pytest.approx(0.04)
    assert bench.closing_onset(np.linspace(0.1, 0.2, 30), 29, 29) is None  # it only opens


def test_onset_lag_counts_frames_the_robot_closes_late_and_misses(bench):
    human = closing()
    assert bench.onset_lag(2.0 * closing(shift=3), human, lift=52) == (True, 3)  # scale does not matter
    assert bench.onset_lag(closing(shift=-4), human, lift=None) == (True, -4)
    assert bench.onset_lag(np.full(81, 0.12), human, lift=52) == (True, None)  # the robot never closes
    assert bench.onset_lag(closing(), np.full(81, 0.12), lift=52) == (False, None)  # nor does the human


def test_pinch_and_aperture_of_known_fingertips(bench):
    tips = np.zeros((1, 4, 3))  # thumb, index, middle, ring
    tips[0, 0] = [0.0, 0.03, 0.1]
    tips[0, 1], tips[0, 2], tips[0, 3] = [0.0, 0.03, 0.14], [0.03, 0.03, 0.1], [0.0, 0.03, 0.05]
    pinch, aperture = bench.hand_signals(tips, thumb=0, index=1)
    assert pinch[0] == pytest.approx(0.04) and aperture[0] == pytest.approx((0.04 + 0.03 + 0.05) / 3)


def test_first_object_motion_is_the_first_frame_an_object_leaves_its_place(bench):
    poses = np.tile(np.eye(4), (10, 2, 1, 1))
    poses[6:, 1, 2, 3] = 0.002 * np.arange(1, 5)
    assert bench.first_object_motion(SimpleNamespace(T_world_object=poses)) == 6  # 2 mm (> 1 mm) from frame 6
    assert bench.first_object_motion(SimpleNamespace(T_world_object=poses[:6])) is None
