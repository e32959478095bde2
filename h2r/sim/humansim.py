"""Simulated human clips with ground truth: a kinematic hand does a table-top task in a randomised scene.

The scene comes from `h2r.sim.scene` (the randomisation ``h2r simdata`` uses); the hand from
`h2r.sim.human_hand`. The hand's motion is scripted by key poses, never simulated: it approaches a target
object, closes its fingers until each touches the object (MuJoCo geom distances), and lifts, carries and
places, or pushes it. A grasped object is rigidly attached to the hand from the grasp until its release; a
pushed object slides with the hand on the table. Everything is rendered by MuJoCo with the scene's fixed
camera (sometimes its moving one), and a clip comes with its `SceneTruth`: the hand-free world as MJCF
(that camera only), the object poses per frame and their segmentation in the video.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import os
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from h2r.conventions import FPS, FRAMES
from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip
from h2r.formats.scene_truth import SceneTruth, save_simulated_clip
from h2r.io import atomic_dir, save_json
from h2r.provenance import provenance
from h2r.sim.camera import SceneCameras, intrinsics
from h2r.sim.human_hand import HandModel, HandRig, finger_flex, hand_xml, sample_hand
from h2r.sim.scene import (
    SCENE_PREFIX,
    SHAPES,
    SceneConfig,
    SceneLayout,
    SceneObject,
    build_world,
    sample_layout,
    set_object_poses,
)

TASKS = ("grasp_lift", "pick_place", "push", "reach")  # reach: no contact, no object moves
TWO_HAND_TASKS = ("bimanual_lift", "handover")  # two-hand clips: both hands lift a wide box by its ends; the right
# hand picks up a bar by one end, hands it to the left in mid-air, and the left puts it down on the actor's left
ALL_TASKS = TASKS + TWO_HAND_TASKS
HAND_PREFIX = "hand/"
SECOND_HAND_PREFIX = "second_hand/"
WIDE_BOX_HALF_M = ((0.12, 0.16), (0.05, 0.065), (0.05, 0.065))  # (long, short, height) half-extents drawn from
BAR_HALF_M = ((0.17, 0.19), (0.018, 0.024), (0.018, 0.024))  # handover's bar (a rolling pin), likewise
BAR_END_M = 0.03  # handover: each hand grasps the bar this far from its end (its centre along the bar)
HANDS_APART_M = 0.045  # a two-hand clip is drawn again when the hands come closer to each other
UP = np.array([0.0, 0.0, 1.0])
TOUCH_M = 0.001  # a finger stops closing this close to the object (or the table)
PALM_GAP_M = 0.003  # palm surface to object at the grasp
TABLE_CLEARANCE_M = 0.005  # the hand's lowest point above the table while pushing
REACH_CLEARANCE_M = 0.03  # reach: the hand stays this far from every object at its closest
PENETRATION_M = 0.002  # a clip is drawn again when the hand sinks deeper into the table or an object it does not hold
SIDE_GRASP_MIN_HEIGHT_M = 0.072  # objects at least this tall (times the hand length scale) are grasped from the side
TABLE_REGION_M = ((-0.1, 0.8), (-0.45, 0.45))  # where placed and pushed objects may end up (x, y)
MAX_ATTEMPTS = 40
SUMMARY_FILE = "summary.json"


@dataclass(frozen=True)
class HumanSimConfig:
    """Clip size, length and rate, the tasks drawn from, and the scene and hand randomisation."""

    height: int = 240
    width: int = 416
    n_frames: int = FRAMES
    fps: float = FPS
    tasks: tuple[str, ...] = TASKS  # any of ALL_TASKS
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(shapes=SHAPES, camera_azimuth=(-1.2, 1.2)))
    left_hand: float = 0.5  # probability of a left hand
    hand_length_scale: tuple[float, float] = (0.85, 1.15)
    moving_camera: float = 0.25  # probability that the clip is filmed by the scene's moving camera
    min_hand_visible: float = 0.8  # share of frames with most keypoints in view
    camera_raise_m: float = 0.05  # the camera aims this far above the objects' centre, where the hand works
    actor_azimuth: tuple[float, float] = (-1.0, 1.0)  # where the person is, about the vertical (radians) from
    # straight across the table from the camera


def check_config(cfg: HumanSimConfig) -> None:
    """Raise a one-line `H2RError` for a configuration no clip can be made with."""
    if min(cfg.height, cfg.width) < 16:
        raise H2RError(f"image size (--size) must be at least 16x16, got {cfg.height}x{cfg.width}")
    if cfg.n_frames < 16:
        raise H2RError(f"a clip needs at least 16 frames (--frames) for its task phases, got {cfg.n_frames}")
    if not (math.isfinite(cfg.fps) and cfg.fps > 0):
        raise H2RError(f"fps must be a positive number, got {cfg.fps}")
    unknown = [t for t in cfg.tasks if t not in ALL_TASKS]
    if unknown or not cfg.tasks:
        raise H2RError(f"unknown task {', '.join(unknown) or '(none given)'}; choose from {', '.join(ALL_TASKS)}")


@dataclass(frozen=True)
class ClipPlan:
    """What a clip shows, before rendering: scene, hand, camera, task and the motion per frame."""

    layout: SceneLayout  # with the one camera that films the clip
    hand: HandModel
    task: str
    target: int  # index of the object the task is about
    T_world_hand: np.ndarray  # (T, 4, 4)
    curl: np.ndarray  # (T, 5) finger closure (human_hand.finger_flex)
    T_world_object: np.ndarray  # (T, N, 4, 4)
    T_world_cam: np.ndarray  # (T, 4, 4)
    second_hand: HandModel | None = None  # a two-hand task's left hand (``hand`` is then the right one)
    second_T_world_hand: np.ndarray | None = None  # (T, 4, 4)
    second_curl: np.ndarray | None = None  # (T, 5)

    def hands(self) -> list[tuple[str, HandModel, np.ndarray, np.ndarray]]:
        """``(prefix, hand, T_world_hand (T, 4, 4), curl (T, 5))`` of each hand in the clip, first hand first."""
        hands = [(HAND_PREFIX, self.hand, self.T_world_hand, self.curl)]
        if self.second_hand is not None:
            hands.append((SECOND_HAND_PREFIX, self.second_hand, self.second_T_world_hand, self.second_curl))
        return hands


# ---------------------------------------------------------------------------------------------- geometry


def _pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _object_pose(obj: SceneObject) -> np.ndarray:
    return _pose(Rotation.from_euler("z", obj.yaw).as_matrix(), np.asarray(obj.pos_m))


def _horizontal(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle), 0.0])


def _frame(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The rotation with x axis ``x`` and z axis ``z`` made orthogonal to it."""
    x = x / np.linalg.norm(x)
    z = z - x * (x @ z)
    z = z / np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def _about_vertical(T: np.ndarray, pivot: np.ndarray, yaw: float, shift: np.ndarray) -> np.ndarray:
    """``T`` turned by ``yaw`` about the vertical through ``pivot``, then moved by ``shift``."""
    R = Rotation.from_euler("z", yaw).as_matrix()
    out = T.copy()
    out[:3, :3] = R @ T[:3, :3]
    out[:3, 3] = pivot + R @ (T[:3, 3] - pivot) + shift
    return out


def _translated(T: np.ndarray, shift: np.ndarray) -> np.ndarray:
    out = T.copy()
    out[:3, 3] = T[:3, 3] + shift
    return out


def _snap(direction: np.ndarray, axes: list[np.ndarray]) -> np.ndarray:
    """The axis (or its opposite) closest to ``direction``."""
    candidates = [s * a for a in axes for s in (1.0, -1.0)]
    return max(candidates, key=lambda a: float(a @ direction))


# ---------------------------------------------------------------------------------------------- fitting


class _Fitter:
    """Places the hand against one object with MuJoCo geom distances (objects at their start poses)."""

    def __init__(self, model: mujoco.MjModel, rig: HandRig, obj_name: str):
        self.model, self.rig = model, rig
        self.data = mujoco.MjData(model)
        self.object_geom = model.geom(SCENE_PREFIX + obj_name).id
        self.table_geom = model.geom(SCENE_PREFIX + "table").id
        self.object_geoms = [g for g in range(model.ngeom) if model.geom(g).name.startswith(SCENE_PREFIX + "object")]

    def pose(self, T_world_hand: np.ndarray, curl: np.ndarray) -> None:
        self.rig.set_pose(self.data, T_world_hand, finger_flex(curl))
        mujoco.mj_kinematics(self.model, self.data)

    def distance(self, geoms: np.ndarray, others: list[int], cap: float = 0.3) -> float:
        return min(mujoco.mj_geomDistance(self.model, self.data, int(g), int(o), cap, None)
                   for g in geoms for o in others)

    def hand_to(self, others: list[int]) -> float:
        return self.distance(self.rig.geom_ids, others)

    def close_fingers(self, T_world_hand: np.ndarray, iterations: int = 14) -> np.ndarray:
        """Per-finger closure (5,) at which each finger first touches the object or the table (a fist if never)."""
        lo, hi = np.full(5, -0.5), np.full(5, 1.6)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            self.pose(T_world_hand, mid)
            touching = np.array([self.distance(g, [self.object_geom, self.table_geom]) <= TOUCH_M
                                 for g in self.rig.finger_geoms])
            hi, lo = np.where(touching, mid, hi), np.where(touching, lo, mid)
        return hi

    def slide_to_touch(self, T_world_hand: np.ndarray, direction: np.ndarray, curl: np.ndarray, geoms: np.ndarray,
                       gap_m: float, span_m: float = 0.25) -> np.ndarray:
        """The hand moved along ``direction`` from ``T_world_hand - span_m * direction`` until ``geoms`` are
        ``gap_m`` from the object."""
        lo, hi = -span_m, span_m  # offsets along direction; the distance falls as the offset grows
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            self.pose(_translated(T_world_hand, mid * direction), curl)
            if self.distance(geoms, [self.object_geom]) > gap_m:
                lo = mid
            else:
                hi = mid
        return _translated(T_world_hand, lo * direction)


# ---------------------------------------------------------------------------------------------- tasks


@dataclass(frozen=True)
class _Grasp:
    T_world_hand: np.ndarray  # (4, 4) at contact
    curl: np.ndarray  # (5,)
    backoff: np.ndarray  # (3,) world direction the hand came from (pregrasp side)


def _grasp(fitter: _Fitter, hand: HandModel, obj: SceneObject, approach: np.ndarray, rng: np.random.Generator,
           shift_m: tuple[float, float] = (0.0, 0.0)) -> _Grasp:
    """A power grasp of ``obj`` with the hand coming along ``approach`` (horizontal unit): from the side for
    tall objects (thumb up, the fingers tilted down as far as the table allows, so the thumb wraps the side),
    from above otherwise (palm down, fingers across the object's narrow side); the grasp point is the object's
    centre line moved by ``shift_m`` (x, y) on the table."""
    R_obj = Rotation.from_euler("z", obj.yaw).as_matrix()
    ax, ay = R_obj[:, 0], R_obj[:, 1]
    centre = np.asarray(obj.pos_m) + np.r_[shift_m, 0.0]
    mirror = 1.0 if hand.side == "right" else -1.0
    if 2 * obj.half_size_m[2] >= SIDE_GRASP_MIN_HEIGHT_M * hand.length_scale:
        palm_normal = np.cross(UP, approach) * mirror
        if obj.shape == "box":  # palm flat on a face
            palm_normal = _snap(palm_normal, [ax, ay])
        fingers = np.cross(palm_normal, UP) * mirror  # thumb up
        tilt = mirror * rng.uniform(0.3, 0.55)
        tilts = [Rotation.from_euler("x", f * tilt).as_matrix() for f in (1.0, 0.6, 0.3, 0.0)]
        R_grasp = [_frame(palm_normal, fingers) @ R_tilt for R_tilt in tilts]
        anchor = hand.point((0.0, 0.012, 0.062))
        highest = 2 * obj.half_size_m[2] - 0.02  # the grasp point stays 2 cm under the top
        point = np.r_[centre[:2], min(obj.half_size_m[2], highest)]
        backoff = -palm_normal + 0.5 * UP
    else:
        narrow = ay if obj.half_size_m[0] >= obj.half_size_m[1] else ax  # the fingers wrap across it
        round_ = obj.shape in ("sphere", "cylinder") or abs(obj.half_size_m[0] - obj.half_size_m[1]) < 0.005
        fingers = approach if round_ else _snap(approach, [narrow])
        R_grasp = [_frame(-UP, fingers) @ Rotation.from_euler("y", rng.uniform(0.05, 0.3)).as_matrix()]  # forearm up
        anchor = hand.point((0.0, -0.005, 0.07))
        point, highest = centre, centre[2]
        backoff = UP - 0.3 * fingers
    for R in R_grasp:  # the first orientation whose hand clears the table, the grasp point raised if need be
        height = point[2]
        for _ in range(3):
            at = np.r_[point[:2], height]
            T = fitter.slide_to_touch(_pose(R, at - R @ anchor), R[:, 0], np.full(5, -0.1), fitter.rig.palm_geoms,
                                      PALM_GAP_M)
            curl = fitter.close_fingers(T)
            fitter.pose(T, curl)
            deficit = TABLE_CLEARANCE_M - fitter.distance(fitter.rig.geom_ids, [fitter.table_geom])
            if deficit <= 0 or height >= highest:
                break
            height = min(height + deficit + 0.002, highest)
        if deficit <= 0:
            break
    return _Grasp(T, curl, backoff / np.linalg.norm(backoff))


def _push_direction(layout: SceneLayout, target: int, approach: np.ndarray, distance_m: float) -> np.ndarray | None:
    """A horizontal push direction near ``approach`` whose path is free of other objects and stays on the table."""
    obj = layout.objects[target]
    start = np.asarray(obj.pos_m[:2])
    base = math.atan2(approach[1], approach[0])
    for k in (0, 1, -1, 2, -2, 3, -3):
        u = _horizontal(base + 0.35 * k)
        end = start + distance_m * u[:2]
        (x_lo, x_hi), (y_lo, y_hi) = TABLE_REGION_M
        if not (x_lo < end[0] < x_hi and y_lo < end[1] < y_hi):
            continue
        clear = True
        for other in layout.objects:
            if other is obj:
                continue
            p = np.asarray(other.pos_m[:2])
            s = np.clip((p - start) @ u[:2], 0.0, distance_m + 0.08)  # the hand leads the object a little
            if np.linalg.norm(p - (start + s * u[:2])) < obj.footprint_radius_m + other.footprint_radius_m + 0.03:
                clear = False
        if clear:
            return u
    return None


def _free_place(layout: SceneLayout, target: int, rng: np.random.Generator) -> np.ndarray | None:
    """A table spot (x, y) 0.1-0.25 m from the target's start, clear of the other objects."""
    obj = layout.objects[target]
    start = np.asarray(obj.pos_m[:2])
    for _ in range(60):
        xy = start + rng.uniform(0.1, 0.25) * _horizontal(rng.uniform(-math.pi, math.pi))[:2]
        (x_lo, x_hi), (y_lo, y_hi) = TABLE_REGION_M
        if not (x_lo < xy[0] < x_hi and y_lo < xy[1] < y_hi):
            continue
        if all(np.linalg.norm(xy - np.asarray(o.pos_m[:2])) > obj.footprint_radius_m + o.footprint_radius_m + 0.03
               for o in layout.objects if o is not obj):
            return xy
    return None


@dataclass(frozen=True)
class _Key:
    at: float  # share of the clip, 0..1
    T_world_hand: np.ndarray
    curl: np.ndarray


def _rest(rng: np.random.Generator, T_near: np.ndarray, actor: np.ndarray) -> np.ndarray:
    """Where the hand starts: back toward the actor and up from ``T_near``, turned a little."""
    T = _translated(T_near, actor * rng.uniform(0.12, 0.22) + UP * rng.uniform(0.08, 0.14))
    T[:3, :3] = Rotation.from_rotvec(rng.uniform(-0.3, 0.3, 3)).as_matrix() @ T[:3, :3]
    return T


def _task_keys(task: str, layout: SceneLayout, target: int, hand: HandModel, fitter: _Fitter, actor: np.ndarray,
               rng: np.random.Generator) -> tuple[list[_Key], tuple[int, int] | None, str] | None:
    """Key poses of ``task``; the keys between which the object moves with the hand ((grasp, release) or
    (contact, end) as key indices), and how it moves (``attach`` or ``slide``). None when the task cannot be
    done in this scene."""
    obj = layout.objects[target]
    relaxed, curl0 = np.full(5, 0.25), np.full(5, -0.15)
    if task == "push":
        distance = rng.uniform(0.06, 0.12)
        u = _push_direction(layout, target, -actor, distance)
        if u is None:
            return None
        fingers = -UP * math.cos(tilt := rng.uniform(0.35, 0.75)) + u * math.sin(tilt)
        R = _frame(u - fingers * (u @ fingers) / (fingers @ fingers), fingers)
        anchor = hand.point((0.0, -0.01, 0.13))
        contact_point = np.asarray(obj.pos_m) + UP * 0.3 * obj.half_size_m[2]
        curl = np.full(5, 0.15)
        for _ in range(3):
            T = fitter.slide_to_touch(_pose(R, contact_point - R @ anchor), u, curl, fitter.rig.geom_ids, TOUCH_M)
            fitter.pose(T, curl)
            deficit = TABLE_CLEARANCE_M - fitter.distance(fitter.rig.geom_ids, [fitter.table_geom])
            if deficit <= 0:
                break
            contact_point = contact_point + UP * (deficit + 0.002)
        pre = _translated(T, -0.06 * u + 0.05 * UP)
        low = _translated(T, -0.05 * u)
        end = _translated(T, distance * u)
        keys = [_Key(0.0, _rest(rng, pre, actor), relaxed), _Key(0.32, pre, curl), _Key(0.42, low, curl),
                _Key(0.5, T, curl), _Key(0.82, end, curl), _Key(1.0, _translated(end, -0.06 * u + 0.08 * UP), relaxed)]
        return keys, (3, 4), "slide"
    grasp = _grasp(fitter, hand, obj, -actor, rng)
    pre = _translated(grasp.T_world_hand, 0.07 * grasp.backoff)
    if task == "reach":
        hover = grasp.T_world_hand
        for step in range(1, 40):  # back off until clear of every object
            hover = _translated(grasp.T_world_hand, 0.005 * step * grasp.backoff)
            fitter.pose(hover, relaxed)
            if fitter.hand_to(fitter.object_geoms) > REACH_CLEARANCE_M:
                break
        keys = [_Key(0.0, _rest(rng, pre, actor), relaxed), _Key(0.45, hover, curl0),
                _Key(0.62, _translated(hover, rng.uniform(-0.01, 0.01, 3)), relaxed),
                _Key(1.0, _rest(rng, pre, actor), relaxed)]
        return keys, None, "none"
    lift = rng.uniform(0.08, 0.15) + max(0.0, max(o.half_size_m[2] for o in layout.objects) * 2 - 0.06)
    lifted = _translated(grasp.T_world_hand, lift * UP)
    if task == "grasp_lift":
        top = _about_vertical(lifted, np.asarray(obj.pos_m), rng.uniform(-0.3, 0.3), rng.uniform(-0.02, 0.02, 3))
        keys = [_Key(0.0, _rest(rng, pre, actor), relaxed), _Key(0.36, pre, curl0),
                _Key(0.48, grasp.T_world_hand, curl0), _Key(0.58, grasp.T_world_hand, grasp.curl),
                _Key(0.85, lifted, grasp.curl), _Key(1.0, top, grasp.curl)]
        return keys, (3, 5), "attach"
    place = _free_place(layout, target, rng)
    if place is None:
        return None
    yaw = rng.uniform(-0.5, 0.5)
    shift = np.r_[place - np.asarray(obj.pos_m[:2]), 0.0]
    placed = _about_vertical(grasp.T_world_hand, np.asarray(obj.pos_m), yaw, shift)
    above = _translated(placed, lift * UP)
    release_pre = _about_vertical(pre, np.asarray(obj.pos_m), yaw, shift)
    keys = [_Key(0.0, _rest(rng, pre, actor), relaxed), _Key(0.26, pre, curl0), _Key(0.35, grasp.T_world_hand, curl0),
            _Key(0.43, grasp.T_world_hand, grasp.curl), _Key(0.53, lifted, grasp.curl),
            _Key(0.7, above, grasp.curl), _Key(0.8, placed, grasp.curl), _Key(0.87, placed, curl0),
            _Key(1.0, _translated(release_pre, 0.04 * UP), relaxed)]
    return keys, (3, 6), "attach"


def _as_box(layout: SceneLayout, target: int, half_m: tuple[float, float, float], yaw: float,
            put_down_xy: tuple[np.ndarray, ...] = ()) -> tuple[SceneLayout, int]:
    """``layout`` with object ``target`` made a plain box (half-extents ``half_m``, turned ``yaw``) on the same spot,
    and the objects removed that it or the hands beside it would overlap there or at ``put_down_xy`` (x, y); the
    box's new index."""
    obj = layout.objects[target]
    box = replace(obj, shape="box", half_size_m=half_m, pos_m=(obj.pos_m[0], obj.pos_m[1], half_m[2]), yaw=yaw,
                  texture="none")
    reach = math.hypot(half_m[0], half_m[1]) + 0.12  # the hands work beside the box's ends
    spots = (np.asarray(obj.pos_m[:2]), *put_down_xy)
    objects = [o for o in layout.objects if o is obj or all(np.linalg.norm(np.asarray(o.pos_m[:2]) - xy)
                                                           > reach + o.footprint_radius_m for xy in spots)]
    index = objects.index(obj)
    objects[index] = box
    return replace(layout, objects=tuple(objects)), index


def _with_wide_box(layout: SceneLayout, target: int, actor: np.ndarray,
                   rng: np.random.Generator) -> tuple[SceneLayout, int]:
    """``layout`` with object ``target`` made a wide box on the same spot, its long axis across the actor's view
    (turned a little), and the objects it would overlap removed; the box's new index."""
    half = tuple(float(rng.uniform(*r)) for r in WIDE_BOX_HALF_M)
    yaw = math.atan2(actor[1], actor[0]) + math.pi / 2 + rng.uniform(-0.25, 0.25)
    return _as_box(layout, target, half, yaw)


def _with_bar(layout: SceneLayout, target: int, actor: np.ndarray,
              rng: np.random.Generator) -> tuple[SceneLayout, int, np.ndarray] | None:
    """``layout`` with object ``target`` made a bar across the actor's view (turned a little), the objects it
    would overlap at its start or its put-down spot removed; the bar's new index and the shift (3,) from its
    start to that spot, 12-20 cm to the actor's left. None when that spot is off the table."""
    half = tuple(float(rng.uniform(*r)) for r in BAR_HALF_M)
    yaw = math.atan2(actor[1], actor[0]) + math.pi / 2 + rng.uniform(-0.25, 0.25)
    shift = np.cross(UP, -actor) * rng.uniform(0.12, 0.2) - actor * rng.uniform(-0.04, 0.04)
    spot = np.asarray(layout.objects[target].pos_m[:2]) + shift[:2]
    (x_lo, x_hi), (y_lo, y_hi) = TABLE_REGION_M
    if not (x_lo < spot[0] < x_hi and y_lo < spot[1] < y_hi):
        return None
    layout, index = _as_box(layout, target, half, yaw, (spot,))
    return layout, index, shift


def _two_hand_lift_keys(obj: SceneObject, hands: tuple[HandModel, HandModel], fitters: tuple[_Fitter, _Fitter],
                        actor: np.ndarray, rng: np.random.Generator) -> tuple[list[_Key], list[_Key]]:
    """Key poses of both hands (right, left) lifting the wide box ``obj`` by its ends: each palm flat on an end
    face, thumb up, fingers away from the actor and curled round the box's far edge; after the grasp both hands
    move as one rigid body (the same lift and turn about the box's centre)."""
    R_obj = Rotation.from_euler("z", obj.yaw).as_matrix()
    centre = np.asarray(obj.pos_m)
    right = np.cross(-actor, UP)  # the actor's right
    along = R_obj[:, 0] if R_obj[:, 0] @ right > 0 else -R_obj[:, 0]  # the box's long axis, to the actor's right
    fingers = np.cross(UP, along)  # the box's short axis, away from the actor
    height = float(np.clip(0.065, obj.half_size_m[2], 2 * obj.half_size_m[2] - 0.015))
    tilt = rng.uniform(0.0, 0.15)  # fingers a little down
    grasps = []
    for hand, fitter, side in zip(hands, fitters, (1.0, -1.0)):
        palm_normal = -side * along  # toward the box
        R = _frame(palm_normal, fingers * math.cos(tilt) - UP * math.sin(tilt))
        anchor = hand.point((0.0, 0.0, 0.085))  # the knuckles' middle, just short of the far edge
        point = centre + side * along * obj.half_size_m[0] + fingers * (obj.half_size_m[1] - 0.012)
        point[2] = height
        T = fitter.slide_to_touch(_pose(R, point - R @ anchor), palm_normal, np.full(5, -0.1),
                                  fitter.rig.palm_geoms, PALM_GAP_M)
        grasps.append((T, fitter.close_fingers(T)))
    relaxed, curl0 = np.full(5, 0.25), np.full(5, -0.15)
    lift = rng.uniform(0.08, 0.15) * UP
    turn, shift = rng.uniform(-0.25, 0.25), rng.uniform(-0.02, 0.02, 3)
    keys = []
    for (T, curl), side in zip(grasps, (1.0, -1.0)):
        pre = _translated(T, 0.07 * side * along + 0.03 * UP)
        lifted = _translated(T, lift)
        keys.append([_Key(0.0, _rest(rng, pre, actor), relaxed), _Key(0.36, pre, curl0), _Key(0.48, T, curl0),
                     _Key(0.58, T, curl), _Key(0.85, lifted, curl),
                     _Key(1.0, _about_vertical(lifted, centre + lift, turn, shift), curl)])
    return keys[0], keys[1]


def _handover_keys(obj: SceneObject, hands: tuple[HandModel, HandModel], fitters: tuple[_Fitter, _Fitter],
                   actor: np.ndarray, put_down: np.ndarray,
                   rng: np.random.Generator) -> tuple[list[_Key], list[_Key], tuple[int, int, int]]:
    """Key poses of both hands (right, left) handing the bar ``obj`` over, on one schedule: the right hand grasps
    it from above by its right end (fingers away from the actor), lifts it and carries it to mid-air; the left
    grasps its left end there, the right opens and withdraws; the left puts it down moved by ``put_down`` (3,)
    (turned a little), opens and withdraws. Also the keys at which the right grasp closes, the left grasp
    closes and the left hand puts the bar down."""
    centre = np.asarray(obj.pos_m)
    right = np.cross(-actor, UP)  # the actor's right
    R_obj = Rotation.from_euler("z", obj.yaw).as_matrix()
    along = R_obj[:, 0] if R_obj[:, 0] @ right > 0 else -R_obj[:, 0]  # the bar's long axis, to the actor's right
    grasps = [_grasp(fitter, hand, obj, -actor, rng, tuple(side * (obj.half_size_m[0] - BAR_END_M) * along[:2]))
              for hand, fitter, side in zip(hands, fitters, (1.0, -1.0))]
    pres = [_translated(g.T_world_hand, 0.07 * UP) for g in grasps]
    lift = rng.uniform(0.1, 0.15)
    air = (centre, rng.uniform(-0.2, 0.2), lift * UP - along * rng.uniform(0.0, 0.04) + rng.uniform(-0.02, 0.02, 3))
    place = (centre, rng.uniform(-0.3, 0.3), put_down)
    relaxed = np.full(5, 0.25)
    open_right, open_left = (np.r_[g.curl[0], np.full(4, -0.15)] for g in grasps)  # the thumb along the bar
    at = (0.0, 0.17, 0.24, 0.29, 0.41, 0.49, 0.55, 0.60, 0.66, 0.80, 0.88, 0.93, 1.0)  # wrists under ~0.5 m/s
    (g_right, g_left), (pre_right, pre_left) = grasps, pres
    right_air = _about_vertical(g_right.T_world_hand, *air)
    right_away = _translated(right_air, 0.07 * g_right.backoff + 0.06 * right + 0.05 * actor)
    poses_right = [(_rest(rng, pre_right, actor), relaxed), (pre_right, open_right), (g_right.T_world_hand, open_right),
                   (g_right.T_world_hand, g_right.curl), (_translated(g_right.T_world_hand, 0.5 * lift * UP),
                                                          g_right.curl), *[(right_air, g_right.curl)] * 3,
                   (right_air, open_right), *[(right_away, relaxed)] * 4]
    left_air, left_pre_air = _about_vertical(g_left.T_world_hand, *air), _about_vertical(pre_left, *air)
    left_down = _about_vertical(g_left.T_world_hand, *place)
    poses_left = [*[(_rest(rng, pre_left, actor), relaxed)] * 4, (_translated(left_pre_air, 0.08 * actor + 0.04 * UP),
                                                                  relaxed), (left_pre_air, open_left),
                  (left_air, open_left), *[(left_air, g_left.curl)] * 2,
                  (_translated(left_down, 0.5 * lift * UP), g_left.curl), (left_down, g_left.curl),
                  (left_down, open_left), (_about_vertical(pre_left, *place), relaxed)]
    keys = [[_Key(a, T, curl) for a, (T, curl) in zip(at, poses)] for poses in (poses_right, poses_left)]
    return keys[0], keys[1], (3, 7, 10)


def _key_frames(keys: list[_Key], n_frames: int, rng: np.random.Generator) -> np.ndarray:
    """Integer frame of each key (first 0, last n_frames - 1, inner ones jittered), strictly increasing."""
    at = np.array([k.at for k in keys])
    at[1:-1] += rng.uniform(-0.02, 0.02, len(keys) - 2)
    frames = np.rint(at * (n_frames - 1)).astype(int)
    for i in range(1, len(frames)):
        frames[i] = max(frames[i], frames[i - 1] + 1)
    for i in range(len(frames) - 2, -1, -1):  # keep the last key on the last frame
        frames[i] = min(frames[i], frames[i + 1] - 1)
    return frames


def _interpolate(keys: list[_Key], frames: np.ndarray, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Hand poses (T, 4, 4) and curls (T, 5): minimum-jerk between keys, rotations along the shortest arc."""
    T_out, curl_out = np.empty((n_frames, 4, 4)), np.empty((n_frames, 5))
    for t in range(n_frames):
        i = min(int(np.searchsorted(frames, t, side="right")) - 1, len(keys) - 2)
        tau = np.clip((t - frames[i]) / (frames[i + 1] - frames[i]), 0.0, 1.0)
        w = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
        A, B = keys[i].T_world_hand, keys[i + 1].T_world_hand
        relative = Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).as_rotvec()
        T_out[t] = _pose(A[:3, :3] @ Rotation.from_rotvec(w * relative).as_matrix(),
                         (1 - w) * A[:3, 3] + w * B[:3, 3])
        curl_out[t] = (1 - w) * keys[i].curl + w * keys[i + 1].curl
    return T_out, curl_out


def _object_track(layout: SceneLayout, target: int, T_world_hand: np.ndarray, span: tuple[int, int] | None,
                  how: str) -> np.ndarray:
    """(T, N, 4, 4): objects at rest, the target moving with the hand between the frames of ``span``."""
    n_frames = len(T_world_hand)
    out = np.tile(np.stack([_object_pose(o) for o in layout.objects])[None], (n_frames, 1, 1, 1))
    if span is None:
        return out
    if how == "attach":
        return _carried(out, target, T_world_hand, span)
    start, stop = span
    T0 = out[0, target]
    for t in range(start, n_frames):  # slide: the hand's horizontal displacement
        out[t, target, :2, 3] = T0[:2, 3] + T_world_hand[min(t, stop), :2, 3] - T_world_hand[start, :2, 3]
    return out


def _carried(T_world_object: np.ndarray, target: int, T_world_hand: np.ndarray, span: tuple[int, int]) -> np.ndarray:
    """The track (T, N, 4, 4) with the target held rigidly by the hand from frame ``span[0]`` and left where the
    hand leaves it at ``span[1]``."""
    out = T_world_object.copy()
    start, stop = span
    for t in range(start, len(out)):
        out[t, target] = T_world_hand[min(t, stop)] @ np.linalg.inv(T_world_hand[start]) @ T_world_object[start, target]
    return out


# ---------------------------------------------------------------------------------------------- clips


def _world(layout: SceneLayout, hands: list[HandModel], height: int, width: int) -> tuple[mujoco.MjModel,
                                                                                          list[HandRig]]:
    """The scene with the hands attached (their names prefixed ``hand/``, ``second_hand/``) and their rigs."""
    spec = build_world(layout, None, height, width)
    prefixes = (HAND_PREFIX, SECOND_HAND_PREFIX)[:len(hands)]
    for hand, prefix in zip(hands, prefixes):
        spec.attach(mujoco.MjSpec.from_string(hand_xml(hand)), prefix=prefix, frame=spec.worldbody.add_frame())
    model = spec.compile()
    return model, [HandRig(model, prefix) for prefix in prefixes]


def _project(K: np.ndarray, T_world_cam: np.ndarray, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (..., 2) and camera depth (...) of world points (T, M, 3) per camera pose (T, 4, 4)."""
    cam = np.einsum("tji,tmj->tmi", T_world_cam[:, :3, :3], points_world - T_world_cam[:, None, :3, 3])
    uv = cam @ K.T
    return uv[..., :2] / np.maximum(uv[..., 2:], 1e-9), cam[..., 2]


def _in_view(uv: np.ndarray, z: np.ndarray, height: int, width: int, margin: float = 0.0) -> np.ndarray:
    return (z > 0.05) & (uv[..., 0] >= margin) & (uv[..., 0] <= width - 1 - margin) & (uv[..., 1] >= margin) & (
        uv[..., 1] <= height - 1 - margin)


def plan_clip(seed: int, index: int, cfg: HumanSimConfig) -> ClipPlan:
    """Draw scene, hand, camera and task for clip ``index`` of ``seed`` and script the motion; draws again
    until the hand is in view for most of the clip, the target object's centre throughout, and the hand passes
    through neither the table nor the objects it does not hold."""
    check_config(cfg)
    rng = np.random.default_rng([seed, index])
    for _ in range(MAX_ATTEMPTS):
        layout = sample_layout(rng, cfg.scene)
        task = cfg.tasks[int(rng.integers(len(cfg.tasks)))]
        hand = sample_hand(rng, "left" if rng.random() < cfg.left_hand else "right", cfg.hand_length_scale)
        camera = layout.cameras[1 if rng.random() < cfg.moving_camera else 0]
        camera = replace(camera, target_m=tuple(np.add(camera.target_m, cfg.camera_raise_m * UP).tolist()))
        layout = replace(layout, cameras=(camera,))
        candidates = [i for i, o in enumerate(layout.objects) if task != "push" or o.shape not in ("sphere", "capsule")]
        if not candidates:
            continue
        target = candidates[int(rng.integers(len(candidates)))]
        actor = _horizontal(camera.azimuth_start + math.pi + rng.uniform(*cfg.actor_azimuth))
        if task in TWO_HAND_TASKS:
            two_hands = _plan_two_hands(task, layout, target, hand, actor, cfg, rng)
            if two_hands is None:
                continue
            plan, model, rigs = two_hands
        else:
            model, rigs = _world(layout, [hand], cfg.height, cfg.width)
            planned = _task_keys(task, layout, target, hand, _Fitter(model, rigs[0], layout.objects[target].name),
                                 actor, rng)
            if planned is None:
                continue
            keys, span, how = planned
            frames = _key_frames(keys, cfg.n_frames, rng)
            T_world_hand, curl = _interpolate(keys, frames, cfg.n_frames)
            T_world_object = _object_track(layout, target, T_world_hand, None if span is None else (
                int(frames[span[0]]), int(frames[span[1]])), how)
            plan = ClipPlan(layout, hand, task, target, T_world_hand, curl, T_world_object,
                            camera.poses(cfg.n_frames))
        if _visible_enough(plan, model, rigs, cfg) and _clear_of_the_scene(plan, model, rigs):
            return plan
    raise H2RError(f"no clip with the hand in view after {MAX_ATTEMPTS} draws (seed {seed}, index {index}); "
                   "widen the camera ranges of the scene configuration")


def _plan_two_hands(task: str, layout: SceneLayout, target: int, hand: HandModel, actor: np.ndarray,
                    cfg: HumanSimConfig, rng: np.random.Generator) -> tuple[ClipPlan, mujoco.MjModel,
                                                                            list[HandRig]] | None:
    """A two-hand task's plan (one person's right and left hands, ``hand``'s size and colours), its world and
    rigs; None when the task cannot be done in this scene. In ``bimanual_lift`` the left hand is the right one's
    rigid companion from the grasp on, so the box they hold stays whole; in ``handover`` the bar goes with the
    right hand from its grasp to the left's, then with the left until it is put down."""
    if task == "bimanual_lift":
        layout, target = _with_wide_box(layout, target, actor, rng)
    else:
        staged = _with_bar(layout, target, actor, rng)
        if staged is None:
            return None
        layout, target, put_down = staged
    hands = [replace(hand, side="right"), replace(hand, side="left")]
    model, rigs = _world(layout, hands, cfg.height, cfg.width)
    obj = layout.objects[target]
    fitters = (_Fitter(model, rigs[0], obj.name), _Fitter(model, rigs[1], obj.name))
    if task == "bimanual_lift":
        keys_right, keys_left = _two_hand_lift_keys(obj, (hands[0], hands[1]), fitters, actor, rng)
    else:
        keys_right, keys_left, holds = _handover_keys(obj, (hands[0], hands[1]), fitters, actor, put_down, rng)
    frames = _key_frames(keys_right, cfg.n_frames, rng)
    T_right, curl_right = _interpolate(keys_right, frames, cfg.n_frames)
    T_left, curl_left = _interpolate(keys_left, frames, cfg.n_frames)
    if task == "bimanual_lift":
        grasp = int(frames[3])
        T_left[grasp:] = T_right[grasp:] @ (np.linalg.inv(T_right[grasp]) @ T_left[grasp])
        T_world_object = _object_track(layout, target, T_right, (grasp, cfg.n_frames - 1), "attach")
    else:
        grasp_right, grasp_left, down = (int(frames[k]) for k in holds)
        T_world_object = _carried(_object_track(layout, target, T_right, (grasp_right, grasp_left), "attach"),
                                  target, T_left, (grasp_left, down))
    plan = ClipPlan(layout, hands[0], task, target, T_right, curl_right, T_world_object,
                    layout.cameras[0].poses(cfg.n_frames), hands[1], T_left, curl_left)
    return plan, model, rigs


def _visible_enough(plan: ClipPlan, model: mujoco.MjModel, rigs: list[HandRig], cfg: HumanSimConfig) -> bool:
    """Whether every hand is in view in most frames and the target object's centre in all."""
    K = intrinsics(plan.layout.cameras[0].fovy, cfg.height, cfg.width)
    for keypoints in _keypoints_world(plan, model, rigs):
        uv, z = _project(K, plan.T_world_cam, keypoints)
        if (_in_view(uv, z, cfg.height, cfg.width).sum(axis=1) >= 15).mean() < cfg.min_hand_visible:
            return False
    centres = plan.T_world_object[:, plan.target, None, :3, 3]  # (T, 1, 3)
    uv_obj, z_obj = _project(K, plan.T_world_cam, centres)
    return bool(_in_view(uv_obj, z_obj, cfg.height, cfg.width, 4.0).all())


def _clear_of_the_scene(plan: ClipPlan, model: mujoco.MjModel, rigs: list[HandRig]) -> bool:
    """Whether, in every other frame, the hands sink at most PENETRATION_M into the table and the objects they do
    not hold, never touch the target of a reach, and keep HANDS_APART_M from each other."""
    data = mujoco.MjData(model)
    table = model.geom(SCENE_PREFIX + "table").id
    limits = {table: -PENETRATION_M}  # geom -> the least distance allowed
    for k, obj in enumerate(plan.layout.objects):
        if k != plan.target or plan.task == "reach":
            limits[model.geom(SCENE_PREFIX + obj.name).id] = 0.0 if k == plan.target else -PENETRATION_M
    object_adr = [int(model.joint(SCENE_PREFIX + o.name).qposadr[0]) for o in plan.layout.objects]
    geoms = np.concatenate([rig.geom_ids for rig in rigs])
    for t in range(0, len(plan.T_world_hand), 2):
        _set_state(model, data, rigs, plan, t, object_adr, forward=False)
        if any(mujoco.mj_geomDistance(model, data, int(g), other, 0.05, None) < least
               for other, least in limits.items() for g in geoms):
            return False
        if len(rigs) == 2 and _hands_distance_m(model, data, rigs) < HANDS_APART_M:
            return False
    return True


def _hands_distance_m(model: mujoco.MjModel, data: mujoco.MjData, rigs: list[HandRig]) -> float:
    """The least distance between the geoms of two hands (after kinematics), at most 0.1 m."""
    return min(mujoco.mj_geomDistance(model, data, int(a), int(b), 0.1, None)
               for a in rigs[0].geom_ids for b in rigs[1].geom_ids)


def _set_state(model: mujoco.MjModel, data: mujoco.MjData, rigs: list[HandRig], plan: ClipPlan, t: int,
               object_adr: list[int], forward: bool = True) -> None:
    """Objects and hands at frame ``t``; then ``mj_forward`` (for rendering) or only the kinematics."""
    data.qpos[:] = model.qpos0
    set_object_poses(data, object_adr, plan.T_world_object[t])
    for rig, (_, _, T_world_hand, curl) in zip(rigs, plan.hands()):
        rig.set_pose(data, T_world_hand[t], finger_flex(curl[t]))
    (mujoco.mj_forward if forward else mujoco.mj_kinematics)(model, data)


def _keypoints_world(plan: ClipPlan, model: mujoco.MjModel, rigs: list[HandRig]) -> list[np.ndarray]:
    """Each hand's keypoints (T, 21, 3) in the world frame."""
    data = mujoco.MjData(model)
    out = []
    for rig, (_, _, T_world_hand, curl) in zip(rigs, plan.hands()):
        points = []
        for T, c in zip(T_world_hand, curl):
            rig.set_pose(data, T, finger_flex(c))
            mujoco.mj_kinematics(model, data)
            points.append(rig.keypoints_world(data))
        out.append(np.array(points))
    return out


def clip_text(plan: ClipPlan) -> str:
    """A one-line description of the clip."""
    thing = plan.layout.objects[plan.target].phrase.split(" ", 1)[1]
    if plan.task == "bimanual_lift":
        return f"both hands lift the wide {thing} by its ends on a {plan.layout.table} table"
    if plan.task == "handover":
        return f"the right hand hands the {thing} to the left hand, which puts it down, on a {plan.layout.table} table"
    what = {"grasp_lift": f"grasps the {thing} and lifts it", "pick_place": f"picks up the {thing} and places it "
            "elsewhere", "push": f"pushes the {thing} across the table", "reach": f"reaches toward the {thing}"}
    return f"a {plan.hand.side} hand {what[plan.task]} on a {plan.layout.table} table"



def render_clip(plan: ClipPlan, cfg: HumanSimConfig) -> tuple[HandClip, SceneTruth]:
    """Render a planned clip: RGB, depth, hand mask, keypoints and the object segmentation."""
    layout, H, W = plan.layout, cfg.height, cfg.width
    model, rigs = _world(layout, [hand for _, hand, _, _ in plan.hands()], H, W)
    hand_geoms = np.concatenate([rig.geom_ids for rig in rigs])
    data = mujoco.MjData(model)
    object_adr = [int(model.joint(SCENE_PREFIX + o.name).qposadr[0]) for o in layout.objects]
    label_of_geom = np.zeros(model.ngeom + 1, dtype=np.uint8)  # geom id -> k + 1 for object k; index -1: none
    for k, obj in enumerate(layout.objects):
        label_of_geom[model.geom(SCENE_PREFIX + obj.name).id] = k + 1
    cams = SceneCameras(model, [SCENE_PREFIX + layout.cameras[0].name], H, W)
    rgb, depth, mask, seg = [], [], [], []
    keypoints: list[list[np.ndarray]] = [[] for _ in rigs]  # per hand, per frame (21, 3) in the camera
    try:
        for t, T_world_cam in enumerate(plan.T_world_cam):
            _set_state(model, data, rigs, plan, t, object_adr)
            rgb.append(cams.rgb(data, 0, T_world_cam))
            depth.append(cams.depth_m(data, 0, T_world_cam))
            labels = cams.geom_labels(data, 0, T_world_cam)
            mask.append(np.isin(labels, hand_geoms))
            seg.append(label_of_geom[labels])
            for rig, points in zip(rigs, keypoints):
                points.append((rig.keypoints_world(data) - T_world_cam[:3, 3]) @ T_world_cam[:3, :3])
    finally:
        cams.close()
    second = {} if len(rigs) == 1 else {"second_keypoints": np.array(keypoints[1]),
                                        "second_side": plan.second_hand.side}
    clip = HandClip(keypoints=np.array(keypoints[0]), fps=cfg.fps, K=intrinsics(layout.cameras[0].fovy, H, W),
                    image_size=(H, W), rgb=np.array(rgb), depth=np.array(depth), hand_mask=np.array(mask),
                    side=plan.hand.side, T_world_cam=plan.T_world_cam, text=clip_text(plan), **second)
    truth = SceneTruth(scene_xml=build_world(layout, None, H, W).to_xml(),
                       object_names=tuple(o.name for o in layout.objects), T_world_object=plan.T_world_object,
                       object_seg=np.array(seg), task=plan.task)
    return clip, truth


def simulate_clip(seed: int, index: int, cfg: HumanSimConfig = HumanSimConfig()) -> tuple[HandClip, SceneTruth]:
    """Clip ``index`` of the set with master ``seed``: same arguments, bit-identical arrays."""
    return render_clip(plan_clip(seed, index, cfg), cfg)


# ---------------------------------------------------------------------------------------------- datasets


def clip_name(index: int) -> str:
    return f"clip_{index:05d}"


def clip_summary(plan: ClipPlan, truth: SceneTruth) -> dict[str, Any]:
    """What summary.json says of one clip."""
    moved = truth.moved
    moving_pixels = np.isin(truth.object_seg, np.flatnonzero(moved) + 1)  # (T, H, W)
    camera = plan.layout.cameras[0]
    return {"task": plan.task, "side": "both" if plan.second_hand else plan.hand.side, "hand_length_scale": round(plan.hand.length_scale, 4),
            "objects": len(plan.layout.objects), "target": plan.layout.objects[plan.target].name,
            "moved": [n for n, m in zip(truth.object_names, moved) if m], "table": plan.layout.table,
            "camera": camera.name, "camera_distance_m": round(camera.distance_m, 4),
            "moving_object_pixel_share": float(moving_pixels.mean()),
            "moving_object_px_per_frame": float(moving_pixels.sum(axis=(1, 2)).mean())}


def _make_clip(seed: int, index: int, cfg: HumanSimConfig, out_dir: str) -> dict[str, Any]:
    plan = plan_clip(seed, index, cfg)
    clip, truth = render_clip(plan, cfg)
    save_simulated_clip(Path(out_dir) / f"{clip_name(index)}.npz", clip, truth)
    return {"name": clip_name(index), **clip_summary(plan, truth)}


def generate_clips(out_dir: str | os.PathLike, n_clips: int, seed: int = 0, cfg: HumanSimConfig = HumanSimConfig(),
                   workers: int = 1, on_clip: Callable[[dict[str, Any]], None] | None = None,
                   overwrite: bool = False) -> dict[str, Any]:
    """Write clips ``0..n_clips-1`` (``clip_00000.npz`` ...) and ``summary.json`` to ``out_dir``; return the summary.

    Clip i depends only on (seed, i, cfg), whatever the number of workers. The folder appears only when
    complete (a non-empty ``out_dir`` is an error unless ``overwrite``, which replaces it).
    """
    if n_clips < 1:
        raise H2RError(f"--clips must be at least 1 (got {n_clips})")
    if workers < 1:
        raise H2RError(f"--workers must be at least 1 (got {workers})")
    check_config(cfg)
    clips: list[dict[str, Any]] = []
    with atomic_dir(out_dir, overwrite) as out:
        jobs = [(seed, i, cfg, str(out)) for i in range(n_clips)]
        if workers == 1:
            results: Iterable[dict[str, Any]] = (_make_clip(*job) for job in jobs)
        else:
            pool = cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
            results = (f.result() for f in cf.as_completed([pool.submit(_make_clip, *job) for job in jobs]))
        try:
            for result in results:
                clips.append(result)
                if on_clip:
                    on_clip(result)
        finally:
            if workers > 1:
                pool.shutdown(cancel_futures=True)
        clips.sort(key=lambda c: c["name"])
        summary = {"seed": seed, "config": asdict(cfg), "clips": clips, "totals": _totals(clips),
                   "provenance": provenance()}
        save_json(out / SUMMARY_FILE, summary)
    return summary


def _totals(clips: list[dict[str, Any]]) -> dict[str, Any]:
    two_hands = [t for t in TWO_HAND_TASKS if any(c["task"] == t for c in clips)]  # listed when drawn
    return {"clips": len(clips), "tasks": {t: sum(c["task"] == t for c in clips) for t in TASKS + tuple(two_hands)},
            "sides": {s: sum(c["side"] == s for c in clips) for s in ("right", "left") + (("both",) if two_hands
                                                                                          else ())},
            "moving_object_pixel_share": float(np.mean([c["moving_object_pixel_share"] for c in clips])),
            "moving_object_px_per_frame": float(np.mean([c["moving_object_px_per_frame"] for c in clips])),
            "camera_distance_m": float(np.mean([c["camera_distance_m"] for c in clips]))}
