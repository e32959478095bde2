"""The render stage: a robot trajectory and its hand clip → a streams bundle (robot + static context)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from h2r import __version__
from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip
from h2r.formats.streams import StreamsBundle
from h2r.formats.trajectory import Trajectory
from h2r.robot_streams import render_robot_streams, robot_parts, segment_links
from h2r.robots import Robot, load_robot
from h2r.static_context import clip_camera, is_moving, static_context

CHUNK_FRAMES = 16


def check_joint_names(trajectory: Trajectory, robot: Robot) -> None:
    """One-line error unless the trajectory's joints are the robot's, in order."""
    if tuple(trajectory.joint_names) != tuple(robot.joint_names):
        raise H2RError(f"trajectory joints ({', '.join(trajectory.joint_names)}) do not match robot {robot.name} "
                       f"({', '.join(robot.joint_names)}); retarget for this robot")


def render_bundle(trajectory: Trajectory, clip: HandClip, size: tuple[int, int] | None = None,
                  robot: Robot | None = None, on_frames: Callable[[int], None] | None = None) -> StreamsBundle:
    """Render robot streams along ``trajectory`` in the clip's camera and the clip's static context.

    Args:
        size: Output (H, W); default the clip's image size (intrinsics are scaled with it).
        robot: The robot (default ``load_robot(trajectory.robot)``).
        on_frames: Called with the number of robot frames rendered after each chunk (progress).
    """
    robot = robot or load_robot(trajectory.robot)
    check_joint_names(trajectory, robot)
    if len(trajectory.q) != clip.num_frames:
        raise H2RError(f"trajectory has {len(trajectory.q)} frames but the clip has {clip.num_frames}; "
                       "render a trajectory retargeted from this clip")
    camera = clip_camera(clip) if size is None else clip_camera(clip).resized(*size)
    T_world_cam = clip.T_world_cam if is_moving(clip.T_world_cam) else None
    chunks = []
    for start in range(0, len(trajectory.q), CHUNK_FRAMES):
        stop = start + CHUNK_FRAMES
        chunks.append(render_robot_streams(robot, trajectory.q[start:stop], trajectory.T_cam_base, camera,
                                           None if T_world_cam is None else T_world_cam[start:stop]))
        if on_frames:
            on_frames(len(chunks[-1].rgb))
    static_rgb, scene_depth = static_context(clip, camera)
    meta = {"K": camera.K.tolist(), "fps": trajectory.fps, "robot": robot.name, "seg_links": segment_links(robot),
            "seg_is_eef": [part.is_eef for part in robot_parts(robot)],
            "camera": "moving" if T_world_cam is not None else "fixed",
            "provenance": {"h2r_version": __version__, "scene_depth": "clip depth" if clip.depth is not None
                           else "none (clip has no depth)", "text": clip.text}}
    return StreamsBundle(static_rgb=static_rgb, scene_depth=scene_depth,
                         robot_rgb=np.concatenate([c.rgb for c in chunks]),
                         robot_depth=np.concatenate([c.depth_m for c in chunks]),
                         eef_depth=np.concatenate([c.eef_depth_m for c in chunks]),
                         robot_seg=np.concatenate([c.seg for c in chunks]), meta=meta)
