"""Table plane from depth (vs the plane that made it) and pose helpers."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from retarget.placement import pose_from_xyz_rpy, table_plane

K = np.array([[200.0, 0.0, 80.0], [0.0, 200.0, 60.0], [0.0, 0.0, 1.0]])


def plane_depth(normal: np.ndarray, offset: float, height: int = 120, width: int = 160) -> np.ndarray:
    """Depth of the plane ``normal · p = offset`` (camera frame) along each pixel ray."""
    v, u = np.mgrid[0:height, 0:width]
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, dtype=float)], axis=-1)
    return (offset / (rays @ normal)).astype(np.float32)


def test_up_from_depth_recovers_a_tilted_table_despite_clutter():
    up_true = pin.exp3(np.array([0.3, 0.0, 0.1])) @ np.array([0.0, -1.0, 0.0])
    depth = plane_depth(-up_true, 0.6)  # a table 0.6 m below the camera along -up
    rng = np.random.default_rng(0)
    clutter = rng.random(depth.shape) < 0.3
    depth[clutter] *= rng.uniform(0.5, 0.9, clutter.sum())  # objects and a hand in front of the table
    depth[rng.random(depth.shape) < 0.1] = 0.0  # invalid pixels
    mask = np.ones(depth.shape, dtype=bool)
    mask[:20] = False
    up, height = table_plane(depth, K, mask)
    assert np.degrees(np.arccos(np.clip(up @ up_true, -1, 1))) < 1.0
    assert abs(height - (-0.6)) < 0.005  # up · p on the table


def test_pose_from_xyz_rpy_matches_pinocchio():
    xyz_rpy = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    T = pose_from_xyz_rpy(xyz_rpy)
    assert np.allclose(T[:3, :3], pin.rpy.rpyToMatrix(*xyz_rpy[3:]))
    assert np.allclose(T[:3, 3], xyz_rpy[:3])
