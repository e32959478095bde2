"""Make ``examples/hand_clip.npz``: a right hand reaches for a can on a table, grasps it and lifts it.

The scene is rendered in MuJoCo (headless: ``MUJOCO_GL=egl`` unless set otherwise): a table with a
checked cloth, a few textured objects, two lights, and a kinematic human hand (capsule phalanges, an ellipsoid palm, a
forearm) whose joints are set per frame, never simulated. The clip holds RGB, metric depth, the
hand mask (hand and forearm geoms), the 21 keypoints (MediaPipe order, from the hand model's joint
centres; a TIP is the centre of the fingertip's end cap), ``K`` from the camera's ``fovy`` and the
OpenCV-frame camera pose. Deterministic: no randomness anywhere. Size: 240x416 (the paper's 480x832
halved) keeps the compressed clip at about 8 MB.

    python examples/make_hand_clip.py [--height 240 --width 416] [-o examples/hand_clip.npz]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # headless; read when mujoco is first imported

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation, Slerp  # noqa: E402

from h2r.formats.hand_clip import HandClip, save_hand_clip  # noqa: E402
from h2r.sim.camera import intrinsics, opencv_pose  # noqa: E402

NUM_FRAMES, FPS = 81, 16.0
FOVY_DEG = 42.0
CAMERA_POS = np.array([-0.26, -0.34, 0.36])
CAMERA_TARGET = np.array([-0.03, 0.07, 0.08])
CAN_RADIUS, CAN_HALF_HEIGHT = 0.033, 0.055
CAN_POS = np.array([0.0, 0.02, CAN_HALF_HEIGHT])
SKIN = "0.87 0.66 0.54 1"
TEXT = "a right hand reaches for a red can on a checked table cloth, grasps it and lifts it"

# Fingers in the hand frame (x palm normal, y toward the thumb, z wrist -> middle MCP: the palm
# convention of retarget.hand_frame, so the hand body's frame is the keypoints' palm frame), metres:
# (MCP position, proximal/middle/distal lengths, radius).
FINGERS = {
    "index": ((0.0, 0.021, 0.088), (0.044, 0.026, 0.020), 0.0088),
    "middle": ((0.0, 0.0, 0.092), (0.048, 0.029, 0.021), 0.0090),
    "ring": ((0.0, -0.021, 0.087), (0.044, 0.027, 0.020), 0.0085),
    "little": ((0.0, -0.040, 0.078), (0.035, 0.020, 0.018), 0.0078),
}
THUMB_CMC = np.array([0.006, 0.024, 0.022])
THUMB_DIRECTION = np.array([0.30, 0.75, 0.60])  # metacarpal axis, hand frame
THUMB_CURL_TOWARD = np.array([0.70, -0.60, 0.10])  # where flexion bends the thumb, hand frame
THUMB_LENGTHS, THUMB_RADIUS = (0.046, 0.033, 0.026), 0.0100
PHALANGES = ("1", "2", "3")
# keypoint index -> (kind, name): bodies give joint centres, sites give tips and the wrist
KEYPOINT_SOURCES = [("site", "wrist")] + [
    (kind, f"{finger}_{part}")
    for finger in ("thumb", "index", "middle", "ring", "little")
    for kind, part in (("body", "1"), ("body", "2"), ("body", "3"), ("site", "tip"))]


def _frame_quat(x_axis: np.ndarray, z_axis: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of the frame with the given x and (orthogonalised) z axes."""
    x_axis = x_axis / np.linalg.norm(x_axis)
    z_axis = z_axis - x_axis * (x_axis @ z_axis)
    z_axis /= np.linalg.norm(z_axis)
    matrix = np.column_stack([x_axis, np.cross(z_axis, x_axis), z_axis])
    return Rotation.from_matrix(matrix).as_quat(scalar_first=True)


def _vec(values) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _finger_xml(name: str, lengths, radius: float, axis: str, depth: int = 0, offset: float = 0.0) -> str:
    """Nested phalanx bodies; each flexes about ``axis`` and carries a tapered capsule."""
    length = lengths[depth]
    inner = (_finger_xml(name, lengths, radius, axis, depth + 1, length) if depth + 1 < len(lengths)
             else f'<site name="{name}_tip" pos="0 0 {length:.6g}" size="0.002"/>')
    return (f'<body name="{name}_{PHALANGES[depth]}" pos="0 0 {offset:.6g}">'
            f'<joint name="{name}_flex{depth}" axis="{axis}" range="-0.5 2.0"/>'
            f'<geom name="{name}_geom{depth}" type="capsule" fromto="0 0 0 0 0 {length:.6g}" '
            f'size="{radius * (1.0 - 0.08 * depth):.6g}" material="skin"/>{inner}</body>')


def hand_xml() -> str:
    """The kinematic right hand: a free root at the wrist, 5 fingers of 3 hinged phalanges."""
    fingers = "".join(
        f'<body name="{name}_mount" pos="{_vec(mcp)}">{_finger_xml(name, lengths, radius, "0 1 0")}</body>'
        for name, (mcp, lengths, radius) in FINGERS.items())
    curl = THUMB_CURL_TOWARD - THUMB_DIRECTION * (THUMB_DIRECTION @ THUMB_CURL_TOWARD) / (
        THUMB_DIRECTION @ THUMB_DIRECTION)
    axis = np.cross(THUMB_DIRECTION, curl)  # rotating about it bends the thumb toward `curl`
    thumb = (f'<body name="thumb_mount" pos="{_vec(THUMB_CMC)}" quat="{_vec(_frame_quat(axis, THUMB_DIRECTION))}">'
             f'{_finger_xml("thumb", THUMB_LENGTHS, THUMB_RADIUS, "1 0 0")}</body>')
    return (
        '<body name="hand"><freejoint name="hand_root"/>'
        '<site name="wrist" pos="0 0 0" size="0.002"/>'
        '<geom name="palm" type="ellipsoid" pos="0 0 0.048" size="0.016 0.044 0.05" material="skin"/>'
        '<geom name="palm_knuckles" type="capsule" fromto="0 0.019 0.082 0 -0.039 0.074" size="0.014" material="skin"/>'
        '<geom name="wrist" type="ellipsoid" pos="0 0 0.0" size="0.017 0.029 0.035" material="skin"/>'
        '<geom name="forearm" type="capsule" fromto="0 0 -0.055 0 0 -0.30" size="0.03" material="sleeve"/>'
        + fingers + thumb + "</body>")


def scene_xml() -> str:
    """The table-top scene with the hand, the can (the grasped object) and a fixed camera."""
    camera_z = CAMERA_POS - CAMERA_TARGET
    camera_z /= np.linalg.norm(camera_z)
    camera_x = np.cross([0.0, 0.0, 1.0], camera_z)
    camera_x /= np.linalg.norm(camera_x)
    camera_y = np.cross(camera_z, camera_x)
    return f"""
<mujoco model="hand_clip">
  <statistic extent="1" center="0 0 0"/>
  <visual><global offwidth="1280" offheight="960"/><map znear="0.02" zfar="8"/><quality shadowsize="2048"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.35 0.35 0.35" specular="0 0 0"/></visual>
  <asset>
    <texture name="cloth" type="2d" builtin="checker" rgb1="0.82 0.76 0.66" rgb2="0.70 0.62 0.52" width="64" height="64"/>
    <material name="cloth" texture="cloth" texrepeat="6 4"/>
    <texture name="label" type="cube" builtin="checker" rgb1="0.80 0.10 0.08" rgb2="0.95 0.93 0.88" width="64" height="64"/>
    <material name="label" texture="label" texrepeat="2 2" specular="0.4"/>
    <texture name="carton" type="cube" builtin="gradient" rgb1="0.95 0.80 0.15" rgb2="0.70 0.35 0.05" width="64" height="64"/>
    <material name="carton" texture="carton"/>
    <texture name="wall" type="2d" builtin="gradient" rgb1="0.75 0.80 0.85" rgb2="0.45 0.50 0.58" width="64" height="64"/>
    <material name="wall" texture="wall"/>
    <material name="skin" rgba="{SKIN}" specular="0.15" shininess="0.3"/>
    <material name="sleeve" rgba="0.20 0.28 0.45 1"/>
    <material name="wood" rgba="0.45 0.30 0.18 1"/>
  </asset>
  <worldbody>
    <light name="key" pos="0.4 -0.5 1.4" dir="-0.3 0.4 -1" diffuse="0.65 0.62 0.58" castshadow="true"/>
    <light name="fill" pos="-0.6 0.2 1.0" dir="0.5 0 -1" diffuse="0.25 0.25 0.3" castshadow="false"/>
    <camera name="cam" pos="{_vec(CAMERA_POS)}" xyaxes="{_vec(camera_x)} {_vec(camera_y)}" fovy="{FOVY_DEG}"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="3 3 0.1" rgba="0.35 0.33 0.32 1"/>
    <geom name="wall" type="box" pos="0 1.3 0.5" size="3 0.02 1.5" material="wall"/>
    <geom name="table" type="box" pos="0 0.1 -0.02" size="0.55 0.4 0.02" material="cloth"/>
    <geom name="table_apron" type="box" pos="0 0.1 -0.07" size="0.53 0.38 0.03" material="wood"/>
    <geom name="carton" type="box" pos="0.17 0.14 0.07" size="0.025 0.055 0.07" euler="0 0 0.35" material="carton"/>
    <geom name="ball" type="sphere" pos="0.15 -0.09 0.035" size="0.035" rgba="0.15 0.55 0.25 1"/>
    <geom name="plate" type="cylinder" pos="-0.15 -0.12 0.006" size="0.075 0.006" rgba="0.25 0.40 0.75 1"/>
    <body name="can" pos="{_vec(CAN_POS)}"><freejoint name="can_root"/>
      <geom name="can" type="cylinder" size="{CAN_RADIUS} {CAN_HALF_HEIGHT}" material="label"/>
    </body>
    {hand_xml()}
  </worldbody>
</mujoco>"""


def _smooth(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk ramp 0 -> 1 on tau in [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)


def _keyframe_track(frames: np.ndarray, key_frames, key_values) -> np.ndarray:
    """Piecewise minimum-jerk interpolation of values (K, ...) at key frames, sampled at frames."""
    key_values = np.asarray(key_values, dtype=np.float64)
    segment = np.clip(np.searchsorted(key_frames, frames, side="right") - 1, 0, len(key_frames) - 2)
    start, end = np.asarray(key_frames)[segment], np.asarray(key_frames)[segment + 1]
    weight = _smooth((frames - start) / (end - start)).reshape(-1, *[1] * (key_values.ndim - 1))
    return key_values[segment] * (1 - weight) + key_values[segment + 1] * weight


GRASP_ROTATION = Rotation.from_matrix(np.column_stack([  # palm faces +x (the can), fingers -y, thumb up
    [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])) * Rotation.from_euler("z", -0.25)
# can axis in the grasping hand's frame: behind the palm surface, under the middle phalanges
CAN_IN_GRASP = np.array([0.016 + CAN_RADIUS + 0.006, 0.012, 0.062])
KEY_FRAMES = np.array([0, 10, 34, 44, 54, 72, 80])
LIFT = np.array([0.0, -0.02, 0.13])
FINGER_CURL = np.array([0.25, 0.25, 0.0, 0.0, 1.0, 1.0, 1.0])  # 0 open, 1 grasp


def hand_motion(frames: np.ndarray) -> tuple[np.ndarray, Rotation, np.ndarray]:
    """Wrist positions (N, 3), wrist rotations, and finger curl (N,) in [0, 1] for frame indices."""
    wrist_grasp = CAN_POS - GRASP_ROTATION.apply(CAN_IN_GRASP)
    pregrasp = wrist_grasp + np.array([-0.05, 0.06, 0.03])
    rest = wrist_grasp + np.array([-0.13, 0.16, 0.09])
    positions = [rest, rest + [0.01, -0.01, 0.01], pregrasp, wrist_grasp, wrist_grasp,
                 wrist_grasp + LIFT, wrist_grasp + LIFT + [0.01, 0.0, 0.01]]
    rest_rotation = GRASP_ROTATION * Rotation.from_euler("zy", [-1.2, 0.3])
    key_rotations = Rotation.concatenate([rest_rotation, rest_rotation, GRASP_ROTATION * Rotation.from_euler(
        "z", 0.1)] + [GRASP_ROTATION] * 3 + [GRASP_ROTATION * Rotation.from_euler("x", -0.12)])
    phase = _keyframe_track(frames, KEY_FRAMES, np.arange(len(KEY_FRAMES), dtype=float))
    rotations = Slerp(np.arange(len(KEY_FRAMES)), key_rotations)(phase)
    return _keyframe_track(frames, KEY_FRAMES, positions), rotations, _keyframe_track(
        frames, KEY_FRAMES, FINGER_CURL)


# flexion (proximal, middle, distal) in radians: open hand and power grasp around the can
OPEN_FLEX = {"thumb": (0.05, 0.05, 0.05), "index": (0.05, 0.08, 0.05), "middle": (0.05, 0.08, 0.05),
             "ring": (0.08, 0.10, 0.06), "little": (0.10, 0.12, 0.08)}
GRASP_FLEX = {"thumb": (0.55, 0.50, 0.40), "index": (1.05, 1.05, 0.45), "middle": (1.10, 1.05, 0.45),
              "ring": (1.15, 1.05, 0.45), "little": (1.20, 1.00, 0.45)}


def set_pose(model: mujoco.MjModel, data: mujoco.MjData, frame: int) -> None:
    """Set the hand joints and the can for one frame, then run forward kinematics."""
    position, rotation, curl = hand_motion(np.array([frame], dtype=float))
    qpos = data.qpos
    hand_adr = model.jnt_qposadr[model.joint("hand_root").id]
    qpos[hand_adr:hand_adr + 3] = position[0]
    qpos[hand_adr + 3:hand_adr + 7] = rotation[0].as_quat(scalar_first=True)
    for finger in OPEN_FLEX:
        for j in range(3):
            angle = OPEN_FLEX[finger][j] + curl[0] * (GRASP_FLEX[finger][j] - OPEN_FLEX[finger][j])
            qpos[model.jnt_qposadr[model.joint(f"{finger}_flex{j}").id]] = angle
    grasp_frame = KEY_FRAMES[4]
    can_adr = model.jnt_qposadr[model.joint("can_root").id]
    if frame <= grasp_frame:
        qpos[can_adr:can_adr + 7] = np.r_[CAN_POS, 1.0, 0.0, 0.0, 0.0]
    else:  # rigidly attached to the hand since the grasp
        grasp_position, grasp_rotation, _ = hand_motion(np.array([grasp_frame], dtype=float))
        relative = grasp_rotation[0].inv()
        can_rotation = rotation[0] * relative
        qpos[can_adr:can_adr + 3] = position[0] + can_rotation.apply(CAN_POS - grasp_position[0])
        qpos[can_adr + 3:can_adr + 7] = can_rotation.as_quat(scalar_first=True)
    mujoco.mj_forward(model, data)


def keypoints_world(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The 21 hand keypoints (21, 3) in the world frame, MediaPipe order."""
    return np.array([data.site(name).xpos if kind == "site" else data.body(name).xpos
                     for kind, name in KEYPOINT_SOURCES])


def hand_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Geoms of the hand's body subtree (hand and forearm)."""
    root = model.body("hand").id
    bodies = [b for b in range(model.nbody) if _has_ancestor(model, b, root)]
    return np.flatnonzero(np.isin(model.geom_bodyid, bodies))


def _has_ancestor(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body != ancestor and body != 0:
        body = model.body_parentid[body]
    return body == ancestor


class FrameRenderer:
    """RGB, metric depth along the camera z axis (0 where nothing is hit) and geom ids of one camera."""

    def __init__(self, model: mujoco.MjModel, height: int, width: int, camera: str) -> None:
        self.model, self.camera = model, camera
        self.renderer = mujoco.Renderer(model, height, width)
        self.far_m = model.vis.map.zfar * model.stat.extent

    def render(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rgb (H,W,3) uint8, depth_m (H,W) float32, geom_id (H,W) int32, -1 = not a geom)."""
        renderer = self.renderer
        renderer.update_scene(data, self.camera)
        rgb = renderer.render().copy()
        renderer.enable_depth_rendering()
        renderer.update_scene(data, self.camera)
        depth_m = renderer.render().copy()  # MuJoCo linearises its reversed-z buffer to metres
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, self.camera)
        seg = renderer.render().copy()
        renderer.disable_segmentation_rendering()
        depth_m[depth_m >= self.far_m * (1 - 1e-4)] = 0.0
        geom_id = np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1).astype(np.int32)
        return rgb, depth_m.astype(np.float32), geom_id

    def close(self) -> None:
        self.renderer.close()


def make_clip(height: int = 240, width: int = 416, frames: range = range(NUM_FRAMES)) -> HandClip:
    """Render the clip's frames at the given size."""
    model = mujoco.MjModel.from_xml_string(scene_xml())
    data = mujoco.MjData(model)
    renderer = FrameRenderer(model, height, width, "cam")
    hand_geoms = hand_geom_ids(model)
    rgb, depth, mask, keypoints, poses = [], [], [], [], []
    try:
        for frame in frames:
            set_pose(model, data, frame)
            T_world_cam = opencv_pose(data, model.camera("cam").id)
            image, depth_m, geom_id = renderer.render(data)
            kp_world = keypoints_world(model, data)  # (21, 3)
            keypoints.append((kp_world - T_world_cam[:3, 3]) @ T_world_cam[:3, :3])
            rgb.append(image), depth.append(depth_m), poses.append(T_world_cam)
            mask.append(np.isin(geom_id, hand_geoms))
    finally:
        renderer.close()
    return HandClip(keypoints=np.array(keypoints), fps=FPS, K=intrinsics(np.deg2rad(FOVY_DEG), height, width),
                    image_size=(height, width), rgb=np.array(rgb), depth=np.array(depth),
                    hand_mask=np.array(mask), side="right", T_world_cam=np.array(poses), text=TEXT)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--width", type=int, default=416)
    parser.add_argument("-o", "--output", type=Path, default=Path(__file__).with_name("hand_clip.npz"))
    args = parser.parse_args()
    clip = make_clip(args.height, args.width)
    save_hand_clip(args.output, clip)
    print(f"wrote {args.output} ({args.output.stat().st_size / 1e6:.1f} MB, {clip.num_frames} frames, "
          f"{args.height}x{args.width})")


if __name__ == "__main__":
    main()
