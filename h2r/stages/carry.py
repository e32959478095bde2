"""Decided carry: the static context with the object the end effector lifts or pushes moved along with it.

A world model that predicts the mean hedges on whether and where a touched object moves; this rule commits, on the
rendered streams alone (no object model, no physics), and hands the model a static context in which the object is
already where the hand takes it:

- contact: static-scene pixels whose depth lies within ``CONTACT_M`` of the end-effector depth drawn within
  ``CONTACT_PX`` (the end effector touches the scene there);
- grasp: from the first frame with contact, the object is what stands on the table there: the scene pixels over
  ``TABLE_GAP_M`` above the table plane (the scene depth's dominant plane) and within ``OBJECT_RADIUS_M`` of the
  contact, connected in the image to the contact pixels (none when that covers over ``MAX_REGION`` of the image);
- carry: the object moves with the centroid of the end-effector depth in the image; once the end effector has risen
  ``LIFT_M`` above its height at the grasp, until it comes back within ``PLACE_M`` of that height (put down), then
  it stays where it was left;
- push: until the lift, the end effector may push it along the table instead: in each frame in which the end
  effector moves horizontally (``PUSH_SPEED_M`` or more) with points below the object's top, level with it across
  that motion, the object goes on ahead of those points' leading edge, by at most as far as the end effector moved
  (a rigid translation, on the object's points seen in the scene depth). Pushed ``PUSHED_M`` or more, it moves so
  and not with the centroid, and when the end effector lets go (no contact for ``RELEASE_FRAMES`` frames) or rises
  it stays where it was pushed to (a pushed object is not then lifted); let go before lifting and pushed less, it
  was a brush and stays put.

Its place (``HOLE_PX`` wider) shows the static frame inpainted. Heights and the horizontal are along the robot base's
z axis (the base stands on the table plane). For two arms the end-effector depth of both hands counts as one (a
two-handed lift moves with the hands' centroid).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from h2r.errors import H2RError
from h2r.formats.bimanual_trajectory import BimanualTrajectory
from h2r.formats.hand_clip import HandClip
from h2r.formats.streams import StreamsBundle
from h2r.formats.trajectory import Trajectory
from h2r.stages.robot_rendering import camera_poses_of_base
from render import Camera
from retarget.errors import RetargetError
from retarget.placement import table_plane

CONTACT_M = 0.04
CONTACT_PX = 3
TABLE_GAP_M = 0.005
HOLE_PX = 3  # the object's place, inpainted, reaches this far past it (its foot below TABLE_GAP_M, its rim)
OBJECT_RADIUS_M = 0.15
MAX_REGION = 0.15
RELEASE_FRAMES = 3
LIFT_M = 0.03
PLACE_M = 0.015
PUSH_SPEED_M = 0.002  # per frame: slower horizontal motion pushes nothing (a grasp's descent, noise)
PUSH_LEVEL_M = 0.005  # the end effector's points count this far past the object's sides across the push
PUSHED_M = 0.03


@dataclass(frozen=True)
class Carry:
    """What the rule decided: the object is carried (or, ``pushed``, pushed) over frames ``[start, end)`` and left
    where it was at ``end`` (``start`` None: nothing moved); its size in pixels, and its last image offset (x, y) in
    pixels."""

    start: int | None = None
    end: int | None = None
    object_px: int = 0
    offset_px: tuple[float, float] = (0.0, 0.0)
    pushed: bool = False
    pushed_m: float = 0.0  # how far the end effector pushed it before lifting it or letting go

    def report(self) -> dict:
        """JSON-ready fields."""
        return {**dataclasses.asdict(self), "offset_px": list(self.offset_px)}


def contact_pixels(eef_depth_m: np.ndarray, scene_depth_m: np.ndarray) -> np.ndarray:
    """(H, W) bool: scene pixels within ``CONTACT_M`` of an end-effector depth drawn within ``CONTACT_PX``."""
    drawn = eef_depth_m > 0
    kernel = np.ones((2 * CONTACT_PX + 1,) * 2, np.uint8)
    nearest = cv2.erode(np.where(drawn, eef_depth_m, np.inf).astype(np.float32), kernel)
    farthest = cv2.dilate(np.where(drawn, eef_depth_m, -np.inf).astype(np.float32), kernel)
    known = scene_depth_m > 0
    return known & np.isfinite(nearest) & (scene_depth_m >= nearest - CONTACT_M) & \
        (scene_depth_m <= farthest + CONTACT_M)


def standing_points(scene_depth_m: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) camera-frame points of the scene depth and (H, W) bool: those over ``TABLE_GAP_M`` above the table
    (the depth's dominant plane; none without one)."""
    v, u = np.indices(scene_depth_m.shape)
    points = camera.backproject(u, v, scene_depth_m)
    try:
        up, table_m = table_plane(scene_depth_m, camera.K)
    except RetargetError:  # no plane: nothing to stand on, no object to lift
        return points, np.zeros(scene_depth_m.shape, bool)
    return points, (scene_depth_m > 0) & (points @ up - table_m > TABLE_GAP_M)


def object_region(points: np.ndarray, above: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """(H, W) bool: of the scene ``points`` standing ``above`` the table (`standing_points`), those within
    ``OBJECT_RADIUS_M`` of the mean point of the ``seeds (N, 2)`` (row, column) that stand, connected in the image to
    one of them; empty when that covers over ``MAX_REGION`` of the image or no seed stands."""
    on_object = seeds[above[seeds[:, 0], seeds[:, 1]]]
    if not len(on_object):
        return np.zeros_like(above)
    centre = points[on_object[:, 0], on_object[:, 1]].mean(axis=0)
    standing = above & (np.linalg.norm(points - centre, axis=-1) < OBJECT_RADIUS_M)
    _, labels = cv2.connectedComponents(standing.astype(np.uint8), connectivity=8)
    region = np.isin(labels, np.unique(labels[on_object[:, 0], on_object[:, 1]])) & standing
    return region if region.mean() <= MAX_REGION else np.zeros_like(region)


def _centroid(eef_depth_m: np.ndarray) -> np.ndarray | None:
    ys, xs = np.nonzero(eef_depth_m > 0)
    return np.array([xs.mean(), ys.mean()]) if len(xs) else None


def _moved(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(N, 3) ``points`` (N, 3) through the pose ``T`` (4, 4)."""
    return points @ T[:3, :3].T + T[:3, 3]


def _drawn_points(depth_m: np.ndarray, camera: Camera, T_base_cam: np.ndarray) -> np.ndarray:
    """(N, 3) robot-base-frame points of the drawn pixels of ``depth_m`` (H, W) seen by ``camera`` at
    ``T_base_cam`` (4, 4)."""
    v, u = np.nonzero(depth_m > 0)
    return _moved(camera.backproject(u, v, depth_m[v, u]), T_base_cam)


def push_step(object_base: np.ndarray, eef_before: np.ndarray, eef_now: np.ndarray) -> np.ndarray:
    """(3,) how far the end effector, its points ``eef_before`` then ``eef_now`` (N, 3) in the base frame, pushes
    the object of points ``object_base`` (M, 3) along the table in one frame: how far its leading edge (of the
    points below the object's top) passed the object's near side, at most its travel (zero where the rule of the
    module docstring sees no push, or the object lies behind those points)."""
    if not len(eef_before) or not len(eef_now) or not len(object_base):
        return np.zeros(3)
    motion = eef_now.mean(axis=0) - eef_before.mean(axis=0)
    motion[2] = 0.0
    travel = float(np.linalg.norm(motion))
    if travel < PUSH_SPEED_M:
        return np.zeros(3)
    along = motion / travel
    across = np.array([-along[1], along[0], 0.0])
    low = eef_now[eef_now[:, 2] < object_base[:, 2].max()]
    if not len(low):
        return np.zeros(3)
    side = object_base @ across
    level = object_base[(side >= (low @ across).min() - PUSH_LEVEL_M) & (side <= (low @ across).max() + PUSH_LEVEL_M)]
    if not len(level):
        return np.zeros(3)
    if (level @ along).max() < (low @ along).min():  # behind the end effector
        return np.zeros(3)
    return float(np.clip((low @ along).max() - (level @ along).min(), 0.0, travel)) * along


def carry_video(static_rgb: np.ndarray, scene_depth_m: np.ndarray, eef_depth_m: np.ndarray, K: np.ndarray,
                T_cam_base: np.ndarray) -> tuple[np.ndarray, Carry]:
    """(T, H, W, 3) uint8: the static frames with the grasped or pushed object moved by the rule of the module
    docstring (``static_rgb`` and ``scene_depth_m`` T or 1 frames, ``eef_depth_m`` (T, H, W), ``K`` (3, 3) their
    intrinsics, ``T_cam_base`` (T, 4, 4) or (4, 4) the robot base in the camera's frame), and what was moved."""
    T, H, W = eef_depth_m.shape
    camera = Camera(K, H, W)
    T_cam_base = np.broadcast_to(T_cam_base, (T, 4, 4))
    T_base_cam = np.linalg.inv(T_cam_base)
    static = np.broadcast_to(static_rgb, (T, H, W, 3))
    scene = np.broadcast_to(scene_depth_m, (T, H, W))
    eef = [_drawn_points(eef_depth_m[t], camera, T_base_cam[t]) for t in range(T)]
    heights = np.array([points[:, 2].mean() if len(points) else np.nan for points in eef])  # (T,) NaN: none drawn
    stood = {}  # scene frame -> its `standing_points` (a fixed camera's one scene frame: found once)
    out = static.copy()
    region, grasped_at, lifted, placed, offset, missed, placed_at = None, 0, False, False, np.zeros(2), 0, T
    for t in range(T):
        touching = contact_pixels(eef_depth_m[t], scene[t])
        if region is None and touching.any() and not placed:
            key = t if len(scene_depth_m) > 1 else 0
            if key not in stood:
                stood[key] = standing_points(scene[t], camera)
            region = object_region(*stood[key], np.argwhere(touching))
            start = _centroid(eef_depth_m[t])
            if not region.any() or start is None:
                region = None
                continue
            image, grasped_at, lifted, missed, offset = np.array(static[t]), t, False, 0, np.zeros(2)
            place = cv2.dilate(region.astype(np.uint8), np.ones((2 * HOLE_PX + 1,) * 2, np.uint8)) > 0
            hole = cv2.inpaint(image, place.astype(np.uint8) * 255, 5, cv2.INPAINT_TELEA)
            height0 = heights[t]
            object_base = _moved(stood[key][0][region], T_base_cam[t])
            centre, pushed = object_base.mean(axis=0), np.zeros(3)
        if region is None:
            continue
        rise = heights[t] - height0
        missed = 0 if touching.any() or lifted else missed + 1
        if not lifted and not placed and t > grasped_at:
            pushed = pushed + push_step(object_base + pushed, eef[t - 1], eef[t])
        was_pushed = bool(np.linalg.norm(pushed) >= PUSHED_M)
        if was_pushed and not lifted and not placed:
            ends = camera.project(_moved(np.stack([centre, centre + pushed]), T_cam_base[t]))
            offset = ends[1] - ends[0]
        if not lifted and not placed and (missed > RELEASE_FRAMES or (was_pushed and rise > LIFT_M)):
            if not was_pushed:  # let go before lifting, not pushed: a brush, it stays put
                out[grasped_at:t] = static[grasped_at:t]
                region = None
                continue
            placed, placed_at = True, t - missed + 1  # let go or risen after a push: it stays where pushed to
        lifted = lifted or (not placed and rise > LIFT_M)
        now = _centroid(eef_depth_m[t])
        if not was_pushed and not placed and now is not None:
            offset = now - start
        if lifted and not placed and rise < PLACE_M:  # put down here: it stays where the hand is now
            placed, placed_at = True, t + 1
        shift = np.float32([[1, 0, offset[0]], [0, 1, offset[1]]])
        moved = cv2.warpAffine(image, shift, (W, H), flags=cv2.INTER_LINEAR)
        moved_region = cv2.warpAffine(region.astype(np.uint8), shift, (W, H), flags=cv2.INTER_NEAREST) > 0
        out[t] = np.where(moved_region[..., None], moved, np.where(place[..., None], hole, static[t]))
    if region is None:
        return out, Carry()
    return out, Carry(grasped_at, placed_at, int(region.sum()), (float(offset[0]), float(offset[1])),
                      pushed=was_pushed and not lifted, pushed_m=float(np.linalg.norm(pushed)))


def carried_static(static_rgb: np.ndarray, scene_depth_m: np.ndarray, eef_depth_m: np.ndarray, camera: Camera,
                   T_cam_base: np.ndarray, T_world_cam: np.ndarray | None = None) -> tuple[np.ndarray, Carry]:
    """`carry_video` of streams in ``camera``, the robot base at ``T_cam_base`` (4, 4) (for a moving camera, at its
    first frame, the camera's path ``T_world_cam (T, 4, 4)``)."""
    T_cam_base_t = camera_poses_of_base(T_cam_base, len(eef_depth_m), T_world_cam)
    return carry_video(static_rgb, scene_depth_m, eef_depth_m, camera.K, T_cam_base_t)


def carry_bundle(bundle: StreamsBundle, trajectory: Trajectory | BimanualTrajectory,
                 clip: HandClip | None = None) -> tuple[StreamsBundle, Carry]:
    """``bundle`` (rendered along ``trajectory`` in ``clip``'s camera; ``clip`` needed for a moving camera only)
    with its static context replaced by the decided carry, one frame per clip frame; heights along the z axis of
    the (first) robot base."""
    arm = trajectory.arms["right"] if isinstance(trajectory, BimanualTrajectory) else trajectory
    T_world_cam = None
    if bundle.meta.get("camera") == "moving":
        if clip is None:
            raise H2RError("the decided carry of a moving camera's streams needs the clip (its camera path); give it")
        T_world_cam = clip.T_world_cam
    camera = Camera(bundle.meta["K"], *bundle.eef_depth.shape[1:])
    static_rgb, carry = carried_static(bundle.static_rgb, bundle.scene_depth, bundle.eef_depth, camera,
                                       arm.T_cam_base, T_world_cam)
    return dataclasses.replace(bundle, static_rgb=static_rgb), carry
