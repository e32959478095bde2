"""Scripted table-top tasks (push, pick-and-place, reach, failed grasp) as joint-target sequences.

Grasps hold the object the way the hand can: a parallel gripper (``pinch``) comes from above, fingers down,
and closes its pads across the object; a dexterous hand (``palm``) comes from above palm down, fingers
pointing away from the robot base, and curls its fingers over the object's far side while the thumb closes
on its side (knuckle positions from the robot's kinematics; see :class:`HandGrasp`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from h2r.errors import H2RError
from h2r.sim.ik import GripIK, top_down_pose
from h2r.sim.scene import SceneLayout, SceneObject

TASKS = ("push", "pick_place", "reach", "failed_grasp")
TASK_WEIGHTS = {"push": 0.35, "pick_place": 0.45, "reach": 0.1, "failed_grasp": 0.1}  # mostly moving objects
GRASP_TASKS = ("pick_place", "failed_grasp")  # tasks whose hand closes on (or beside) an object
HOME_GRIP_M = np.array([0.42, 0.0, 0.32])
HOME_YAW = math.pi / 2  # closing axis along world y: the wrist joint sits mid-range on a Panda
MIN_PAD_HEIGHT_M = 0.022  # a gripper's pads close no lower than this above the table
PALM_CLEARANCE_M = 0.022  # object top below the knuckle plane: the palm's half thickness and a gap
KNUCKLE_REACH = 0.5  # the object's centre this many half-extents short of the knuckles: the fingers close on its top
MISS_GAP_M = {"pinch": 0.035, "palm": 0.065}  # a failed grasp's hand passes this far beside the object
PLACE_DISTANCE_M = (0.08, 0.14)  # how far a pick-and-place carries its object
LIFT_M = (0.07, 0.12)  # lift height of a carried object above its grasp pose (kept in the cameras' view)
IK_RETRIES = 3
APPROACH_M = np.array([0.0, 0.0, 0.12])  # a grasp starts this far above the object: the hand turns there, clear of it
GRIP_CLOSED = 0.5  # a commanded grip at or above this is "closed" (the grasp weld may hold)


@dataclass(frozen=True)
class Waypoint:
    """Reach target ``pos_m`` (base frame) with gripper closure ``grip`` (0 open, 1 closed).

    The target is the handled object's centre in a grasp task, else the fingertips' midpoint."""

    pos_m: tuple[float, float, float]
    grip: float
    duration_s: float


@dataclass(frozen=True)
class ScriptedTask:
    """A task's waypoints; ``obj`` the object it handles, ``grasp`` whether its waypoints hold ``obj``, ``miss``
    the side (+1 / -1, 0 none) to which a failed grasp closes beside it."""

    name: str
    text: str
    yaw: float
    waypoints: tuple[Waypoint, ...]
    obj: SceneObject | None = None
    grasp: bool = False
    miss: int = 0


def _wp(p: Any, grip: float, duration_s: float) -> Waypoint:
    return Waypoint(tuple(float(v) for v in p), grip, duration_s)


def _wrap_half_turn(angle: float) -> float:
    """The equivalent angle within a quarter turn of ``HOME_YAW`` (a two-finger grip is symmetric under a half turn)."""
    return (angle - HOME_YAW + math.pi / 2) % math.pi - math.pi / 2 + HOME_YAW


def _grip_yaw(obj: SceneObject) -> float:
    """Closing-axis yaw across the narrower side of a box; ``HOME_YAW`` for round objects."""
    if obj.shape != "box":
        return HOME_YAW
    return _wrap_half_turn(obj.yaw + (math.pi / 2 if obj.half_size_m[0] > obj.half_size_m[1] else 0.0))


def _extent_along(obj: SceneObject, yaw: float) -> float:
    """Half-extent of the object's bounding box along the horizontal direction ``yaw``."""
    a = obj.yaw - yaw
    return abs(obj.half_size_m[0] * math.cos(a)) + abs(obj.half_size_m[1] * math.sin(a))


def _place_xy(rng: np.random.Generator, layout: SceneLayout, obj: SceneObject) -> np.ndarray:
    """A free spot 8-14 cm from ``obj``, towards the cameras' target (so it stays in view)."""
    c, target = np.asarray(obj.pos_m[:2]), np.asarray(layout.cameras[0].target_m[:2])
    for _ in range(200):
        a = rng.uniform(-math.pi, math.pi)
        xy = c + rng.uniform(*PLACE_DISTANCE_M) * np.array([math.cos(a), math.sin(a)])
        if np.linalg.norm(xy - target) > max(np.linalg.norm(c - target), 0.1):
            continue
        if all(np.linalg.norm(xy - np.asarray(o.pos_m[:2])) > 0.06 + o.footprint_radius_m + obj.footprint_radius_m
               for o in layout.objects if o is not obj):
            return xy
    return c + np.array([0.0, 0.1 if c[1] < 0 else -0.1])


def draw_task(rng: np.random.Generator, tasks: tuple[str, ...]) -> str:
    """One of ``tasks``, drawn with the odds of ``TASK_WEIGHTS``."""
    unknown = [t for t in tasks if t not in TASKS]
    if unknown or not tasks:
        raise H2RError(f"unknown task {', '.join(unknown) or '(none given)'}; choose from {', '.join(TASKS)}")
    weights = np.array([TASK_WEIGHTS[t] for t in tasks])
    return tasks[int(rng.choice(len(tasks), p=weights / weights.sum()))]


def script_task(name: str, layout: SceneLayout, rng: np.random.Generator,
                objects: tuple[SceneObject, ...] | None = None) -> ScriptedTask:
    """Waypoints of task ``name`` on a random object of ``layout`` (of ``objects``, a part of it, when given)."""
    if name not in TASKS:
        raise H2RError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")
    pool = list(layout.objects if objects is None else objects)
    stable = [o for o in pool if o.shape not in ("sphere", "capsule")] if name == "push" else []
    candidates = stable or pool  # a pushed sphere rolls off the table
    obj = candidates[int(rng.integers(len(candidates)))]
    c = np.asarray(obj.pos_m)
    up = np.array([0.0, 0.0, 0.12])
    if name == "reach":  # to a spot near an object, then back up over the cameras' target (in view)
        target = np.r_[_place_xy(rng, layout, obj), rng.uniform(0.12, 0.25)]
        above = np.r_[np.asarray(layout.cameras[0].target_m[:2]), 0.25]
        return ScriptedTask(name, "reach above the table", HOME_YAW,
                            (_wp(target, 0.0, 1.6), _wp(target, 0.0, 0.8), _wp(above, 0.0, 1.6)))
    if name == "push":
        d = np.array([math.cos(a := rng.uniform(-math.pi, math.pi)), math.sin(a), 0.0])
        z = max(obj.pos_m[2], MIN_PAD_HEIGHT_M)
        start = c - d * (max(obj.half_size_m[:2]) + 0.05)
        end = c + d * 0.08
        start[2] = end[2] = z
        return ScriptedTask(name, f"push the {obj.colour} {obj.shape}", _wrap_half_turn(a + math.pi / 2),
                            (_wp(start + up, 1.0, 1.5), _wp(start, 1.0, 0.8), _wp(end, 1.0, 1.2),
                             _wp(end + up, 1.0, 0.7)), obj)
    grasp = c.copy()
    miss = (1 if rng.random() < 0.5 else -1) if name == "failed_grasp" else 0
    place = np.r_[_place_xy(rng, layout, obj), c[2] + 0.005]
    lift = np.array([0.0, 0.0, rng.uniform(*LIFT_M)])
    text = f"pick up the {obj.colour} {obj.shape} and place it elsewhere"
    return ScriptedTask(name, text if name == "pick_place" else f"try to grasp the {obj.colour} {obj.shape}",
                        _grip_yaw(obj), (_wp(grasp + APPROACH_M, 0.0, 1.4), _wp(grasp, 0.0, 0.8), _wp(grasp, 1.0, 0.6),
                              _wp(grasp + lift, 1.0, 0.9), _wp(place + lift, 1.0, 1.0),
                              _wp(place, 1.0, 0.7), _wp(place, 0.0, 0.5), _wp(place + up, 0.0, 0.6)),
                        obj, grasp=True, miss=miss)


@dataclass(frozen=True)
class HandGrasp:
    """How a hand holds an object, in its ee frame.

    ``pinch`` (a gripper: closing leaves the fingertips' midpoint in place): fingers down (``down_ee``), the
    closing axis (``forward_ee``) across the object at the task's yaw, the pads' midpoint (``centre_ee``) at the
    object's centre. ``palm`` (a dexterous hand): palm normal down, fingers (``forward_ee``) pointing away from
    the robot base; the object's top ``PALM_CLEARANCE_M`` below the knuckle plane and its centre
    ``KNUCKLE_REACH`` half-extents short of the knuckles (``centre_ee``: the knuckles' centre).
    """

    kind: str
    forward_ee: np.ndarray  # (3,)
    down_ee: np.ndarray  # (3,)
    centre_ee: np.ndarray  # (3,)

    def yaw(self, task: ScriptedTask) -> float:
        """World yaw of ``forward_ee`` for the task: its own yaw for a pinch, radial from the base for a palm."""
        if self.kind == "pinch" or task.obj is None:
            return task.yaw
        return math.atan2(task.obj.pos_m[1], task.obj.pos_m[0])

    def T_ee_object(self, obj: SceneObject, yaw: float) -> np.ndarray:
        """(4, 4) the object's centre in the ee frame when held (rotation: the ee's)."""
        T = np.eye(4)
        if self.kind == "pinch":  # tiny objects: pads no lower than MIN_PAD_HEIGHT_M
            T[:3, 3] = self.centre_ee + self.down_ee * max(0.0, MIN_PAD_HEIGHT_M - obj.half_size_m[2])
        else:
            T[:3, 3] = (self.centre_ee - self.forward_ee * KNUCKLE_REACH * _extent_along(obj, yaw)
                        + self.down_ee * (PALM_CLEARANCE_M + obj.half_size_m[2]))
        return T


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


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
        self.grasp = self._hand_grasp(self._with_hand(mid, self.hand_open), self._with_hand(mid, self.hand_closed))
        seed = self._with_hand(mid, self.hand_open)
        tips = self.ik.tip_positions_ee(seed)
        self.closing_ee = tips[-1] - tips[0]  # fingers-down poses (home, reach, push): this axis at the task's yaw
        self.home, err = self.ik.solve(top_down_pose(HOME_GRIP_M, HOME_YAW, self.closing_ee, np.array([0, 0, 1.0])),
                                       seed)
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

    def _hand_grasp(self, q_open: np.ndarray, q_closed: np.ndarray) -> HandGrasp:
        """The hand's grasp (see :class:`HandGrasp`): ``pinch`` when closing keeps the fingertips' midpoint within
        1 cm, else ``palm``. The first fingertip is the thumb."""
        tips_open, tips_closed = self.ik.tip_positions_ee(q_open), self.ik.tip_positions_ee(q_closed)
        if np.linalg.norm(tips_closed.mean(axis=0) - tips_open.mean(axis=0)) < 0.01:
            return HandGrasp("pinch", _unit(tips_open[-1] - tips_open[0]), _unit(tips_open.mean(axis=0)),
                             tips_open.mean(axis=0))
        knuckles = self.ik.knuckle_positions_ee(q_open)[1:]
        forward = _unit(tips_open[1:].mean(axis=0))  # wrist -> fingers
        across = _unit(np.cross(forward, np.cross(knuckles[0] - knuckles[-1], forward)))  # the knuckle line
        curl = tips_closed[1:].mean(axis=0) - tips_open[1:].mean(axis=0)
        return HandGrasp("palm", forward, _unit(curl - forward * (curl @ forward) - across * (curl @ across)),
                         knuckles.mean(axis=0))

    def _target_pose(self, task: ScriptedTask, wp: Waypoint, yaw: float) -> tuple[np.ndarray, np.ndarray | None]:
        """(T_base_target, T_ee_target or None for the fingertips' midpoint) of one waypoint."""
        if not (task.grasp and task.obj is not None):
            return top_down_pose(np.asarray(wp.pos_m), task.yaw, self.closing_ee, np.array([0.0, 0.0, 1.0])), None
        side = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        miss = task.miss * (max(task.obj.half_size_m[:2]) + MISS_GAP_M[self.grasp.kind])
        return (top_down_pose(np.asarray(wp.pos_m) + miss * side, yaw, self.grasp.forward_ee, self.grasp.down_ee),
                self.grasp.T_ee_object(task.obj, yaw))

    def _solve(self, T_base_target: np.ndarray, q_seed: np.ndarray,
               T_ee_target: np.ndarray | None) -> tuple[np.ndarray, float]:
        """IK from ``q_seed``, continued while it converges slowly (a large turn, fingers down -> palm down takes
        more iterations), then from the home pose and from mid-range joints if it is stuck; the best result."""
        best = (q_seed, np.inf)
        mid = 0.5 * (np.asarray(self.robot.q_lower) + np.asarray(self.robot.q_upper))
        hand = q_seed[self.arm_dof:]
        for seed in (q_seed, self._with_hand(self.home, hand), self._with_hand(mid, hand)):
            q, err = self.ik.solve(T_base_target, seed, T_ee_target)
            for _ in range(IK_RETRIES):
                if err < 1e-4:
                    break
                q, err = self.ik.solve(T_base_target, q, T_ee_target)
            best = min(best, (q, err), key=lambda r: r[1])
            if best[1] < 1e-3:
                break
        return best

    def actions(self, task: ScriptedTask, fps: float, n_frames: int,
                speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``(targets (n_frames, nq), grip (n_frames,))`` at ``fps``: min-jerk joint-space segments, then a hold
        at the end; ``grip`` is the commanded closure (0 open, 1 closed) the hand targets follow."""
        q_prev, yaw = self.home.copy(), self.grasp.yaw(task)
        keys, errs, grips, times = [q_prev], [0.0], [0.0], [0.0]
        targets = [self._target_pose(task, wp, yaw) for wp in task.waypoints]
        for wp, (T_base_target, T_ee_target) in zip(task.waypoints, targets):
            q, err = self._solve(T_base_target, q_prev, T_ee_target)
            q_prev = self._with_hand(q, self.hand_open + wp.grip * (self.hand_closed - self.hand_open))
            keys.append(q_prev)
            errs.append(err)
            grips.append(wp.grip)
            times.append(times[-1] + wp.duration_s / speed)
        for k in range(len(keys) - 2, 0, -1):  # a waypoint IK missed: seeded from the next one's solution
            if errs[k] > 1e-3:
                T_base_target, T_ee_target = targets[k - 1]
                hand = keys[k][self.arm_dof:]
                q, err = self._solve(T_base_target, self._with_hand(keys[k + 1], hand), T_ee_target)
                if err < errs[k]:
                    keys[k], errs[k] = self._with_hand(q, hand), err
        t = np.arange(n_frames) / fps
        out, grip = np.repeat(keys[-1][None], n_frames, axis=0), np.full(n_frames, grips[-1])
        for k in range(len(keys) - 1):
            sel = (t >= times[k]) & (t < times[k + 1])
            s = _min_jerk((t[sel] - times[k]) / (times[k + 1] - times[k]))
            out[sel] = keys[k] + s[:, None] * (keys[k + 1] - keys[k])
            grip[sel] = grips[k] + s * (grips[k + 1] - grips[k])
        return out, grip
