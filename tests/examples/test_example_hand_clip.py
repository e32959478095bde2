"""The committed example clip and the script that makes it: a simulated grasp-lift of a can, its camera
conventions, depth, mask, keypoints and scene truth."""

from __future__ import annotations

import importlib.util
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco  # noqa: E402

from h2r.formats.hand_clip import load_hand_clip  # noqa: E402
from h2r.formats.scene_truth import load_scene_truth  # noqa: E402
from h2r.sim.camera import SceneCameras, intrinsics, opencv_pose  # noqa: E402
from h2r.sim.human_hand import FINGERS, THUMB_LENGTHS  # noqa: E402
from h2r.sim.humansim import plan_clip, render_clip  # noqa: E402
from h2r.sim.scene import build_world  # noqa: E402
from retarget.hand_frame import palm_poses  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _script():
    spec = importlib.util.spec_from_file_location("make_hand_clip", EXAMPLES / "make_hand_clip.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def clip():
    return load_hand_clip(EXAMPLES / "hand_clip.npz")


@pytest.fixture(scope="module")
def truth(clip):
    return load_scene_truth(EXAMPLES / "hand_clip.npz", clip)


@pytest.fixture(scope="module")
def plan():
    script = _script()
    return plan_clip(script.SEED, script.INDEX, script.CONFIG)


def _project(K: np.ndarray, points_cam: np.ndarray) -> np.ndarray:
    uv = points_cam @ K.T
    return uv[..., :2] / uv[..., 2:]


def test_committed_clip_has_the_paper_timing_and_every_stream(clip):
    assert (EXAMPLES / "hand_clip.npz").stat().st_size <= 9e6
    assert clip.num_frames == 81 and clip.fps == 16.0 and clip.side == "right"
    assert clip.rgb is not None and clip.depth is not None and clip.hand_mask is not None
    assert clip.visible.all() and clip.text
    assert 0.2 < clip.keypoints[..., 2].min() and clip.keypoints[..., 2].max() < 1.5
    assert clip.hand_mask.any(axis=(1, 2)).all()


def test_keypoints_project_into_the_hand_mask_unless_an_object_hides_them(clip):
    height, width = clip.image_size
    uv = np.rint(_project(clip.K, clip.keypoints)).astype(int)  # (T, 21, 2)
    assert ((uv >= 0) & (uv < [width, height])).all()
    frames = np.arange(clip.num_frames)[:, None]
    in_mask = clip.hand_mask[frames, uv[..., 1], uv[..., 0]]
    hidden = clip.depth[frames, uv[..., 1], uv[..., 0]] < clip.keypoints[..., 2] - 0.005
    assert (in_mask | hidden).all()
    assert in_mask.mean() > 0.8  # the rest behind the can it holds


def test_keypoints_follow_mediapipe_order_and_a_right_hand(clip, plan):
    keypoints, scale = clip.keypoints, plan.hand.length_scale  # (T, 21, 3)
    for base, (name, (_, lengths, _)) in zip((5, 9, 13, 17), FINGERS.items()):
        chain = keypoints[:, [base, base + 1, base + 2, base + 3]]
        np.testing.assert_allclose(np.linalg.norm(np.diff(chain, axis=1), axis=-1),
                                   np.broadcast_to(np.array(lengths) * scale, (clip.num_frames, 3)), atol=1e-9,
                                   err_msg=name)
    thumb = np.linalg.norm(np.diff(keypoints[:, 1:5], axis=1), axis=-1)
    np.testing.assert_allclose(thumb, np.broadcast_to(np.array(THUMB_LENGTHS) * scale, thumb.shape), atol=1e-9)
    # right hand: (little MCP -> index MCP) x (wrist -> middle MCP) is the palm normal, the side the
    # fingers curl toward; while grasping (frame 70) every fingertip lies on that side
    grasp = keypoints[70]
    palm_normal = np.cross(grasp[5] - grasp[17], grasp[9] - grasp[0])
    assert all((grasp[tip] - grasp[tip - 3]) @ palm_normal > 0 for tip in (8, 12, 16, 20))
    assert (grasp[4] - grasp[0]) @ (grasp[5] - grasp[17]) > 0  # the thumb is on the index side


def test_palm_frame_from_the_keypoints_is_the_hand_models_frame(clip, plan):
    R_cam_hand = clip.T_world_cam[:, :3, :3].transpose(0, 2, 1) @ plan.T_world_hand[:, :3, :3]  # (T, 3, 3)
    T_cam_palm, valid = palm_poses(clip.keypoints, "right")
    assert valid.all()
    np.testing.assert_allclose(T_cam_palm[:, :3, :3], R_cam_hand, atol=1e-9)
    np.testing.assert_allclose(T_cam_palm[:, :3, 3], clip.keypoints[:, 0], atol=1e-12)


def test_the_can_is_grasped_and_lifted_and_nothing_else_moves(clip, truth, plan):
    assert truth.task == "grasp_lift"
    can = plan.layout.objects[plan.target]
    assert can.shape == "cylinder" and can.half_size_m[2] > 1.2 * can.half_size_m[0] > 0.036  # a can, 6+ cm wide
    expected = np.zeros(len(truth.object_names), bool)
    expected[plan.target] = True
    np.testing.assert_array_equal(truth.moved, expected)
    height = truth.T_world_object[:, plan.target, 2, 3]  # (T,)
    assert height[0] == pytest.approx(can.half_size_m[2]) and height[-1] - height[0] > 0.1  # lifted 10+ cm
    pixels = (truth.object_seg == plan.target + 1).sum(axis=(1, 2))
    assert pixels[0] > 1500 and (pixels > 500).all()  # large, and in view throughout
    # lifted with the hand: the can keeps its place in the palm frame from the grasp on
    T_hand_can = np.linalg.inv(plan.T_world_hand) @ truth.T_world_object[:, plan.target]
    moving = np.flatnonzero(np.linalg.norm(np.diff(truth.T_world_object[:, plan.target, :3, 3], axis=0), axis=1))
    np.testing.assert_allclose(T_hand_can[moving[0]:], np.broadcast_to(T_hand_can[-1], T_hand_can[moving[0]:].shape),
                               atol=1e-9)


def test_depth_at_the_projected_wrist_is_just_in_front_of_it(clip, truth):
    uv = np.rint(_project(clip.K, clip.keypoints[:, 0])).astype(int)  # (T, 2)
    frames = np.arange(clip.num_frames)
    seen = clip.hand_mask[frames, uv[:, 1], uv[:, 0]]
    behind_can = truth.object_seg[frames, uv[:, 1], uv[:, 0]] > 0  # the grasped can hides the wrist
    assert (seen | behind_can).all() and seen.mean() > 0.5
    gap = clip.keypoints[:, 0, 2] - clip.depth[frames, uv[:, 1], uv[:, 0]]  # (T,)
    # the wrist joint lies inside the wrist, a couple of cm behind the skin the camera sees
    assert (gap[seen] > 0.01).all() and (gap[seen] < 0.045).all() and np.median(gap[seen]) < 0.03
    assert (gap[behind_can] > 0.03).all()  # the can is in front of the hand


def test_camera_pose_intrinsics_and_depth_match_a_known_plane_and_sphere():
    height, width, fovy = 60, 100, 50.0
    camera_pos, target = np.array([0.3, -0.5, 0.6]), np.array([0.05, 0.1, 0.0])
    z_axis = (camera_pos - target) / np.linalg.norm(camera_pos - target)  # MuJoCo looks along -z
    x_axis = np.cross([0.0, 0.0, 1.0], z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    sphere, radius = np.array([0.12, 0.05, 0.08]), 0.04
    xml = f"""<mujoco><statistic extent="1" center="0 0 0"/><visual><map znear="0.02" zfar="8"/></visual>
      <worldbody><light pos="0 0 2"/>
      <camera name="c" pos="{' '.join(map(str, camera_pos))}" fovy="{fovy}"
              xyaxes="{' '.join(map(str, x_axis))} {' '.join(map(str, y_axis))}"/>
      <geom name="plane" type="plane" size="5 5 0.1"/>
      <geom name="ball" type="sphere" pos="{' '.join(map(str, sphere))}" size="{radius}"/>
      </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    T_world_cam = opencv_pose(data, model.camera("c").id)
    K = intrinsics(np.deg2rad(fovy), height, width)
    cameras = SceneCameras(model, ["c"], height, width)
    depth_m = cameras.depth_m(data, 0, T_world_cam)
    on_plane = cameras.segmentation(data, 0, T_world_cam, np.array([model.geom("plane").id]))
    ball = cameras.segmentation(data, 0, T_world_cam, np.array([model.geom("ball").id]))
    cameras.close()

    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    target_cam = R.T @ (target - t)  # the target is straight ahead (+z) in the OpenCV frame
    np.testing.assert_allclose(target_cam[:2], 0.0, atol=1e-9)
    assert target_cam[2] > 0
    assert R[2, 1] < 0  # image "down" (+y) points down in the world

    # the plane z = 0: depth along the optical axis from the ray through each pixel centre
    v, u = np.mgrid[0:height, 0:width]
    rays_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    rays_world = rays_cam @ R.T
    plane_depth = -t[2] / rays_world[..., 2]  # ray parameter = z in the camera frame (ray z = 1)
    assert on_plane.mean() > 0.5
    np.testing.assert_allclose(depth_m[on_plane], plane_depth[on_plane], rtol=2e-3, atol=1e-3)

    centre_cam = R.T @ (sphere - t)
    centre_uv = _project(K, centre_cam)
    np.testing.assert_allclose([u[ball].mean(), v[ball].mean()], centre_uv, atol=0.2)  # half a pixel off = wrong cx, cy
    nearest = centre_cam * (1 - radius / np.linalg.norm(centre_cam))  # closest surface point on the ray
    centre_pixel = np.rint(centre_uv).astype(int)
    np.testing.assert_allclose(depth_m[centre_pixel[1], centre_pixel[0]], nearest[2], atol=2e-3)


def test_script_is_deterministic_and_made_the_committed_clip(clip, truth, plan):
    small = replace(_script().CONFIG, height=60, width=104)  # a quarter of the size: same plan, same keypoints
    first, first_truth = render_clip(plan, small)
    second, second_truth = render_clip(plan_clip(_script().SEED, _script().INDEX, _script().CONFIG), small)
    for name in ("rgb", "depth", "hand_mask", "keypoints", "T_world_cam"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))
    np.testing.assert_array_equal(first_truth.object_seg, second_truth.object_seg)
    np.testing.assert_allclose(first.keypoints, clip.keypoints, atol=1e-9)
    np.testing.assert_allclose(first.T_world_cam, clip.T_world_cam, atol=1e-9)
    np.testing.assert_allclose(first_truth.T_world_object, truth.T_world_object, atol=1e-9)
    assert truth.scene_xml == build_world(plan.layout, None, 240, 416).to_xml()
