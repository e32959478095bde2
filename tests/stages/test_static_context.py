"""Static context of hand clips: fixed camera (clean plate) and moving camera (TSDF) paths."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from skimage.metrics import peak_signal_noise_ratio

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip
from h2r.stages.static_context import clip_camera, is_moving, static_context
from render import Camera, MeshPart, Rasterizer, look_at

H, W, T = 72, 96, 8
K = np.array([[90.0, 0, 47.5], [0, 90.0, 35.5], [0, 0, 1]])


def _scene() -> MeshPart:
    wall = trimesh.creation.box((3.0, 2.0, 0.02), trimesh.transformations.translation_matrix([0, 0, 1.5]))
    block = trimesh.creation.box((0.3, 0.3, 0.3), trimesh.transformations.translation_matrix([0.1, 0.1, 1.2]))
    mesh = trimesh.util.concatenate([wall, block])
    vertices, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=0.03)
    x, y, z = vertices.T
    rgb = np.stack([128 + 90 * np.sin(7 * x), 128 + 90 * np.cos(6 * y + z), 128 + 80 * np.sin(5 * (x - y))], -1)
    return MeshPart("scene", vertices, faces, rgb.astype(np.uint8))


def _frames(T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rasterizer = Rasterizer([_scene()], H, W, ambient=1.0, cull_closed=False)
    streams = rasterizer.render(np.linalg.inv(T_world_cam)[:, None], Camera(K, H, W))
    rasterizer.release()
    return streams.rgb, streams.depth_m


def _keypoints() -> np.ndarray:
    """A small flat 'hand' seen in the first frame only (NaN afterwards)."""
    keypoints = np.full((T, 21, 3), np.nan)
    keypoints[0] = np.array([-0.2, 0.1, 0.8]) + np.stack([0.01 * (np.arange(21) % 5), 0.01 * (np.arange(21) // 5),
                                                          np.zeros(21)], 1)
    return keypoints


def _clip(T_world_cam: np.ndarray, **overrides) -> HandClip:
    rgb, depth = _frames(T_world_cam)
    fields = {"keypoints": _keypoints(), "fps": 16.0, "K": K, "image_size": (H, W), "rgb": rgb, "depth": depth,
              "hand_mask": np.zeros((T, H, W), bool), "T_world_cam": T_world_cam}
    return HandClip(**{**fields, **overrides})


def _moving() -> np.ndarray:
    return np.stack([look_at(np.array([0.04 * t - 0.15, 0.0, 0.0]), np.array([0.0, 0.0, 1.5]),
                             np.array([0.0, -1.0, 0.0])) for t in range(T)])


def test_moving_camera_renders_the_fused_scene_along_the_path() -> None:
    clip = _clip(_moving())
    assert is_moving(clip.T_world_cam)
    static_rgb, scene_depth = static_context(clip, clip_camera(clip))
    assert static_rgb.shape == (T, H, W, 3) and scene_depth.shape == (T, H, W)
    for t in (0, T // 2, T - 1):
        assert peak_signal_noise_ratio(clip.rgb[t], static_rgb[t]) >= 25.0
        assert np.median(np.abs(scene_depth[t] - clip.depth[t])) < 0.01


def test_fixed_camera_gives_one_plate_frame_at_the_requested_size() -> None:
    fixed = np.repeat(_moving()[:1], T, axis=0)
    clip = _clip(fixed, hand_mask=None)  # the hand mask comes from the keypoints
    camera = clip_camera(clip).resized(36, 48)
    static_rgb, scene_depth = static_context(clip, camera)
    assert static_rgb.shape == (1, 36, 48, 3) and scene_depth.shape == (1, 36, 48)
    assert np.all(scene_depth > 0)


def test_missing_inputs_raise_one_line_errors() -> None:
    with pytest.raises(H2RError, match="no rgb"):
        static_context(_clip(_moving(), rgb=None), Camera(K, H, W))
    with pytest.raises(H2RError, match="needs depth"):
        static_context(_clip(_moving(), depth=None), Camera(K, H, W))
