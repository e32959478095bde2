"""Robot rendering (the paper's ``Π_R``): a registry ``Robot`` + ``q (T, nq)`` + camera → ``RobotStreams``.

The robot's visual meshes are simplified once (99% of the surface within 2 mm for arm links and 0.5 mm
for the hand or gripper, see ``render.mesh.simplify``; measured against ray casting of the original
meshes at 480x832: about 1% of robot pixels change, median depth change 0.6 mm) and cached on disk under the h2r cache (``render-meshes``), keyed by the assembled URDF; the uploaded GPU
(or llvmpipe) buffers are kept per robot and image size for the life of the process.

Several arms, each on its own base (a two-arm robot: right, then left), render in one pass (`render_arms_streams`):
their parts share one rasteriser, so the segmentation tells the arms apart (`segment_arm_links`) and the
end-effector depth holds every hand.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence

import numpy as np

from h2r.errors import H2RError
from h2r.robots import Robot
from h2r.robots.meshes import cache_dir, cached_npz, digest
from render import Camera, MeshPart, Rasterizer, RenderError, RobotStreams, part_from_trimesh, simplify

SIMPLIFY_TOLERANCE_M = 2e-3  # arm links, p99 surface deviation
EEF_SIMPLIFY_TOLERANCE_M = 0.5e-3  # the hand or gripper, where contact happens (and meshes are small)
_CACHE_VERSION = 3


def _decode_parts(data: dict[str, np.ndarray]) -> tuple[MeshPart, ...]:
    return tuple(MeshPart(str(name), data[f"vertices_{i}"], data[f"faces_{i}"], data[f"rgb_{i}"], bool(eef))
                 for i, (name, eef) in enumerate(zip(data["names"].tolist(), data["is_eef"])))


def _encode_parts(parts: tuple[MeshPart, ...]) -> dict[str, np.ndarray]:
    arrays = {"names": np.array([p.name for p in parts]), "is_eef": np.array([p.is_eef for p in parts])}
    for i, p in enumerate(parts):
        arrays.update({f"vertices_{i}": p.vertices, f"faces_{i}": p.faces, f"rgb_{i}": p.vertex_rgb})
    return arrays


def robot_parts(robot: Robot, tolerance_m: float = SIMPLIFY_TOLERANCE_M) -> tuple[MeshPart, ...]:
    """The robot's visual geometries as simplified ``MeshPart``s, in ``Robot.link_poses`` order
    (arm links within ``tolerance_m``, end-effector links within ``EEF_SIMPLIFY_TOLERANCE_M``)."""
    return _robot_parts(robot, tolerance_m)


@functools.lru_cache(maxsize=16)
def _robot_parts(robot: Robot, tolerance_m: float) -> tuple[MeshPart, ...]:
    key = digest(robot.urdf_xml, tolerance_m, EEF_SIMPLIFY_TOLERANCE_M, _CACHE_VERSION)

    def build() -> tuple[MeshPart, ...]:
        return tuple(simplify(part_from_trimesh(g.mesh, g.link, g.is_eef, g.placement),
                              min(tolerance_m, EEF_SIMPLIFY_TOLERANCE_M) if g.is_eef else tolerance_m)
                     for g in robot.visual_geometries())

    return cached_npz(cache_dir("render-meshes") / f"{robot.name}-{key}.npz", build, _encode_parts, _decode_parts,
                      damaged=(H2RError, RenderError, KeyError, ValueError))


@functools.lru_cache(maxsize=4)
def _rasterizer(robots: tuple[Robot, ...], height: int, width: int, pid: int) -> Rasterizer:
    """One per process (``pid``): an OpenGL context does not survive a fork into pool workers."""
    return Rasterizer([part for robot in robots for part in robot_parts(robot)], height, width)


def camera_poses_of_base(T_cam_base: np.ndarray, num_frames: int, T_world_cam: np.ndarray | None = None) -> np.ndarray:
    """T_cam_base per frame (T, 4, 4). ``T_cam_base`` is the base in the first frame's camera; with a
    moving camera (``T_world_cam (T, 4, 4)``) the base stays put in the world."""
    T_cam_base = np.asarray(T_cam_base, dtype=np.float64)
    if T_cam_base.shape != (4, 4):
        raise H2RError(f"T_cam_base must be a (4, 4) pose, got {T_cam_base.shape}")
    if T_world_cam is None:
        return np.repeat(T_cam_base[None], num_frames, axis=0)
    T_world_cam = np.asarray(T_world_cam, dtype=np.float64)
    if T_world_cam.shape != (num_frames, 4, 4):
        raise H2RError(f"T_world_cam must be ({num_frames}, 4, 4) like the trajectory, got {T_world_cam.shape}")
    return np.linalg.inv(T_world_cam) @ (T_world_cam[0] @ T_cam_base)


def render_robot_streams(robot: Robot, q: np.ndarray, T_cam_base: np.ndarray, camera: Camera,
                         T_world_cam: np.ndarray | None = None) -> RobotStreams:
    """Robot RGB, depth, end-effector depth and per-geometry segmentation for ``q (T, nq)``.

    ``seg`` indexes ``robot.visual_geometries()`` (``-1`` = background); see ``segment_links``.
    """
    return render_arms_streams([(robot, q, T_cam_base)], camera, T_world_cam)


ArmPose = tuple[Robot, np.ndarray, np.ndarray]  # (robot, q (T, nq), T_cam_base (4, 4) in the first frame's camera)


def render_arms_streams(arms: Sequence[ArmPose], camera: Camera, T_world_cam: np.ndarray | None = None
                        ) -> RobotStreams:
    """`render_robot_streams` of several arms at once, in one pass: ``seg`` indexes the arms' visual geometries
    one arm after the other (``segment_arm_links``), ``eef_depth_m`` holds every arm's end effector."""
    poses = []
    for robot, q, T_cam_base in arms:
        q = np.asarray(q, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != robot.nq:
            raise H2RError(f"q must be (T, {robot.nq}) for robot {robot.name}, got {q.shape}")
        if poses and len(q) != len(poses[0]):
            raise H2RError(f"the arms' trajectories have {len(poses[0])} and {len(q)} frames; they must match")
        poses.append(camera_poses_of_base(T_cam_base, len(q), T_world_cam)[:, None] @ robot.link_poses(q))
    robots = tuple(robot for robot, _, _ in arms)
    return _rasterizer(robots, camera.height, camera.width, os.getpid()).render(np.concatenate(poses, axis=1),
                                                                               camera)


def segment_links(robot: Robot) -> list[str]:
    """The link of each segmentation index of ``render_robot_streams``."""
    return [part.name for part in robot_parts(robot)]


def segment_arm_links(arms: dict[str, Robot]) -> list[str]:
    """``side/link`` of each segmentation index of ``render_arms_streams`` with ``arms`` (side -> robot) in order."""
    return [f"{side}/{link}" for side, robot in arms.items() for link in segment_links(robot)]
