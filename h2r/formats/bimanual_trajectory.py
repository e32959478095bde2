"""A two-arm robot's trajectory: one `Trajectory` per arm, each with its own base pose, in one file.

``.npz`` (no pickled objects), a trajectory file (`h2r.formats.trajectory`) of the pair plus the left base:
``q`` (T, nq_right + nq_left) the right arm's joints then the left arm's, ``joint_names`` prefixed ``right/`` and
``left/``, ``fps``, ``robot`` (the pair's name), ``T_cam_base`` the right arm's base, ``T_cam_base_left`` (4, 4) the
left arm's, and ``arm_robots`` (2,) unicode, the two arms' robot names (right, left). Base poses are in the camera
of the clip's first frame, as for one arm. `load_any_trajectory` reads either kind of file, telling them apart by
those two keys; `save_any_trajectory` writes either kind.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from h2r.errors import H2RError
from h2r.formats.trajectory import Trajectory, load_trajectory, save_trajectory, write_trajectory_file
from h2r.io import load_npz

SIDES = ("right", "left")
KEYS = ("q", "joint_names", "fps", "robot", "T_cam_base", "T_cam_base_left", "arm_robots")
TWO_ARM_KEYS = ("T_cam_base_left", "arm_robots")  # what only a two-arm file has


@dataclass(frozen=True, eq=False)
class BimanualTrajectory:
    """Both arms' trajectories (same frames and fps) and the pair's robot name."""

    robot: str
    right: Trajectory
    left: Trajectory

    def __post_init__(self) -> None:
        if len(self.right.q) != len(self.left.q) or self.right.fps != self.left.fps:
            raise H2RError(f"the arms' trajectories differ in length or rate ({len(self.right.q)} frames at "
                           f"{self.right.fps:g} fps, {len(self.left.q)} at {self.left.fps:g}); retarget both together")

    @property
    def arms(self) -> dict[str, Trajectory]:
        return {"right": self.right, "left": self.left}

    @property
    def fps(self) -> float:
        return self.right.fps

    @property
    def q(self) -> np.ndarray:
        """(T, nq_right + nq_left)."""
        return np.concatenate([self.right.q, self.left.q], axis=1)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(f"{side}/{name}" for side, arm in self.arms.items() for name in arm.joint_names)


AnyTrajectory = Trajectory | BimanualTrajectory


def save_bimanual_trajectory(path: str | os.PathLike, trajectory: BimanualTrajectory, report: dict | None = None,
                             report_file: str | os.PathLike | None = None) -> None:
    """Write the pair's trajectory atomically, and the report (if any) to ``report_file`` or beside it."""
    write_trajectory_file(path, {"q": trajectory.q, "joint_names": np.array(trajectory.joint_names, dtype=str),
                                 "fps": np.float64(trajectory.fps), "robot": np.array(trajectory.robot),
                                 "T_cam_base": trajectory.right.T_cam_base,
                                 "T_cam_base_left": trajectory.left.T_cam_base,
                                 "arm_robots": np.array([trajectory.right.robot, trajectory.left.robot])},
                          report, report_file)


def load_bimanual_trajectory(path: str | os.PathLike) -> BimanualTrajectory:
    """Read and validate a two-arm trajectory file (one-line ``H2RError`` on problems)."""
    data = load_npz(path)
    missing = [k for k in KEYS if k not in data]
    if missing:
        raise H2RError(f"{path}: not a two-arm trajectory file (missing {', '.join(missing)})")
    names = [str(n) for n in data["joint_names"].tolist()]
    arm_robots = [str(r) for r in data["arm_robots"].tolist()]
    split = sum(n.startswith("right/") for n in names)
    if len(arm_robots) != 2 or names[:split] != [n for n in names if n.startswith("right/")] or not all(
            n.startswith("left/") for n in names[split:]):
        raise H2RError(f"{path}: joint_names must be the right arm's (right/...) then the left arm's (left/...)")
    q = np.asarray(data["q"])
    try:
        arms = [Trajectory(q=q[:, cut], joint_names=tuple(n.split("/", 1)[1] for n in names[cut]),
                           fps=float(data["fps"]), robot=robot, T_cam_base=T)
                for cut, robot, T in ((slice(0, split), arm_robots[0], data["T_cam_base"]),
                                      (slice(split, None), arm_robots[1], data["T_cam_base_left"]))]
        return BimanualTrajectory(str(data["robot"]), *arms)
    except (H2RError, IndexError) as exc:
        raise H2RError(f"{path}: {exc}") from None


def save_any_trajectory(path: str | os.PathLike, trajectory: AnyTrajectory, report: dict | None = None,
                        report_file: str | os.PathLike | None = None) -> None:
    """`save_bimanual_trajectory` for two arms, else `h2r.formats.trajectory.save_trajectory`."""
    save = save_bimanual_trajectory if isinstance(trajectory, BimanualTrajectory) else save_trajectory
    save(path, trajectory, report, report_file)


def load_any_trajectory(path: str | os.PathLike) -> AnyTrajectory:
    """A one-arm or a two-arm trajectory file, whichever it is (a two-arm file has ``T_cam_base_left`` or
    ``arm_robots``)."""
    two_arms = bool(load_npz(path, only=TWO_ARM_KEYS))
    return (load_bimanual_trajectory if two_arms else load_trajectory)(path)
