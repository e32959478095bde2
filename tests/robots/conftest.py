"""Shared helpers for the robot tests."""

from __future__ import annotations

import numpy as np
import pytest

from h2r.robots import load_robot, robot_names

ROBOTS = robot_names()


def random_q(robot, n: int, seed: int = 0) -> np.ndarray:
    """(n, nq) configurations uniform within the joint limits."""
    return np.random.default_rng(seed).uniform(robot.q_lower, robot.q_upper, size=(n, robot.nq))


@pytest.fixture(params=ROBOTS)
def robot(request):
    return load_robot(request.param)
