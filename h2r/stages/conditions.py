"""The world model's conditions: the robot's streams (`h2r.stages.robot_rendering`) over the static context
(`h2r.stages.static_context`) of one clip.

`render_stage` renders a trajectory and its hand clip into a streams bundle (robot + static context) at the clip's
size, what ``h2r convert`` writes; `composite_video` is its model-free view. `model_conditions` and
`bundle_conditions` build the model's inputs at its own size: the ONE construction used for training clips and
inference. There robot streams are rendered at the model's size (not resized), the static RGB is area-resized,
scene depth is nearest-resized, both depths go through ``render.depth.encode_depth``, and the per-frame state
vector (for the AdaLN baseline) comes from the robot's forward kinematics. Scene depth is left out when it is
unknown (training clips without it; a streams bundle whose scene depth is all 0).

A two-arm robot's trajectory (`h2r.formats.bimanual_trajectory`) renders both arms in one pass
(`h2r.stages.robot_rendering.render_arms_streams`): ``seg_links`` name each arm's links ``right/...`` and
``left/...``, the end-effector depth holds both hands. It has no state vector (the state layouts know one arm).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from h2r import __version__
from h2r.errors import H2RError
from h2r.formats.bimanual_trajectory import AnyTrajectory, BimanualTrajectory
from h2r.formats.hand_clip import HandClip
from h2r.formats.streams import StreamsBundle
from h2r.images import resize_frames
from h2r.robots import Robot, load_robot
from h2r.robots.bimanual import BimanualRobot, load_bimanual
from h2r.stages.carry import carried_static
from h2r.stages.robot_rendering import ArmPose, render_arms_streams, robot_parts, segment_arm_links, segment_links
from h2r.stages.static_context import build_static_context, chunks, clip_camera, is_moving
from render import Camera
from render.depth import encode_depth

COMPOSITE_DEPTH_TOLERANCE_M = 0.01


AnyRobot = Robot | BimanualRobot


def check_joint_names(trajectory: AnyTrajectory, robot: AnyRobot) -> None:
    """One-line error unless the trajectory's joints are the robot's, in order (each arm's, for two arms)."""
    if isinstance(trajectory, BimanualTrajectory) != isinstance(robot, BimanualRobot):
        raise H2RError(f"a {'two' if isinstance(trajectory, BimanualTrajectory) else 'one'}-arm trajectory does not "
                       f"fit robot {robot.name}; retarget for this robot")
    if isinstance(trajectory, BimanualTrajectory):
        for side, arm in trajectory.arms.items():
            check_joint_names(arm, robot.arms[side])
        return
    if tuple(trajectory.joint_names) != tuple(robot.joint_names):
        raise H2RError(f"trajectory joints ({', '.join(trajectory.joint_names)}) do not match robot {robot.name} "
                       f"({', '.join(robot.joint_names)}); retarget for this robot")


def robot_of(trajectory: AnyTrajectory) -> AnyRobot:
    """The robot a trajectory names (a two-arm one for a two-arm trajectory)."""
    return (load_bimanual if isinstance(trajectory, BimanualTrajectory) else load_robot)(trajectory.robot)


def arm_poses(trajectory: AnyTrajectory, robot: AnyRobot, frames: slice = slice(None)) -> list[ArmPose]:
    """``(robot, q of frames, T_cam_base)`` of each arm (one, or right then left), for `render_arms_streams`."""
    if isinstance(trajectory, BimanualTrajectory):
        return [(robot.arms[side], arm.q[frames], arm.T_cam_base) for side, arm in trajectory.arms.items()]
    return [(robot, trajectory.q[frames], trajectory.T_cam_base)]


def segmentation_meta(robot: AnyRobot) -> dict[str, list]:
    """``seg_links`` and ``seg_is_eef`` of the streams: per segmentation index, its link (``side/link`` for two
    arms) and whether it is an end-effector part."""
    arms = robot.arms if isinstance(robot, BimanualRobot) else {"": robot}
    links = segment_arm_links(arms) if isinstance(robot, BimanualRobot) else segment_links(robot)
    return {"seg_links": links, "seg_is_eef": [part.is_eef for arm in arms.values() for part in robot_parts(arm)]}


def render_stage(trajectory: AnyTrajectory, clip: HandClip, size: tuple[int, int] | None = None,
                 robot: AnyRobot | None = None, on_frames: Callable[[int], None] | None = None) -> StreamsBundle:
    """Render robot streams along ``trajectory`` in the clip's camera and the clip's static context.

    Args:
        size: Output (H, W); default the clip's image size (intrinsics are scaled with it).
        robot: The robot (default: the one the trajectory names).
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

    def __init__(self, trajectory: AnyTrajectory, clip: HandClip, size: tuple[int, int] | None = None,
                 robot: AnyRobot | None = None):
        self.trajectory, self.robot = trajectory, robot or robot_of(trajectory)
        check_joint_names(trajectory, self.robot)
        if len(trajectory.q) != clip.num_frames:
            raise H2RError(f"trajectory has {len(trajectory.q)} frames but the clip has {clip.num_frames}; "
                           "render a trajectory retargeted from this clip")
        if isinstance(trajectory, BimanualTrajectory) and not clip.is_bimanual:
            raise H2RError(f"a two-arm trajectory ({trajectory.robot}) but a one-hand clip ({clip.side}); render it "
                           "with the two-hand clip it was retargeted from")
        self.camera = clip_camera(clip) if size is None else clip_camera(clip).resized(*size)
        self.moving = is_moving(clip.T_world_cam)
        self.T_world_cam = clip.T_world_cam if self.moving else None
        self.static = build_static_context(clip, self.camera)
        robot = self.robot
        self.meta = {"K": self.camera.K.tolist(), "fps": trajectory.fps, "robot": robot.name,
                     **segmentation_meta(robot), "camera": "moving" if self.moving else "fixed",
                     "provenance": {"h2r_version": __version__, "scene_depth": "clip depth" if clip.depth is not None
                                    else "none (clip has no depth)", "text": clip.text}}

    def render(self, frames: slice) -> StreamsBundle:
        """The bundle of ``frames`` (a fixed camera's static streams: its one plate)."""
        streams = render_arms_streams(arm_poses(self.trajectory, self.robot, frames), self.camera,
                                      None if self.T_world_cam is None else self.T_world_cam[frames])
        static_rgb, scene_depth = self.static.frames(frames)
        return StreamsBundle(static_rgb=static_rgb, scene_depth=scene_depth, robot_rgb=streams.rgb,
                             robot_depth=streams.depth_m, eef_depth=streams.eef_depth_m, robot_seg=streams.seg,
                             meta=self.meta)


def composite_video(bundle: StreamsBundle) -> np.ndarray:
    """The rendered robot over the hand-free scene (T, H, W, 3): the model-free view.

    Where the scene depth is known, scene surfaces nearer than the robot (by more than
    ``COMPOSITE_DEPTH_TOLERANCE_M``) hide it.
    """
    scene = bundle.scene_depth
    in_front = (scene <= 0) | (bundle.robot_depth <= scene + COMPOSITE_DEPTH_TOLERANCE_M)
    visible = (bundle.robot_seg >= 0) & in_front
    return np.where(visible[..., None], bundle.robot_rgb, bundle.static_rgb).astype(np.uint8)


def state_vector(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(T, 6 + n_hand) float32: ee position (m), extrinsic xyz roll-pitch-yaw (rad), hand joints."""
    poses = np.stack([robot.frame_pose(qt, robot.ee_frame) for qt in q])
    rpy = Rotation.from_matrix(poses[:, :3, :3]).as_euler("xyz")
    return np.concatenate([poses[:, :3, 3], rpy, q[:, len(robot.arm_joints):]], axis=1).astype(np.float32)


def model_conditions(robot: Robot, q: np.ndarray, T_cam_base: np.ndarray, camera: Camera,
                     static_rgb: np.ndarray, scene_depth_m: np.ndarray | None, height: int, width: int,
                     T_world_cam: np.ndarray | None = None) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Condition streams (name → (T, height, width, 3) uint8) and the state (T, D) for ``q (T, nq)``.

    ``camera`` is the camera of ``static_rgb``/``scene_depth_m`` (T or 1 frames, repeated to T);
    ``scene_depth`` is left out when no scene depth is known.
    """
    conditions = arms_conditions([(robot, q, T_cam_base)], camera, static_rgb, scene_depth_m, height, width,
                                 T_world_cam)
    return conditions, state_vector(robot, q)


def arms_conditions(arms: list[ArmPose], camera: Camera, static_rgb: np.ndarray, scene_depth_m: np.ndarray | None,
                    height: int, width: int, T_world_cam: np.ndarray | None = None,
                    carry: bool = False) -> dict[str, np.ndarray]:
    """`model_conditions`' streams for one or more arms rendered together (no state).

    With ``carry`` and a known scene depth, also ``carry_rgb``: the static RGB with the decided carry
    (`h2r.stages.carry`) at the model's size, heights along the first arm's base z axis."""
    model_camera = camera.resized(height, width)
    streams = render_arms_streams(arms, model_camera, T_world_cam)
    static, depth_m = _resized_static(static_rgb, scene_depth_m, height, width)
    conditions = {**_static_conditions(static, depth_m, streams.num_frames),
                  "robot_rgb": streams.rgb, "eef_depth": encode_depth(streams.eef_depth_m)}
    if carry and depth_m is not None:  # on the scene's own frames (a fixed camera's one: its table found once)
        conditions["carry_rgb"], _ = carried_static(static, depth_m, streams.eef_depth_m, model_camera, arms[0][2],
                                                    T_world_cam)
    return conditions


def bundle_conditions(bundle: StreamsBundle, height: int, width: int, trajectory: AnyTrajectory | None = None,
                      T_world_cam: np.ndarray | None = None, robot: AnyRobot | None = None
                      ) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """The conditions (and state) of a streams bundle at the model's ``height`` x ``width``, as training builds them.

    With the bundle's ``trajectory`` the robot is rendered at that size in the bundle's camera (`model_conditions`;
    a moving camera also needs its ``T_world_cam (T, 4, 4)``). Without it the bundle's robot streams are resized
    (what training saw only when the bundle is at the model's size) and there is no state, as for a two-arm
    trajectory. ``robot`` is the trajectory's robot when the caller has it (default: looked up).
    """
    scene_depth_m = bundle.scene_depth if (bundle.scene_depth > 0).any() else None
    if trajectory is None:
        conditions = {**_static_conditions(*_resized_static(bundle.static_rgb, scene_depth_m, height, width),
                                           bundle.num_frames),
                      "robot_rgb": resize_frames(bundle.robot_rgb, height, width),
                      "eef_depth": encode_depth(resize_frames(bundle.eef_depth, height, width, mode="nearest"))}
        return conditions, None
    robot = robot or robot_of(trajectory)
    check_joint_names(trajectory, robot)
    if len(trajectory.q) != bundle.num_frames:
        raise H2RError(f"the trajectory has {len(trajectory.q)} frames but the streams {bundle.num_frames}; "
                       "give the trajectory the streams were rendered from")
    if bundle.meta.get("camera") == "moving" and T_world_cam is None:
        raise H2RError("the streams are of a moving camera: its path (the hand clip's T_world_cam) is needed to "
                       "render the robot at the model's size; give the clip")
    camera = Camera(np.asarray(bundle.meta["K"]), *bundle.robot_rgb.shape[1:3])
    if isinstance(trajectory, BimanualTrajectory):
        return arms_conditions(arm_poses(trajectory, robot), camera, bundle.static_rgb, scene_depth_m, height, width,
                               T_world_cam), None
    return model_conditions(robot, trajectory.q, trajectory.T_cam_base, camera, bundle.static_rgb, scene_depth_m,
                            height, width, T_world_cam)


def _resized_static(static_rgb: np.ndarray, scene_depth_m: np.ndarray | None, height: int,
                    width: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The static RGB (area-resized) and, when known, the scene depth in metres (nearest-resized) at
    ``height`` x ``width``, each with its own T or 1 frames."""
    static = resize_frames(np.asarray(static_rgb), height, width)
    if scene_depth_m is None:
        return static, None
    return static, resize_frames(np.asarray(scene_depth_m, dtype=np.float32), height, width, mode="nearest")


def _static_conditions(static: np.ndarray, depth_m: np.ndarray | None, T: int) -> dict[str, np.ndarray]:
    """``static_rgb`` and (when known) ``scene_depth`` from `_resized_static`'s frames, T or 1 frames repeated to T."""
    conditions = {"static_rgb": np.repeat(static, T, axis=0) if len(static) == 1 else static}
    if depth_m is not None:
        conditions["scene_depth"] = encode_depth(np.repeat(depth_m, T, axis=0) if len(depth_m) == 1 else depth_m)
    return conditions
