"""Models shared by the retargeting tests: example-robot-data URDFs and a tiny mimic finger."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

HERE = Path(__file__).parent


def robots_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data package (data only, no Python module)."""
    prefix = Path(pin.__file__).resolve()
    for parent in prefix.parents:
        candidate = parent / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if candidate.is_dir():
            return candidate
    pytest.skip("example-robot-data is not installed")


def load_urdf_model(name: str) -> pin.Model:
    paths = {
        "panda": robots_dir() / "panda_description/urdf/panda.urdf",
        "allegro": robots_dir() / "allegro_hand_description/urdf/allegro_right_hand.urdf",
        "mimic_finger": HERE / "mimic_finger.urdf",
    }
    return pin.buildModelFromUrdf(os.fspath(paths[name]), mimic=True)


def random_configurations(model: pin.Model, n: int, seed: int = 0) -> np.ndarray:
    """``(n, nq)`` configurations uniform within the joint limits (clipped to ±π where unbounded)."""
    lo = np.clip(model.lowerPositionLimit, -np.pi, np.pi)
    hi = np.clip(model.upperPositionLimit, -np.pi, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, model.nq))


@pytest.fixture
def urdf_model():
    """``name -> pinocchio.Model`` for "panda", "allegro" (right) or "mimic_finger"."""
    return load_urdf_model


@pytest.fixture
def random_qs():
    """``(model, n, seed) -> (n, nq)`` random configurations within limits."""
    return random_configurations
