"""Scripted table-top tasks (push, pick-and-place, reach, failed grasp) as joint-target sequences."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from h2r.errors import H2RError
from h2r.sim.ik import GripIK, top_down_pose
from h2r.sim.scene import SceneLayout, SceneObject

TASKS = ("push", "pick_place", "reach", "failed_grasp")
HOME_GRIP_M = np.array([0.42, 0.0, 0.32])
HOME_YAW = math.pi / 2  # closing axis along world y: the wrist joint sits mid-range on a Panda


@dataclass(frozen=True)
class Waypoint:
    """Reach grasp-point position ``pos_m`` (base frame) with gripper closure ``grip`` (0 open, 1 closed)."""

    pos_m: tuple[float, float, float]
    grip: float
    duration_s: float


@dataclass(frozen=True)
class ScriptedTask:
    name: str
    text: str
    yaw: float
    waypoints: tuple[Waypoint, ...]


def _wp(p: Any, grip: float, duration_s: float) -> Waypoint:
    return Waypoint(tuple(float(v) for v in p), grip, duration_s)


def _grasp_height(obj: SceneObject) -> float:
    return max(obj.pos_m[2], 0.022)


def _wrap_half_turn(angle: float) -> float:
    """The equivalent angle within a quarter turn of ``HOME_YAW`` (a two-finger grip is symmetric under a half turn)."""
    return (angle - HOME_YAW + math.pi / 2) % math.pi - math.pi / 2 + HOME_YAW


def _grip_yaw(obj: SceneObject) -> float:
    """Closing-axis yaw across the narrower side of a box; ``HOME_YAW`` for round objects."""
    if obj.shape != "box":
        return HOME_YAW
    return _wrap_half_turn(obj.yaw + (math.pi / 2 if obj.half_size_m[0] > obj.half_size_m[1] else 0.0))


def _free_xy(rng: np.random.Generator, layout: SceneLayout, avoid: SceneObject | None) -> np.ndarray:
    for _ in range(200):
        xy = np.array([rng.uniform(0.38, 0.62), rng.uniform(-0.22, 0.22)])
        if all(np.linalg.norm(xy - np.asarray(o.pos_m[:2])) > 0.1 for o in layout.objects if o is not avoid):
            return xy
    return np.array([0.5, 0.0])


def script_task(name: str, layout: SceneLayout, rng: np.random.Generator) -> ScriptedTask:
    """Waypoints of task ``name`` on a random object of ``layout``."""
    stable = [o for o in layout.objects if o.shape != "sphere"] if name == "push" else []
    candidates = stable or list(layout.objects)  # a pushed sphere rolls off the table
    obj = candidates[int(rng.integers(len(candidates)))]
    c = np.asarray(obj.pos_m)
    up = np.array([0.0, 0.0, 0.12])
    yaw = _grip_yaw(obj)
    z = _grasp_height(obj)
    if name == "reach":
        target = np.r_[_free_xy(rng, layout, None), rng.uniform(0.18, 0.3)]
        return ScriptedTask(name, "reach above the table", HOME_YAW,
                            (_wp(target, 0.0, 1.6), _wp(target, 0.0, 0.8), _wp(HOME_GRIP_M, 0.0, 1.6)))
    if name == "push":
        d = np.array([math.cos(a := rng.uniform(-math.pi, math.pi)), math.sin(a), 0.0])
        start = c - d * (max(obj.half_size_m[:2]) + 0.05)
        start[2] = z
        end = c + d * 0.08
        end[2] = z
        yaw = _wrap_half_turn(a + math.pi / 2)
        return ScriptedTask(name, f"push the {obj.colour} {obj.shape}", yaw,
                            (_wp(start + up, 1.0, 1.5), _wp(start, 1.0, 0.8), _wp(end, 1.0, 1.2),
                             _wp(end + up, 1.0, 0.7)))
    if name in ("pick_place", "failed_grasp"):
        grasp = np.r_[c[:2], z]
        if name == "failed_grasp":
            side = np.array([-math.sin(yaw), math.cos(yaw), 0.0]) * (1 if rng.random() < 0.5 else -1)
            grasp = grasp + side * (max(obj.half_size_m[:2]) + 0.035)
        place = np.r_[_free_xy(rng, layout, obj), z + 0.005]
        text = f"pick up the {obj.colour} {obj.shape} and place it elsewhere"
        return ScriptedTask(name, text if name == "pick_place" else f"try to grasp the {obj.colour} {obj.shape}",
                            yaw, (_wp(grasp + up, 0.0, 1.4), _wp(grasp, 0.0, 0.8), _wp(grasp, 1.0, 0.5),
                                  _wp(grasp + 1.2 * up, 1.0, 0.8), _wp(place + up, 1.0, 1.0),
                                  _wp(place, 1.0, 0.6), _wp(place, 0.0, 0.4), _wp(place + up, 0.0, 0.6)))
    raise H2RError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")


def _min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


class TaskScripter:
    """Turns scripted tasks into joint-position targets for one robot (arm joints then hand joints)."""

    def __init__(self, robot: Any):
        self.robot = robot
        self.arm_dof = len(robot.arm_joints)
        self.ik = GripIK(robot.model, robot.ee_frame, robot.fingertip_frames, self.arm_dof)
        lo, hi = np.asarray(robot.q_lower, float), np.asarray(robot.q_upper, float)
        mid = 0.5 * (lo + hi)
        self.hand_open, self.hand_closed = self._hand_extremes(mid, lo, hi)
        tips = self.ik.tip_positions_ee(self._with_hand(mid, self.hand_open))
        self.approach_ee = np.array([0.0, 0.0, 1.0])  # palm convention: ee z = wrist -> fingers
        self.closing_ee = tips[-1] - tips[0]
        seed = self._with_hand(mid, self.hand_open)
        self.home, err = self.ik.solve(top_down_pose(HOME_GRIP_M, HOME_YAW, self.closing_ee, self.approach_ee), seed)
        if err > 1e-3:
            raise H2RError(f"robot {robot.name!r}: cannot reach the home pose above the table (IK error {err:.3g})")

    def _with_hand(self, q: np.ndarray, hand: np.ndarray) -> np.ndarray:
        q = q.copy()
        q[self.arm_dof:] = hand
        return q

    def _hand_extremes(self, mid: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(open, closed) hand joint values: the limit set with the larger / smaller fingertip spread."""
        spreads = []
        for hand in (lo[self.arm_dof:], hi[self.arm_dof:]):
            tips = self.ik.tip_positions_ee(self._with_hand(mid, hand))
            spreads.append(float(np.linalg.norm(tips[-1] - tips[0])))
        ends = (lo[self.arm_dof:], hi[self.arm_dof:])
        return (ends[1], ends[0]) if spreads[1] > spreads[0] else (ends[0], ends[1])

    def actions(self, task: ScriptedTask, fps: float, n_frames: int, speed: float = 1.0) -> np.ndarray:
        """Joint targets (n_frames, nq) at ``fps``: min-jerk joint-space segments, then a hold at the end."""
        q_prev = self.home.copy()
        keys, times = [q_prev], [0.0]
        for wp in task.waypoints:
            pose = top_down_pose(np.asarray(wp.pos_m), task.yaw, self.closing_ee, self.approach_ee)
            q, _ = self.ik.solve(pose, q_prev)
            q = self._with_hand(q, self.hand_open + wp.grip * (self.hand_closed - self.hand_open))
            keys.append(q)
            times.append(times[-1] + wp.duration_s / speed)
            q_prev = q
        t = np.arange(n_frames) / fps
        out = np.repeat(keys[-1][None], n_frames, axis=0)
        for k in range(len(keys) - 1):
            sel = (t >= times[k]) & (t < times[k + 1])
            s = _min_jerk((t[sel] - times[k]) / (times[k + 1] - times[k]))[:, None]
            out[sel] = keys[k] + s * (keys[k + 1] - keys[k])
        return out
