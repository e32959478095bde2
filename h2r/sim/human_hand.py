"""A kinematic human hand for MuJoCo: capsule phalanges, an ellipsoid palm and a forearm, posed per frame.

The hand's joints are set, never simulated. Its root body's frame is the palm frame of
`retarget.hand_frame` (x the palm normal, toward the palm; z wrist -> middle MCP; y = z × x, toward the
thumb on a right hand, away from it on a left one), so the palm frame estimated from its keypoints is the
body's frame. A left hand is the right one mirrored across the palm's x-z plane. Sizes scale an average
adult hand (``length_scale`` along the fingers, ``width_scale`` across them and for the radii).

Keypoints (21, MediaPipe order) are the wrist site, the joint centres of each finger's three phalanges
(thumb: CMC, MCP, IP) and the centre of each fingertip's end cap.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

FINGER_NAMES = ("thumb", "index", "middle", "ring", "little")
# right hand, hand frame, metres: (MCP position, proximal/middle/distal lengths, radius)
FINGERS = {
    "index": ((0.0, 0.021, 0.088), (0.044, 0.026, 0.020), 0.0088),
    "middle": ((0.0, 0.0, 0.092), (0.048, 0.029, 0.021), 0.0090),
    "ring": ((0.0, -0.021, 0.087), (0.044, 0.027, 0.020), 0.0085),
    "little": ((0.0, -0.040, 0.078), (0.035, 0.020, 0.018), 0.0078),
}
THUMB_CMC = (0.006, 0.024, 0.022)
THUMB_DIRECTION = np.array([0.30, 0.75, 0.60])  # metacarpal axis, hand frame
THUMB_CURL_TOWARD = np.array([0.70, -0.60, 0.10])  # where flexion bends the thumb, hand frame
THUMB_LENGTHS, THUMB_RADIUS = (0.046, 0.033, 0.026), 0.0100
PALM_HALF_M = (0.016, 0.044, 0.05)  # palm ellipsoid, centred at z = 0.048
FOREARM_LENGTH_M, FOREARM_RADIUS_M = 0.25, 0.03
# flexion (proximal, middle, distal) in radians: a relaxed open hand and a closed power grasp
OPEN_FLEX = np.array([(0.05, 0.05, 0.05), (0.05, 0.08, 0.05), (0.05, 0.08, 0.05), (0.08, 0.10, 0.06),
                      (0.10, 0.12, 0.08)])  # (5, 3), FINGER_NAMES order
GRASP_FLEX = np.array([(0.55, 0.50, 0.40), (1.05, 1.05, 0.45), (1.10, 1.05, 0.45), (1.15, 1.05, 0.45),
                       (1.20, 1.00, 0.45)])
FULL_FLEX = np.array([(0.75, 0.75, 0.60), (1.45, 1.45, 0.85), (1.45, 1.45, 0.85), (1.45, 1.45, 0.85),
                      (1.45, 1.40, 0.85)])  # the fist: the most a finger curls
SKIN_TONES = ((0.96, 0.80, 0.69), (0.92, 0.72, 0.60), (0.87, 0.66, 0.54), (0.78, 0.56, 0.42),
              (0.65, 0.45, 0.32), (0.50, 0.33, 0.23), (0.36, 0.23, 0.16))
SLEEVES = ((0.20, 0.28, 0.45), (0.15, 0.15, 0.17), (0.55, 0.12, 0.12), (0.25, 0.42, 0.25), (0.75, 0.75, 0.72),
           (0.45, 0.35, 0.25))
MIRROR = np.diag([1.0, -1.0, 1.0])  # right <-> left, in the hand frame
KEYPOINT_SOURCES = [("site", "wrist")] + [
    (kind, f"{finger}_{part}") for finger in FINGER_NAMES
    for kind, part in (("body", "1"), ("body", "2"), ("body", "3"), ("site", "tip"))]


@dataclass(frozen=True)
class HandModel:
    """One person's hand: side, size relative to an average adult's, skin and sleeve colours."""

    side: str = "right"
    length_scale: float = 1.0
    width_scale: float = 1.0
    skin_rgb: tuple[float, float, float] = SKIN_TONES[2]
    sleeve_rgb: tuple[float, float, float] = SLEEVES[0]

    def point(self, p_right: np.ndarray | tuple[float, ...]) -> np.ndarray:
        """A right-hand, average-size point of the hand frame on this hand."""
        p = np.asarray(p_right, dtype=np.float64) * (self.width_scale, self.width_scale, self.length_scale)
        return p if self.side == "right" else MIRROR @ p


def sample_hand(rng: np.random.Generator, side: str, length_scale: tuple[float, float] = (0.85, 1.15)) -> HandModel:
    """A random adult hand of ``side``: length within ``length_scale``, width near it, varied skin and sleeve."""
    length = float(rng.uniform(*length_scale))
    width = length * float(rng.uniform(0.94, 1.06))
    skin = np.clip(np.asarray(SKIN_TONES[int(rng.integers(len(SKIN_TONES)))]) + rng.uniform(-0.03, 0.03, 3), 0, 1)
    sleeve = SLEEVES[int(rng.integers(len(SLEEVES)))]
    return HandModel(side, length, width, tuple(skin.tolist()), sleeve)


def _vec(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def _quat(R: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).reshape(-1))
    return quat


def _finger_xml(name: str, lengths, radius: float, axis: np.ndarray, depth: int = 0, offset: float = 0.0) -> str:
    """Nested phalanx bodies along their local z; each flexes about ``axis`` and carries a tapered capsule."""
    length = lengths[depth]
    inner = (_finger_xml(name, lengths, radius, axis, depth + 1, length) if depth + 1 < len(lengths)
             else f'<site name="{name}_tip" pos="0 0 {length:.10g}" size="0.002"/>')
    return (f'<body name="{name}_{depth + 1}" pos="0 0 {offset:.10g}">'
            f'<joint name="{name}_flex{depth}" axis="{_vec(axis)}" range="-0.5 2.0"/>'
            f'<geom name="{name}_geom{depth}" type="capsule" fromto="0 0 0 0 0 {length:.10g}" '
            f'size="{radius * (1.0 - 0.08 * depth):.10g}" material="skin"/>{inner}</body>')


def _thumb_mount(hand: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """The thumb mount's rotation in the hand frame (z along the metacarpal) and its flexion axis there."""
    direction = THUMB_DIRECTION / np.linalg.norm(THUMB_DIRECTION)
    curl = THUMB_CURL_TOWARD - direction * (direction @ THUMB_CURL_TOWARD)
    axis = np.cross(direction, curl / np.linalg.norm(curl))  # rotating about it bends the thumb toward `curl`
    R = np.column_stack([axis, np.cross(direction, axis), direction])  # x = flexion axis, z = metacarpal
    if hand.side == "right":
        return R, np.array([1.0, 0.0, 0.0])
    return MIRROR @ R @ MIRROR, np.array([-1.0, 0.0, 0.0])  # a reflected hinge axis flips (a pseudovector)


def hand_xml(hand: HandModel) -> str:
    """The hand as a stand-alone MJCF model: a free root body ``hand`` at the wrist, 5 fingers of 3 hinges."""
    s_len, s_wid = hand.length_scale, hand.width_scale
    fingers = "".join(
        f'<body name="{name}_mount" pos="{_vec(hand.point(mcp))}">'
        f'{_finger_xml(name, [v * s_len for v in lengths], radius * s_wid, np.array([0.0, 1.0, 0.0]))}</body>'
        for name, (mcp, lengths, radius) in FINGERS.items())
    R_thumb, thumb_axis = _thumb_mount(hand)
    thumb = (f'<body name="thumb_mount" pos="{_vec(hand.point(THUMB_CMC))}" quat="{_vec(_quat(R_thumb))}">'
             f'{_finger_xml("thumb", [v * s_len for v in THUMB_LENGTHS], THUMB_RADIUS * s_wid, thumb_axis)}</body>')
    palm = np.array(PALM_HALF_M) * (s_wid, s_wid, s_len)
    return f"""<mujoco model="hand">
  <asset>
    <material name="skin" rgba="{_vec(hand.skin_rgb)} 1" specular="0.15" shininess="0.3"/>
    <material name="sleeve" rgba="{_vec(hand.sleeve_rgb)} 1" specular="0.05"/>
  </asset>
  <worldbody><body name="hand"><freejoint name="root"/>
    <site name="wrist" pos="0 0 0" size="0.002"/>
    <geom name="palm" type="ellipsoid" pos="0 0 {0.048 * s_len:.10g}" size="{_vec(palm)}" material="skin"/>
    <geom name="palm_knuckles" type="capsule" fromto="{_vec(hand.point((0, 0.019, 0.082)))} \
{_vec(hand.point((0, -0.039, 0.074)))}" size="{0.014 * s_wid:.10g}" material="skin"/>
    <geom name="wrist" type="ellipsoid" pos="0 0 0" size="{_vec(np.array([0.017, 0.029, 0.035]) * s_wid)}" \
material="skin"/>
    <geom name="forearm" type="capsule" fromto="0 0 {-0.055 * s_len:.10g} 0 0 \
{-(0.055 + FOREARM_LENGTH_M) * s_len:.10g}" size="{FOREARM_RADIUS_M * s_wid:.10g}" material="sleeve"/>
    {fingers}{thumb}
  </body></worldbody>
</mujoco>"""


def finger_flex(curl: np.ndarray) -> np.ndarray:
    """Flexion (..., 5, 3) for per-finger closure ``curl`` (..., 5): 0 open, 1 power grasp, up to 1.6 a fist."""
    curl = np.asarray(curl, dtype=np.float64)[..., None]
    beyond = np.clip(curl - 1.0, 0.0, None) / 0.6
    return np.where(curl <= 1.0, OPEN_FLEX + curl * (GRASP_FLEX - OPEN_FLEX),
                    GRASP_FLEX + beyond * (FULL_FLEX - GRASP_FLEX))


class HandRig:
    """The hand inside a compiled world, its names prefixed ``prefix``: pose it, read keypoints and geoms."""

    def __init__(self, model: mujoco.MjModel, prefix: str = "hand/"):
        self.model = model
        self.root_adr = int(model.joint(f"{prefix}root").qposadr[0])
        self.flex_adr = np.array([[int(model.joint(f"{prefix}{f}_flex{j}").qposadr[0]) for j in range(3)]
                                  for f in FINGER_NAMES])  # (5, 3)
        self.keypoint_ids = [(kind, (model.site if kind == "site" else model.body)(f"{prefix}{name}").id)
                             for kind, name in KEYPOINT_SOURCES]
        self.geom_ids = np.array([g for g in range(model.ngeom) if model.geom(g).name.startswith(prefix)])
        self.finger_geoms = [np.array([model.geom(f"{prefix}{f}_geom{j}").id for j in range(3)])
                             for f in FINGER_NAMES]
        self.palm_geoms = np.array([model.geom(f"{prefix}{n}").id for n in ("palm", "palm_knuckles")])

    def set_pose(self, data: mujoco.MjData, T_world_hand: np.ndarray, flex: np.ndarray) -> None:
        """Put the hand frame at ``T_world_hand`` (4, 4) with finger flexion ``flex`` (5, 3); no kinematics."""
        data.qpos[self.root_adr:self.root_adr + 3] = T_world_hand[:3, 3]
        data.qpos[self.root_adr + 3:self.root_adr + 7] = _quat(T_world_hand[:3, :3])
        data.qpos[self.flex_adr] = flex

    def keypoints_world(self, data: mujoco.MjData) -> np.ndarray:
        """The 21 keypoints (21, 3) in the world frame (after kinematics)."""
        return np.array([data.site_xpos[i] if kind == "site" else data.xpos[i] for kind, i in self.keypoint_ids])
