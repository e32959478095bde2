"""Static context of a simulated clip: the robot-free scene in the clip's start state, rendered along the
clip's camera path (the paper's ``Π_S(S_0; C_1:F)``).

An episode stores its robot-free world as MJCF (``scene_xml``) and its object poses per frame, so a clip
that starts mid-episode sees the objects where they are at its first frame, not where the episode began.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from h2r.errors import H2RError
from h2r.sim.camera import SceneCameras
from h2r.sim.scene import SCENE_PREFIX, set_object_poses

# a fixed camera's static context in training clips: its first frame (robot included) or a robot-free render
STATIC_CONTEXTS = ("first_frame", "robot_free")


class StaticScene:
    """The robot-free world of one episode, with one renderer for all its cameras."""

    def __init__(self, scene_xml: str, camera_names: Sequence[str], object_names: Sequence[str],
                 height: int, width: int):
        try:
            self.model = mujoco.MjModel.from_xml_string(scene_xml)
        except ValueError as exc:
            raise H2RError(f"the episode's scene_xml does not compile ({exc}); regenerate it with `h2r simdata`") \
                from None
        self.data = mujoco.MjData(self.model)
        self.camera_names = list(camera_names)
        self.qpos_adr = [int(self.model.joint(SCENE_PREFIX + name).qposadr[0]) for name in object_names]
        self.cameras = SceneCameras(self.model, [SCENE_PREFIX + c for c in camera_names], height, width)

    def set_objects(self, T_world_object: np.ndarray | None) -> None:
        """Put the objects at ``T_world_object (N, 4, 4)`` (None: their start poses in ``scene_xml``)."""
        self.data.qpos[:] = self.model.qpos0
        if T_world_object is not None:
            set_object_poses(self.data, self.qpos_adr, T_world_object)
        mujoco.mj_forward(self.model, self.data)

    def render(self, camera: str, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(rgb (F, H, W, 3) uint8, depth_m (F, H, W) float32)`` of ``camera`` at each pose of
        ``T_world_cam (F, 4, 4)``, objects as last set."""
        if camera not in self.camera_names:
            raise H2RError(f"unknown camera {camera!r}; the scene has {', '.join(self.camera_names)}")
        index = self.camera_names.index(camera)
        rgb = np.stack([self.cameras.rgb(self.data, index, T) for T in T_world_cam])
        depth_m = np.stack([self.cameras.depth_m(self.data, index, T) for T in T_world_cam])
        return rgb, depth_m

    def close(self) -> None:
        self.cameras.close()
