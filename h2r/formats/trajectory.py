"""The robot trajectory file: joint positions over time, the robot, and where its base stands.

``.npz`` (no pickled objects): ``q`` (T, nq) float64 in ``joint_names`` order (rad or m), ``joint_names``
(nq,) unicode, ``fps`` 0-d float, ``robot`` 0-d unicode (a registry name or a robot YAML path),
``T_cam_base`` (4, 4) float64 (robot base in the OpenCV camera frame of the clip's first frame; with a
moving camera the base stays fixed in the world). The retargeting report is a JSON
file beside it (see :func:`report_path`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h2r.errors import H2RError
from h2r.io import load_npz, save_json, save_npz

KEYS = ("q", "joint_names", "fps", "robot", "T_cam_base")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A validated robot trajectory."""

    q: np.ndarray  # (T, nq)
    joint_names: tuple[str, ...]
    fps: float
    robot: str
    T_cam_base: np.ndarray  # (4, 4)

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=np.float64)
        names = tuple(str(n) for n in np.asarray(self.joint_names).reshape(-1))
        if q.ndim != 2 or q.shape[1] != len(names) or not len(q):
            raise H2RError(f"trajectory q has shape {q.shape}; expected (T >= 1, {len(names)}) for its joint names")
        if not np.isfinite(q).all():
            raise H2RError("trajectory q has non-finite values")
        T_cam_base = np.asarray(self.T_cam_base, dtype=np.float64)
        if T_cam_base.shape != (4, 4) or not np.isfinite(T_cam_base).all():
            raise H2RError(f"trajectory T_cam_base has shape {T_cam_base.shape}; expected a finite (4, 4) pose")
        fps = float(self.fps)
        if not fps > 0:
            raise H2RError(f"trajectory fps is {fps}; it must be positive")
        for name, value in (("q", q), ("joint_names", names), ("fps", fps), ("robot", str(self.robot)),
                            ("T_cam_base", T_cam_base)):
            object.__setattr__(self, name, value)


def report_path(trajectory_path: str | os.PathLike) -> Path:
    """Where the report of a trajectory file goes by default: ``TRAJ.npz`` → ``TRAJ.report.json``."""
    path = Path(trajectory_path)
    return path.with_name(path.stem + ".report.json")


def save_trajectory(path: str | os.PathLike, trajectory: Trajectory, report: dict | None = None,
                    report_file: str | os.PathLike | None = None) -> None:
    """Write the trajectory atomically, and the report (if any) to ``report_file`` or beside it."""
    write_trajectory_file(path, {"q": trajectory.q, "joint_names": np.array(trajectory.joint_names, dtype=str),
                                 "fps": np.float64(trajectory.fps), "robot": np.array(trajectory.robot),
                                 "T_cam_base": trajectory.T_cam_base}, report, report_file)


def write_trajectory_file(path: str | os.PathLike, arrays: dict[str, np.ndarray], report: dict | None = None,
                          report_file: str | os.PathLike | None = None) -> None:
    """Write ``arrays`` atomically to ``path``, and the report (if any) to ``report_file`` or beside it."""
    save_npz(path, arrays)
    if report is not None:
        save_json(report_file or report_path(path), report)


def load_trajectory(path: str | os.PathLike) -> Trajectory:
    """Read and validate a trajectory file (one-line ``H2RError`` on problems)."""
    data = load_npz(path)
    missing = [k for k in KEYS if k not in data]
    if missing:
        raise H2RError(f"{path}: not a trajectory file (missing {', '.join(missing)})")
    try:
        return Trajectory(q=data["q"], joint_names=tuple(data["joint_names"].tolist()), fps=float(data["fps"]),
                          robot=str(data["robot"]), T_cam_base=data["T_cam_base"])
    except H2RError as exc:
        raise H2RError(f"{path}: {exc}") from None
