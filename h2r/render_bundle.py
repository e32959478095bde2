"""The render stage: a robot trajectory and its hand clip → a streams bundle (robot + static context)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from h2r import __version__
from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip
from h2r.formats.streams import StreamsBundle
from h2r.formats.trajectory import Trajectory
from h2r.robots import Robot, load_robot
from h2r.stages.robot_rendering import render_robot_streams, robot_parts, segment_links
from h2r.stages.static_context import build_static_context, chunks, clip_camera, is_moving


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
    renderer = BundleRenderer(trajectory, clip, size, robot)
    parts = []
    for frames in chunks(clip.num_frames):
        parts.append(renderer.render(frames))
        if on_frames:
            on_frames(parts[-1].num_frames)
    static = [(p.static_rgb, p.scene_depth) for p in parts] if renderer.moving else [(parts[0].static_rgb,
                                                                                      parts[0].scene_depth)]
    return StreamsBundle(static_rgb=np.concatenate([rgb for rgb, _ in static]),
                         scene_depth=np.concatenate([depth for _, depth in static]),
                         **{name: np.concatenate([getattr(p, name) for p in parts]) for name in ROBOT_STREAMS},
                         meta=renderer.meta)


ROBOT_STREAMS = ("robot_rgb", "robot_depth", "eef_depth", "robot_seg")


class BundleRenderer:
    """Renders a trajectory's streams bundle chunk by chunk (`render`); the static context is built first."""

    def __init__(self, trajectory: Trajectory, clip: HandClip, size: tuple[int, int] | None = None,
                 robot: Robot | None = None):
        self.trajectory, self.robot = trajectory, robot or load_robot(trajectory.robot)
        check_joint_names(trajectory, self.robot)
        if len(trajectory.q) != clip.num_frames:
            raise H2RError(f"trajectory has {len(trajectory.q)} frames but the clip has {clip.num_frames}; "
                           "render a trajectory retargeted from this clip")
        self.camera = clip_camera(clip) if size is None else clip_camera(clip).resized(*size)
        self.moving = is_moving(clip.T_world_cam)
        self.T_world_cam = clip.T_world_cam if self.moving else None
        self.static = build_static_context(clip, self.camera)
        robot = self.robot
        self.meta = {"K": self.camera.K.tolist(), "fps": trajectory.fps, "robot": robot.name,
                     "seg_links": segment_links(robot), "seg_is_eef": [part.is_eef for part in robot_parts(robot)],
                     "camera": "moving" if self.moving else "fixed",
                     "provenance": {"h2r_version": __version__, "scene_depth": "clip depth" if clip.depth is not None
                                    else "none (clip has no depth)", "text": clip.text}}

    def render(self, frames: slice) -> StreamsBundle:
        """The bundle of ``frames`` (a fixed camera's static streams: its one plate)."""
        streams = render_robot_streams(self.robot, self.trajectory.q[frames], self.trajectory.T_cam_base,
                                       self.camera, None if self.T_world_cam is None else self.T_world_cam[frames])
        static_rgb, scene_depth = self.static.frames(frames)
        return StreamsBundle(static_rgb=static_rgb, scene_depth=scene_depth, robot_rgb=streams.rgb,
                             robot_depth=streams.depth_m, eef_depth=streams.eef_depth_m, robot_seg=streams.seg,
                             meta=self.meta)
