"""The model-free composite: robot over the static scene, hidden where the scene is nearer."""

import numpy as np

from h2r.formats.streams import StreamsBundle
from h2r.stages.conditions import composite_video


def test_scene_nearer_than_robot_hides_it():
    T, H, W = 2, 4, 6
    robot_depth = np.zeros((T, H, W), np.float32)
    robot_depth[:, :, 2:] = 1.0  # robot on columns 2..5 at 1 m
    seg = np.where(robot_depth > 0, 0, -1).astype(np.int16)
    scene = np.full((T, H, W), 2.0, np.float32)
    scene[:, :, 4:] = 0.5  # columns 4..5: a scene surface in front of the robot
    scene[:, 0, :] = 0.0  # row 0: unknown scene depth, the robot shows
    bundle = StreamsBundle(static_rgb=np.full((T, H, W, 3), 10, np.uint8), scene_depth=scene,
                           robot_rgb=np.full((T, H, W, 3), 200, np.uint8), robot_depth=robot_depth,
                           eef_depth=np.zeros((T, H, W), np.float32), robot_seg=seg, meta={})
    out = composite_video(bundle)[..., 0]
    assert (out[:, :, :2] == 10).all()  # no robot
    assert (out[:, 1:, 2:4] == 200).all()  # robot in front of the scene
    assert (out[:, 1:, 4:] == 10).all()  # scene in front of the robot
    assert (out[:, 0, 2:] == 200).all()  # unknown scene depth
