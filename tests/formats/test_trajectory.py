"""The trajectory format: round trip, report beside it, validation errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from h2r.errors import H2RError
from h2r.formats.trajectory import Trajectory, load_trajectory, report_path, save_trajectory


def trajectory() -> Trajectory:
    T_cam_base = np.eye(4)
    T_cam_base[:3, 3] = (0.1, 0.4, 1.0)
    return Trajectory(q=np.random.default_rng(0).normal(size=(5, 3)), joint_names=("a", "b", "c"), fps=16.0,
                      robot="panda_inspire", T_cam_base=T_cam_base)


def test_round_trip_and_report_beside(tmp_path):
    path = tmp_path / "traj.npz"
    original = trajectory()
    save_trajectory(path, original, {"frames": 5})
    loaded = load_trajectory(path)
    assert np.array_equal(loaded.q, original.q) and loaded.joint_names == ("a", "b", "c")
    assert loaded.fps == 16.0 and loaded.robot == "panda_inspire"
    assert np.array_equal(loaded.T_cam_base, original.T_cam_base)
    assert json.loads(report_path(path).read_text()) == {"frames": 5}
    assert report_path(path).name == "traj.report.json"


def test_invalid_trajectories_are_one_line_errors(tmp_path):
    with pytest.raises(H2RError, match="shape"):
        Trajectory(q=np.zeros((5, 2)), joint_names=("a", "b", "c"), fps=16.0, robot="r", T_cam_base=np.eye(4))
    with pytest.raises(H2RError, match="fps"):
        Trajectory(q=np.zeros((5, 3)), joint_names=("a", "b", "c"), fps=0.0, robot="r", T_cam_base=np.eye(4))
    path = tmp_path / "other.npz"
    np.savez(path, q=np.zeros((2, 2)))
    with pytest.raises(H2RError, match="missing"):
        load_trajectory(path)
