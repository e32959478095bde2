"""Robot streams of registry robots: against Open3D ray casting of the original meshes, fingertip
projection, moving cameras, and the ``h2r render`` command with its streams bundle."""

from __future__ import annotations

import json

import numpy as np
import open3d as o3d
import pytest

from h2r.cli import main
from h2r.formats.hand_clip import load_hand_clip
from h2r.formats.streams import load_streams
from h2r.formats.trajectory import Trajectory, save_trajectory
from h2r.robots import load_robot
from h2r.stages.robot_rendering import camera_poses_of_base, render_robot_streams, segment_links
from render import Camera, look_at, part_from_trimesh

EXAMPLE_CLIP = "examples/hand_clip.npz"
H, W = 480, 832
CAMERA = Camera(np.array([[600.0, 0, 415.5], [0, 600.0, 239.5], [0, 0, 1]]), H, W)


@pytest.fixture(scope="module")
def robot():
    return load_robot("panda_inspire")


def _q(robot, n: int = 2) -> np.ndarray:
    mid, half = (robot.q_lower + robot.q_upper) / 2, (robot.q_upper - robot.q_lower) / 2
    return mid + half * 0.6 * np.sin(np.arange(n)[:, None] + np.arange(robot.nq)[None])


def _T_cam_base(eye=(1.4, 0.5, 0.9), target=(0.3, 0.0, 0.45)) -> np.ndarray:
    return np.linalg.inv(look_at(np.array(eye), np.array(target), np.array([0.0, 0.0, 1.0])))


def _raycast(robot, q: np.ndarray, T_cam_base: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Depth and geometry index by ray casting the robot's original (unsimplified) visual meshes."""
    scene = o3d.t.geometry.RaycastingScene()
    for g, T in zip(robot.visual_geometries(), T_cam_base @ robot.link_poses(q[None])[0]):
        part = part_from_trimesh(g.mesh, g.link)
        vertices = part.vertices @ T[:3, :3].T + T[:3, 3]
        scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(part.faces.astype(np.uint32)))
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    directions = np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3) @ np.linalg.inv(camera.K).T
    hit = scene.cast_rays(o3d.core.Tensor(np.hstack([np.zeros_like(directions), directions]).astype(np.float32)))
    t_hit = hit["t_hit"].numpy().reshape(camera.height, camera.width)
    ids = hit["geometry_ids"].numpy().astype(np.int64).reshape(camera.height, camera.width)
    return np.where(np.isfinite(t_hit), t_hit, 0.0), np.where(np.isfinite(t_hit), ids, -1)


def test_full_size_streams_match_raycasting_of_original_meshes(robot) -> None:
    q, T_cam_base = _q(robot), _T_cam_base()
    streams = render_robot_streams(robot, q, T_cam_base, CAMERA)
    eef_index = [i for i, g in enumerate(robot.visual_geometries()) if g.is_eef]
    for t in range(len(q)):
        depth, ids = _raycast(robot, q[t], T_cam_base, CAMERA)
        both = (depth > 0) & streams.mask[t]
        assert both.sum() > 5000
        assert np.median(np.abs(streams.depth_m[t][both] - depth[both])) <= 1e-3
        assert np.mean(streams.mask[t] == (ids >= 0)) >= 0.99
        assert np.mean(streams.seg[t] == ids) >= 0.99
        eef_pixels = np.isin(streams.seg[t], eef_index)
        assert eef_pixels.any() and np.array_equal(streams.eef_depth_m[t] > 0, eef_pixels)
    assert len(segment_links(robot)) == len(robot.visual_geometries())


def test_fingertip_frame_projects_onto_the_rendered_fingertip(robot) -> None:
    q = _q(robot, 1)[0]
    links = segment_links(robot)
    for tip, distal in (("index_tip", "index_intermediate"), ("thumb_tip", "thumb_distal")):
        T_base_tip = robot.frame_pose(q, tip)
        z_tip, p_tip = T_base_tip[:3, 2], T_base_tip[:3, 3]
        # Side-on views (the finger axis across the image, its tip at the end); keep the least occluded.
        views = []
        for side in (T_base_tip[:3, 0], -T_base_tip[:3, 0], T_base_tip[:3, 1], -T_base_tip[:3, 1]):
            T_cam_base = np.linalg.inv(look_at(p_tip + 0.6 * side, p_tip, z_tip))
            seg = render_robot_streams(robot, q[None], T_cam_base, CAMERA).seg[0]
            views.append(((seg == links.index(distal)).sum(), T_cam_base, seg))
        _, T_cam_base, seg = max(views, key=lambda view: view[0])
        tip_uv = CAMERA.project((T_cam_base @ np.append(p_tip, 1.0))[:3])
        back_uv = CAMERA.project((T_cam_base @ np.append(p_tip - 0.02 * z_tip, 1.0))[:3])
        v, u = np.nonzero(seg == links.index(distal))
        assert len(u) > 200
        axis = (tip_uv - back_uv) / np.linalg.norm(tip_uv - back_uv)
        along = (np.stack([u, v], 1) - tip_uv) @ axis  # pixel offsets past the tip (> 0) along the finger
        assert abs(along.max()) <= 1.5
        assert np.hypot(u - tip_uv[0], v - tip_uv[1]).min() <= 1.5


def test_moving_camera_keeps_the_base_fixed_in_the_world() -> None:
    T_cam_base = _T_cam_base()
    T_world_cam = np.stack([np.eye(4), look_at(np.array([0.1, 0.0, 0.0]), np.array([0.1, 0.0, 1.0]),
                                               np.array([0.0, -1.0, 0.0]))])
    poses = camera_poses_of_base(T_cam_base, 2, T_world_cam)
    assert np.allclose(T_world_cam[1] @ poses[1], T_world_cam[0] @ poses[0])
    assert np.allclose(poses[0], T_cam_base)


def test_out_of_view_robot_gives_empty_streams(robot) -> None:
    away = _T_cam_base(eye=(1.4, 0.5, 0.9), target=(3.0, 1.0, 1.2))
    streams = render_robot_streams(robot, _q(robot, 2), away, CAMERA.resized(60, 104))
    assert not streams.mask.any() and not streams.eef_depth_m.any() and not streams.rgb.any()


def _trajectory(robot, clip, joint_names=None) -> Trajectory:
    return Trajectory(q=_q(robot, clip.num_frames), joint_names=joint_names or robot.joint_names, fps=clip.fps,
                      robot=robot.name, T_cam_base=_T_cam_base((0.9, 0.3, 0.7), (0.35, 0.0, 0.35)))


def test_render_command_writes_a_bundle(robot, tmp_path, capsys) -> None:
    clip = load_hand_clip(EXAMPLE_CLIP)
    save_trajectory(tmp_path / "traj.npz", _trajectory(robot, clip))
    out = tmp_path / "streams"
    assert main(["render", str(tmp_path / "traj.npz"), "--clip", EXAMPLE_CLIP, "-o", str(out), "--size", "60x104"]) == 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["image_size"] == [60, 104] and meta["robot"] == "panda_inspire" and meta["num_frames"] == clip.num_frames
    assert len(meta["seg_is_eef"]) == len(meta["seg_links"]) and meta["camera"] == "fixed"
    assert (out / "preview.mp4").stat().st_size > 1000
    bundle = load_streams(out)
    assert bundle.static_rgb.shape == (clip.num_frames, 60, 104, 3) and bundle.robot_seg.dtype == np.int16
    assert bundle.robot_rgb.any() and bundle.scene_depth.min() > 0
    assert np.array_equal(bundle.eef_depth > 0, np.isin(bundle.robot_seg, np.flatnonzero(meta["seg_is_eef"])))
    # An existing output is refused without --overwrite, before any rendering.
    assert main(["render", str(tmp_path / "traj.npz"), "--clip", EXAMPLE_CLIP, "-o", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_render_command_rejects_mismatched_joints_and_frames(robot, tmp_path, capsys) -> None:
    clip = load_hand_clip(EXAMPLE_CLIP)
    names = tuple(reversed(robot.joint_names))
    save_trajectory(tmp_path / "bad.npz", _trajectory(robot, clip, joint_names=names))
    assert main(["render", str(tmp_path / "bad.npz"), "--clip", EXAMPLE_CLIP, "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "do not match robot panda_inspire" in err and err.count("\n") == 1
    short = _trajectory(robot, clip)
    save_trajectory(tmp_path / "short.npz", Trajectory(short.q[:5], short.joint_names, short.fps, short.robot,
                                                       short.T_cam_base))
    assert main(["render", str(tmp_path / "short.npz"), "--clip", EXAMPLE_CLIP, "-o", str(tmp_path / "o")]) == 2
    assert "frames" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
