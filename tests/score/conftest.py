"""Small simulated human clips for the scoring tests: a scene of ``h2r.sim.scene`` filmed by its fixed camera,
objects at scripted poses, and the example clip's hand keypoints (48x80, 12 frames).

The video is the scene rendered by MuJoCo with the objects where the poses put them; no hand is drawn in it
(its mask is empty), so the frames are exactly the scene truth's world and a robot retargeted from the
keypoints stands where the hand would have been.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from h2r.formats.hand_clip import HandClip, load_hand_clip  # noqa: E402
from h2r.formats.scene_truth import SceneTruth, save_simulated_clip  # noqa: E402
from h2r.sim.camera import intrinsics  # noqa: E402
from h2r.stages.static_context import StaticScene  # noqa: E402
from h2r.sim.scene import SceneConfig, build_world, sample_layout  # noqa: E402

H, W, FRAMES = 48, 80, 12
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "hand_clip.npz"
LIFT_M = 0.12


def simulated_clip(seed: int, moving: bool, camera_index: int = 0, size: tuple[int, int] = (H, W)
                   ) -> tuple[HandClip, SceneTruth]:
    """A clip whose first object rises by ``LIFT_M`` over the clip (``moving``) or in which nothing moves, seen by
    the layout's fixed (``camera_index`` 0) or moving (1) camera."""
    H, W = size
    layout = sample_layout(np.random.default_rng(seed), SceneConfig(n_objects=(2, 3)))
    scene_xml = build_world(layout, None, H, W).to_xml()
    camera = layout.cameras[camera_index]
    T_world_cam = camera.poses(FRAMES)
    start = np.tile(np.eye(4), (len(layout.objects), 1, 1))
    for i, obj in enumerate(layout.objects):
        start[i, :3, 3] = obj.pos_m
        c, s = np.cos(obj.yaw), np.sin(obj.yaw)
        start[i, :2, :2] = [[c, -s], [s, c]]
    poses = np.repeat(start[None], FRAMES, axis=0)
    if moving:
        poses[:, 0, 2, 3] += LIFT_M * np.linspace(0.0, 1.0, FRAMES)
    scene = StaticScene(scene_xml, [camera.name], [o.name for o in layout.objects], H, W)
    rgb, depth = [], []
    for t in range(FRAMES):
        scene.set_objects(poses[t])
        frame_rgb, frame_depth = scene.render(camera.name, T_world_cam[t:t + 1])
        rgb.append(frame_rgb[0])
        depth.append(frame_depth[0])
    scene.close()
    example = load_hand_clip(EXAMPLE)
    frames = np.linspace(0, example.num_frames - 1, FRAMES).round().astype(int)
    clip = HandClip(keypoints=example.keypoints[frames], fps=8.0, K=intrinsics(camera.fovy, H, W), image_size=(H, W),
                    rgb=np.stack(rgb), depth=np.stack(depth), hand_mask=np.zeros((FRAMES, H, W), bool),
                    side="right", T_world_cam=T_world_cam)
    truth = SceneTruth(scene_xml=scene_xml, object_names=tuple(o.name for o in layout.objects), T_world_object=poses,
                       object_seg=np.zeros((FRAMES, H, W), np.uint8), task="grasp_lift" if moving else "reach")
    return clip, truth


@pytest.fixture(scope="session")
def clip_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with one clip in which an object moves and one in which nothing does."""
    folder = tmp_path_factory.mktemp("humansim")
    for index, moving in enumerate((True, False)):
        save_simulated_clip(folder / f"clip_{index:05d}.npz", *simulated_clip(3 + index, moving))
    return folder
