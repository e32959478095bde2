"""The ``Robot`` type: an arm with a hand or gripper, its Pinocchio model and what later stages need.

Palm convention (``Robot.ee_frame``, the frame ``h2r_palm`` on every robot): origin at the wrist,
i.e. where the hand is mounted on the arm's flange;
  * z points from the wrist toward the middle fingertip (the approach direction of a gripper),
  * x is the palm normal, pointing out of the palm to the side the fingers flex toward,
  * y = z × x. For a right hand y points toward the thumb. A left hand is the mirror image of a
    right hand through its xz plane, so its thumb lies toward −y (the frame stays right-handed).
    For a parallel gripper the "thumb" finger (keypoint 4) is the one on +y.
The human-hand frame that retargeting estimates from keypoints must follow the same rule.

Configurations ``q`` hold the independent joints only (arm joints, then actuated hand joints, in
``joint_names`` order); mimic joints follow ``q_mimic = multiplier · q_source + offset``.
Poses ``T_a_b`` are 4x4 matrices mapping points in frame b to frame a; "base" is the arm's root.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import pinocchio as pin

from h2r.errors import H2RError
from h2r.robots.batch_fk import BatchFK
from h2r.robots.meshes import cache_dir, cached_npz, digest, geometry_mesh
from h2r.robots.mujoco_model import build_mujoco_spec

if TYPE_CHECKING:
    import trimesh


@dataclass(frozen=True)
class Mimic:
    """A joint driven by another: ``q[name] = multiplier · q[source] + offset``."""

    name: str
    source: str
    multiplier: float
    offset: float


@dataclass(frozen=True)
class VisualGeometry:
    """One visual mesh of a robot, attached to a link frame."""

    link: str
    frame_id: int  # index into Robot.model.frames
    placement: np.ndarray  # (4, 4) T_frame_geom
    mesh: trimesh.Trimesh  # vertices in the geometry frame, with face or vertex colours
    is_eef: bool  # part of the hand/gripper (for end-effector-only depth)


@dataclass(frozen=True, eq=False)
class Robot:
    """A named robot; build it with ``h2r.robots.load_robot``."""

    name: str
    arm: str
    hand: str
    side: str | None  # "right" | "left" | None (grippers)
    model: pin.Model  # with mimic joints: nq counts independent joints only
    full_model: pin.Model  # the same tree with every joint independent (mimic joints unlocked)
    joint_names: tuple[str, ...]
    arm_joints: tuple[str, ...]
    hand_joints: tuple[str, ...]
    mimic: tuple[Mimic, ...]
    q_lower: np.ndarray  # (nq,) rad or m
    q_upper: np.ndarray  # (nq,)
    v_max: np.ndarray  # (nq,) rad/s or m/s
    ee_frame: str
    fingertip_frames: tuple[str, ...]
    fingertip_keypoints: tuple[int, ...]  # MediaPipe indices (4 thumb, 8 index, 12 middle, 16 ring, 20 little)
    intermediate_frames: tuple[str, ...]
    intermediate_keypoints: tuple[int, ...]
    eef_links: tuple[str, ...]
    hand_scale: float  # robot hand size / human hand size
    urdf_xml: str  # assembled URDF, absolute mesh paths

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def full_joint_names(self) -> tuple[str, ...]:
        """Every moving joint (independent and mimic), in ``full_model`` order."""
        return tuple(self.full_model.names[1:])

    @functools.cached_property
    def visual_model(self) -> pin.GeometryModel:
        """Pinocchio visual geometries (loaded on first use: meshes are large)."""
        try:
            return pin.buildGeomFromUrdfString(self.model, self.urdf_xml, pin.GeometryType.VISUAL)
        except (RuntimeError, ValueError) as exc:
            raise H2RError(f"robot {self.name}: cannot load its visual meshes ({exc})") from None

    def summary(self) -> dict:
        """A JSON-ready description (what ``h2r robots --json`` prints)."""
        return {
            "name": self.name, "arm": self.arm, "hand": self.hand, "side": self.side,
            "dof_arm": len(self.arm_joints), "dof_hand_actuated": len(self.hand_joints), "dof_mimic": len(self.mimic),
            "joint_names": list(self.joint_names), "arm_joints": list(self.arm_joints),
            "hand_joints": list(self.hand_joints),
            "mimic": [{"name": m.name, "source": m.source, "multiplier": m.multiplier, "offset": m.offset}
                      for m in self.mimic],
            "q_lower": self.q_lower.tolist(), "q_upper": self.q_upper.tolist(), "v_max": self.v_max.tolist(),
            "ee_frame": self.ee_frame, "fingertip_frames": list(self.fingertip_frames),
            "fingertip_keypoints": list(self.fingertip_keypoints),
            "intermediate_frames": list(self.intermediate_frames),
            "intermediate_keypoints": list(self.intermediate_keypoints),
            "eef_links": list(self.eef_links), "hand_scale": self.hand_scale,
        }

    @functools.cached_property
    def _expansion(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        index = {name: i for i, name in enumerate(self.joint_names)}
        mimic = {m.name: m for m in self.mimic}
        source, scale, offset = [], [], []
        for name in self.full_joint_names:
            m = mimic.get(name)
            source.append(index[m.source if m else name])
            scale.append(m.multiplier if m else 1.0)
            offset.append(m.offset if m else 0.0)
        return np.array(source), np.array(scale), np.array(offset)

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1:] != (self.nq,):
            raise H2RError(f"robot {self.name}: q has shape {q.shape}, expected (..., {self.nq}) "
                           f"for joints {', '.join(self.joint_names)}")
        return q

    def expand(self, q: np.ndarray) -> np.ndarray:
        """Configurations of ``full_model`` (every joint) from independent ones: (..., nq) → (..., nq_full)."""
        source, scale, offset = self._expansion
        return self._check_q(q)[..., source] * scale + offset

    def full_configuration(self, q: np.ndarray) -> dict[str, float]:
        """Values of all joints, mimic joints included, by name, for one configuration (nq,)."""
        return dict(zip(self.full_joint_names, self.expand(q).tolist()))

    def frame_id(self, frame: str) -> int:
        """Index of a frame of ``model``, with an error listing the frames if it does not exist."""
        if not self.model.existFrame(frame):
            names = sorted({f.name for f in self.model.frames})
            raise H2RError(f"robot {self.name}: no frame {frame!r}; frames are {', '.join(names)}")
        return self.model.getFrameId(frame)

    @functools.cached_property
    def _data(self) -> pin.Data:
        return self.model.createData()

    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray:
        """T_base_frame (4, 4) at one configuration (nq,)."""
        fid = self.frame_id(frame)
        pin.forwardKinematics(self.model, self._data, self._check_q(q))
        return pin.updateFramePlacement(self.model, self._data, fid).homogeneous

    @functools.cached_property
    def _geometries(self) -> tuple[VisualGeometry, ...]:
        eef = set(self.eef_links)
        out = []
        for obj in self.visual_model.geometryObjects:
            frame = self.model.frames[obj.parentFrame]
            T_frame_geom = frame.placement.inverse() * obj.placement
            out.append(VisualGeometry(frame.name, int(obj.parentFrame), T_frame_geom.homogeneous,
                                      geometry_mesh(obj), frame.name in eef))
        return tuple(out)

    def visual_geometries(self) -> list[VisualGeometry]:
        """The visual meshes, in the order of the G axis of ``link_poses``."""
        return [VisualGeometry(g.link, g.frame_id, g.placement.copy(), g.mesh.copy(), g.is_eef)
                for g in self._geometries]

    @functools.cached_property
    def _batch_fk(self) -> BatchFK:
        return BatchFK.from_model(self.full_model)

    @functools.cached_property
    def _geometry_placements(self) -> tuple[np.ndarray, np.ndarray]:
        """``(parent joint (G,), T_joint_geom (G, 4, 4))``, kept in the h2r cache: reading them from
        ``visual_model`` loads every mesh, which takes seconds."""
        def build() -> tuple[np.ndarray, np.ndarray]:
            objects = self.visual_model.geometryObjects
            return (np.array([obj.parentJoint for obj in objects], dtype=int),
                    np.array([obj.placement.homogeneous for obj in objects]).reshape(-1, 4, 4))

        key = digest(self.urdf_xml, pin.__version__)
        return cached_npz(cache_dir("geometry-placements") / f"{self.name}-{key}.npz", build,
                          lambda value: {"joints": value[0], "T_joint_geom": value[1]},
                          lambda data: (data["joints"], data["T_joint_geom"]))

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """T_base_geom of every visual geometry: q (T, nq) → (T, G, 4, 4), vectorised over T."""
        q = self._check_q(q)
        joints, T_joint_geom = self._geometry_placements
        T_base_joint = self._batch_fk(self.expand(q.reshape(-1, self.nq)))  # (T, njoints, 4, 4)
        return (T_base_joint[:, joints] @ T_joint_geom).reshape(*q.shape[:-1], len(joints), 4, 4)

    def mujoco_spec(self, collisions: bool = True) -> mujoco.MjSpec:
        """A fresh ``mujoco.MjSpec`` of this robot (see ``h2r.robots.mujoco_model``), to edit or attach."""
        return build_mujoco_spec(self, collisions)

    def mujoco_model(self, collisions: bool = True) -> mujoco.MjModel:
        """A compiled ``mujoco.MjModel`` of this robot alone."""
        return self.mujoco_spec(collisions).compile()
