"""Grasp-aware retargeting: the objects of a clip as signed-distance primitives, and the grasp targets.

An object is one primitive (``KINDS``, sizes in MuJoCo's geom convention: box half-extents; sphere radius;
cylinder radius and half-height along z; capsule radius and half-length along z; ellipsoid radii) posed per
frame in the keypoints' camera frame (signed distances: :func:`signed_distance_expr`).

The hand *holds* an object during a run of frames in which one of its keypoints lies within
``RetargetConfig.grasp_contact_m`` of the object's surface and the object moves and leaves its support (it rises or
sinks ``LIFTED_M``; the human's fingertips may rest on the table beside it, so their contacts are not copied). (An
object that moves without leaving its support is *pushed*: over the run the hand follows the human's and no grasp
term acts on it; kept out of it, the robot could not push it.) The robot then makes its own grasp, fixed in
the object's frame for the run: the thumb (a gripper's first finger) where the grasp axis (:func:`grasp_axis`)
leaves the object, the other fingers side by side where its opposite leaves it (for a palm-down hand, with
``RetargetConfig.grasp_low_m``, rays from up to that far below its centre), each fingertip's centre
``grasp_pad_m - grasp_squeeze_m`` out from the surface, i.e. its pad commanded ``grasp_squeeze_m`` into the
object: the position-controlled hand then presses on it, the force that holds it. Over ``grasp_lead_s`` before
the hold the fingertips are drawn (the weight ramping up over its first half, so that they take the hand over from
the human's wrist at an even pace) to a pre-grasp: the contacts moved ``grasp_clearance_m`` out from the surface
and twice that back against the approach (the human palm normal); over its second half from there along the
approach to beside the contacts, then in to a standoff ``grasp_standoff_m`` off the surface (not onto it: the hand
arrives open round the object, clear of it by more than its controller's tracking error), closing onto the grip
when the hold starts; after the hold the same in reverse. While the fingertips are drawn to contacts the robot's
wrist and finger shape are free of the human's (the robot's hand is not the human's: wrist to wrist, a gripper's
fingers would stand in the object), and its approach axis (``RetargetSpec.approach_axis``) follows the human palm
normal. In every frame the robot's other fingertip
and intermediate points (``collision_radius_m`` spheres) and its palm and finger spheres
(``RetargetSpec.palm_spheres``, ``finger_spheres``) keep out of the nearest object; while holding, jointed
fingers' spheres no deeper than the pads are commanded (a gripper's rigid fingers: free); away from a hold and its
lead-in, ``grasp_margin_m`` farther off (the controller's tracking error). Only as many fingers as fit across the
object (``FINGER_SPREAD``) touch it; the others keep out of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from retarget.errors import RetargetError
from retarget.spec import THUMB_TIP, RetargetConfig, RetargetSpec

KINDS = ("box", "sphere", "cylinder", "capsule", "ellipsoid")
MOVED_M = 0.005  # an object held moves this far within a run of frames the hand is at it ...
LIFTED_M = 0.01  # ... and rises or sinks this far, along UP (else it slid on its support: a push)
FINGER_SPACING_M = 0.02  # fingers (not the thumb) side by side on the object, this far apart ...
FINGER_SPREAD = 0.6  # ... over at most this share of its width: as many fingers as fit (the rest stay off it)
LOW_SHARE = 0.4  # contacts below an object's centre by at most this share of its half-height (`_depth_m`)
UP = np.array([0.0, 0.0, 1.0])  # the robot base stands upright (retarget.placement)
EPS_M2 = 1e-12  # keeps norms differentiable at zero
MIN_SIZE_M = 1e-4  # guards divisions by the sizes of a kind not selected
PARAMS_PER_OBJECT = 9 + 3 + 3 + len(KINDS)  # R (column-major), p, size, one-hot kind


@dataclass(frozen=True, eq=False)
class ObjectGeometry:
    """One rigid object of a clip: a primitive of ``kind`` and ``size_m``, at ``T_cam_object`` in each frame."""

    name: str
    kind: str
    size_m: np.ndarray  # (3,) metres, MuJoCo geom size convention (module docstring)
    T_cam_object: np.ndarray  # (T, 4, 4) the primitive's frame in the keypoints' camera frame

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise RetargetError(f"object {self.name!r} has kind {self.kind!r}; expected one of {', '.join(KINDS)}")
        size = np.asarray(self.size_m, dtype=float).reshape(-1)
        needed = {"box": 3, "sphere": 1, "cylinder": 2, "capsule": 2, "ellipsoid": 3}[self.kind]
        if size.size != 3 or not np.all(size[:needed] > 0):
            raise RetargetError(f"object {self.name!r}: size_m must hold 3 values, the first {needed} positive")
        poses = np.asarray(self.T_cam_object, dtype=float)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4) or not np.isfinite(poses).all():
            raise RetargetError(f"object {self.name!r}: T_cam_object must be finite (T, 4, 4), got {poses.shape}")
        object.__setattr__(self, "size_m", size)
        object.__setattr__(self, "T_cam_object", poses)

    def params(self) -> np.ndarray:
        """``(T, PARAMS_PER_OBJECT)``: rotation (column-major), position, size, one-hot kind per frame."""
        T = len(self.T_cam_object)
        one_hot = np.eye(len(KINDS))[KINDS.index(self.kind)]
        return np.concatenate([self.T_cam_object[:, :3, :3].transpose(0, 2, 1).reshape(T, 9),
                               self.T_cam_object[:, :3, 3], np.tile(self.size_m, (T, 1)),
                               np.tile(one_hot, (T, 1))], axis=1)


def _norm(v) -> ca.SX:
    return ca.sqrt(ca.dot(v, v) + EPS_M2)


def _primitive_distances(x: ca.SX, size: ca.SX) -> list[ca.SX]:
    """Signed distances of a local point ``x`` (3,) to each of ``KINDS`` with sizes ``size`` (3,)."""
    s = ca.fmax(size, MIN_SIZE_M)
    q = ca.fabs(x) - s
    box = _norm(ca.fmax(q, 0)) + ca.fmin(ca.fmax(q[0], ca.fmax(q[1], q[2])), 0)
    sphere = _norm(x) - s[0]
    d = ca.vertcat(ca.sqrt(x[0] ** 2 + x[1] ** 2 + EPS_M2) - s[0], ca.fabs(x[2]) - s[1])
    cylinder = _norm(ca.fmax(d, 0)) + ca.fmin(ca.fmax(d[0], d[1]), 0)
    capsule = _norm(x - ca.vertcat(0, 0, ca.fmin(ca.fmax(x[2], -s[1]), s[1]))) - s[0]
    k0, k1 = _norm(x / s), _norm(x / (s * s))
    ellipsoid = k0 * (k0 - 1) / ca.fmax(k1, 1e-9)  # a bound, exact on the surface (Quilez)
    return [box, sphere, cylinder, capsule, ellipsoid]


def signed_distance_expr(point: ca.SX, params: ca.SX) -> ca.SX:
    """Signed distance (m, negative inside) of ``point`` (3,) to the object packed in ``params`` (see
    :meth:`ObjectGeometry.params`); the point and the object in the same frame."""
    R, p, size, one_hot = ca.reshape(params[0:9], 3, 3), params[9:12], params[12:15], params[15:15 + len(KINDS)]
    distances = _primitive_distances(R.T @ (point - p), size)
    return sum(one_hot[k] * distances[k] for k in range(len(KINDS)))


def _distance_function() -> ca.Function:
    point, params = ca.SX.sym("point", 3), ca.SX.sym("object", PARAMS_PER_OBJECT)
    distance = signed_distance_expr(point, params)
    return ca.Function("signed_distance", [point, params], [distance, ca.gradient(distance, point)])


_DISTANCE = _distance_function()


def signed_distance(points: np.ndarray, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(distance (N,), gradient (N, 3))`` of points ``(N, 3)`` to objects ``params (N, PARAMS_PER_OBJECT)``."""
    points, params = np.atleast_2d(points), np.atleast_2d(params)
    n = len(points)
    distance, gradient = _DISTANCE.map(n)(points.T, np.broadcast_to(params, (n, PARAMS_PER_OBJECT)).T)
    return np.array(distance).reshape(n), np.array(gradient).T.reshape(n, 3)


@dataclass(frozen=True)
class GraspTargets:
    """Per frame: the object nearest the hand, whether the hand holds or pushes it, and the robot's contact targets."""

    object_params: np.ndarray  # (T, PARAMS_PER_OBJECT) the nearest (or held) object, robot base frame
    held: np.ndarray  # (T,) bool: the hand holds it
    approach: np.ndarray  # (T,) in [0, 1]: ramps up over grasp_lead_s before a hold, down after it: the pre-grasp
    contact_base: np.ndarray  # (T, F, 3) robot fingertip centre targets while held or approaching (base frame)
    touching: np.ndarray  # (T, F) bool: the fingers with a contact (`contact_fingers`); the others stay off the object
    object_index: np.ndarray  # (T,) index into the objects given
    pushed: np.ndarray  # (T,) bool: the hand pushes it (it moves, not lifted): the hand follows the human's, no grasp terms

    @property
    def num_frames(self) -> int:
        return len(self.held)


def _in_base(obj: ObjectGeometry, T_base_cam: np.ndarray) -> np.ndarray:
    moved = ObjectGeometry(obj.name, obj.kind, obj.size_m, T_base_cam @ obj.T_cam_object)
    return moved.params()


def half_extents(params: np.ndarray) -> np.ndarray:
    """(3,) half-extents along the primitive's own axes."""
    r, h = params[12], params[13]
    kind = KINDS[int(np.argmax(params[15:15 + len(KINDS)]))]
    return {"box": params[12:15], "sphere": np.full(3, r), "cylinder": np.array([r, r, h]),
            "capsule": np.array([r, r, h + r]), "ellipsoid": params[12:15]}[kind]


def half_extent_along(params: np.ndarray, direction: np.ndarray) -> float:
    """Half the object's extent along the unit ``direction`` (base frame), as its `half_extents` ellipsoid's."""
    R = params[:9].reshape(3, 3).T
    return float(np.linalg.norm((R.T @ direction) * half_extents(params)))


def _surface_along(params: np.ndarray, origin: np.ndarray, direction: np.ndarray, iterations: int = 40
                   ) -> np.ndarray:
    """Where rays from ``origin (N, 3)`` inside an object along unit ``direction (N, 3)`` leave it (bisection)."""
    lo, hi = np.zeros(len(origin)), np.full(len(origin), 1.0)
    params = np.tile(params, (len(origin), 1))
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        inside = signed_distance(origin + mid[:, None] * direction, params)[0] < 0
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return origin + hi[:, None] * direction


def grasp_axis(params: np.ndarray, approach: np.ndarray, thumb_side: np.ndarray) -> np.ndarray:
    """The unit direction (base frame) from the object's centre toward the thumb's contact: across the object's
    narrowest extent among its axes at least 45° from the ``approach`` direction (the palm normal), signed
    toward ``thumb_side``; across round objects, perpendicular to both their axis and the approach."""
    R, half = params[:9].reshape(3, 3).T, half_extents(params)
    kind = KINDS[int(np.argmax(params[15:15 + len(KINDS)]))]
    across = np.abs(R.T @ approach) < np.sqrt(0.5)
    candidates = [k for k in range(3) if across[k]] or [int(np.argmin(np.abs(R.T @ approach)))]
    k = min(candidates, key=lambda i: half[i])
    axis = R[:, k] - approach * (R[:, k] @ approach)
    if kind in ("sphere", "cylinder", "capsule") and k < 2:  # round about the z axis: any direction in that plane
        perpendicular = np.cross(R[:, 2], approach)
        if np.linalg.norm(perpendicular) > 0.3:
            axis = perpendicular
    axis = _unit(axis)
    return axis if axis @ thumb_side >= 0 else -axis


def contact_fingers(params: np.ndarray, tangent: np.ndarray, thumb: int, fingers: int) -> np.ndarray:
    """``(F,)`` bool: the thumb and as many of the other fingers, in order, as fit ``FINGER_SPACING_M`` apart across
    ``FINGER_SPREAD`` of the object's width along ``tangent`` (its ellipsoid's: exact for round objects)."""
    width_m = 2 * half_extent_along(params, tangent)
    others = [i for i in range(fingers) if i != thumb]
    fit = int(np.clip(1 + np.floor(FINGER_SPREAD * width_m / FINGER_SPACING_M), 1, max(1, len(others))))
    active = np.zeros(fingers, dtype=bool)
    active[others[:fit]] = True
    if thumb >= 0:
        active[thumb] = True
    return active


def _local_contacts(params: np.ndarray, approach: np.ndarray, thumb_side: np.ndarray, thumb: int, fingers: int,
                    gap_m: float, squeeze_m: float, standoff_m: float, clearance_m: float, low_m: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``(way_in (4, F, 3), active (F,))``: targets in the object's frame on the way in (pre-grasp, beside, standoff,
    grip) for the fingers that touch it (`contact_fingers`). Grip: the thumb where :func:`grasp_axis` leaves the
    object, the other fingers side by side where its opposite does (both rays `_depth_m` below its centre), ``gap_m``
    out; standoff: ``squeeze_m + standoff_m`` further out; beside: ``clearance_m`` out from the touch point (grip plus
    ``squeeze_m``); pre-grasp: that moved back ``2 clearance_m`` against ``approach``."""
    T_obj = _poses(params)
    axis = grasp_axis(params, approach, thumb_side)
    tangent = _unit(np.cross(axis, approach)) if np.linalg.norm(np.cross(axis, approach)) > 1e-6 else \
        _unit(np.cross(axis, UP))
    active = contact_fingers(params, tangent, thumb, fingers)
    others = [i for i in range(fingers) if i != thumb and active[i]]
    origins = np.tile(T_obj[:3, 3] - _depth_m(params, approach, low_m) * UP, (fingers, 1))
    directions = np.tile(-axis, (fingers, 1))
    for j, i in enumerate(others):
        origins[i] += (j - (len(others) - 1) / 2) * FINGER_SPACING_M * tangent
    if thumb >= 0:
        directions[thumb] = axis
    surface = _surface_along(params, origins, directions)
    normal = _unit(signed_distance(surface, np.tile(params, (fingers, 1)))[1])
    touch = surface + (gap_m + squeeze_m) * normal
    beside = touch + clearance_m * normal
    way_in = np.stack([beside - 2 * clearance_m * approach, beside, touch + standoff_m * normal,
                       surface + gap_m * normal])
    return (way_in - T_obj[:3, 3]) @ T_obj[:3, :3], active


def _depth_m(params: np.ndarray, approach: np.ndarray, low_m: float) -> float:
    """How far below the object's centre a hand grasping along ``approach`` puts its contacts: ``LOW_SHARE`` of the
    object's half-height times how much the approach points down, at most ``low_m`` (a palm-down hand's fingers then
    wrap round a low object below its widest section instead of closing over its top; from the side: at the centre)."""
    return min(low_m, LOW_SHARE * max(0.0, float(-approach @ UP)) * half_extent_along(params, UP))


def _lead_in(frames: int, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """``(weight, progress)`` over the ``frames`` before a hold: over the first half the weight ``a`` rises from 0 to 1
    while the targets are the pre-grasp (progress 0), then the targets go along the way in to the standoff
    (progress 0 -> 1). The contacts' pull (``a² ratio``, ``ratio`` = their weight over the human's) takes over from
    the human's (``(1 - a)²``) at an even pace, ``a² ratio / ((1 - a)² + a² ratio)`` rising linearly: a linear ``a``
    hands the hand over within two or three frames, and the arm races there at its velocity limits."""
    u = (np.arange(frames) + 1) / frames
    share = np.minimum(1.0, 2 * u)
    balance = np.sqrt(share / (ratio * np.maximum(1.0 - share, 1e-12)))
    return np.where(share < 1.0, balance / (1.0 + balance), 1.0), np.clip(2 * u - 1, 0.0, 1.0)


def _along(points: np.ndarray, progress: float) -> np.ndarray:
    """The point ``progress`` (0 to 1) of the way along the polyline ``points (K, ...)``, equal time per leg."""
    x = progress * (len(points) - 1)
    k = min(int(x), len(points) - 2)
    return points[k] + (x - k) * (points[k + 1] - points[k])


def grasp_targets(keypoints: np.ndarray, valid: np.ndarray, objects: list[ObjectGeometry], T_cam_base: np.ndarray,
                  R_base_palm: np.ndarray, spec: RetargetSpec, config: RetargetConfig, fps: float) -> GraspTargets:
    """Grasp targets from camera-frame keypoints ``(T, 21, 3)``, ``objects`` and the robot palm's target
    orientations ``R_base_palm (T, 3, 3)``.

    A hold is a run of frames in which some keypoint lies within ``grasp_contact_m`` of an object's surface
    and during which that object moves (``MOVED_M``) off its support (``LIFTED_M``; moved without it: a push). The
    contacts, fixed in the object's frame for the run, are the robot's own grasp (:func:`grasp_axis`), not the
    human's fingertips (which may rest on the table).
    """
    T = len(keypoints)
    for obj in objects:
        if len(obj.T_cam_object) != T:
            raise RetargetError(f"object {obj.name!r} has {len(obj.T_cam_object)} poses but the clip {T} frames")
    T_base_cam = np.linalg.inv(T_cam_base)
    params = np.stack([_in_base(obj, T_base_cam) for obj in objects], axis=1)  # (T, N, P)
    points = np.einsum("ij,tkj->tki", T_base_cam[:3, :3], np.nan_to_num(keypoints)) + T_base_cam[:3, 3]  # (T, 21, 3)
    N = len(objects)
    distance = signed_distance(np.repeat(points[:, None], N, axis=1).reshape(-1, 3),
                               np.repeat(params[:, :, None], 21, axis=2).reshape(-1, PARAMS_PER_OBJECT))[0]
    distance = np.where(valid[:, None], distance.reshape(T, N, 21).min(axis=2), np.inf)  # (T, N)
    nearest = np.argmin(distance, axis=1)
    object_params = params[np.arange(T), nearest].copy()
    F = len(spec.fingertip_frames)
    held, pushed, approach = np.zeros(T, dtype=bool), np.zeros(T, dtype=bool), np.zeros(T)
    contact, touching = np.zeros((T, F, 3)), np.zeros((T, F), dtype=bool)
    thumb = spec.fingertip_keypoints.index(THUMB_TIP) if THUMB_TIP in spec.fingertip_keypoints else -1
    gap = config.grasp_pad_m - config.grasp_squeeze_m
    lead = max(1, round(config.grasp_lead_s * fps))
    runs = []
    for k in range(N):
        for start, stop in _runs(distance[:, k] <= config.grasp_contact_m):
            path = params[start:stop, k, 9:12]
            if np.linalg.norm(path - path[0], axis=1).max() <= MOVED_M:
                continue
            if np.ptp(path @ UP) > LIFTED_M:
                runs.append((start, stop, k))
            else:
                pushed[start:stop] = True
                object_params[start:stop], nearest[start:stop] = params[start:stop, k], k
    weight_in, progress_in = _lead_in(lead, config.grasp_point / config.fingertip)
    for start, stop, k in runs:
        way_in, active = _local_contacts(params[start, k], R_base_palm[start][:, 0], R_base_palm[start][:, 1], thumb,
                                         F, gap, config.grasp_squeeze_m, config.grasp_standoff_m,
                                         config.grasp_clearance_m, config.grasp_low_m)
        held[start:stop] = True
        before = np.arange(start - lead, start)
        after = np.arange(stop + lead - 1, stop - 1, -1)  # the lead-in backwards: the hand backs off the object
        phases = [(np.arange(start, stop), np.ones(stop - start), np.ones(stop - start), way_in[-1])]
        phases += [(frames, weight_in, progress_in, None) for frames in (before, after)]
        for frames, weight, progress, local in phases:
            keep = (frames >= 0) & (frames < T)
            if local is None:
                keep &= ~held[np.clip(frames, 0, T - 1)]
            for t, w, u in zip(frames[keep], weight[keep], progress[keep]):
                if not held[t]:
                    if w < approach[t]:
                        continue
                    approach[t] = w
                target = local if local is not None else _along(way_in[:-1], u)
                T_t = _poses(params[t, k])
                contact[t] = target @ T_t[:3, :3].T + T_t[:3, 3]
                touching[t] = active
                object_params[t], nearest[t] = params[t, k], k
    approach[held] = 0.0
    pushed &= ~held & (approach == 0)
    return GraspTargets(object_params=object_params, held=held, approach=approach, contact_base=contact,
                        touching=touching, object_index=nearest, pushed=pushed)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _poses(params: np.ndarray) -> np.ndarray:
    """The (4, 4) pose packed in one object's params."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = params[:9].reshape(3, 3).T, params[9:12]
    return T


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of each run of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[::2], edges[1::2]))
