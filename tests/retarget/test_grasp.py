"""Grasp-aware retargeting: signed distances against MuJoCo's, the grasp axis, and fingertips closing on a held
object (retarget.grasp)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from retarget.errors import RetargetError
from retarget.grasp import ObjectGeometry, grasp_axis, signed_distance
from retarget.placement import pose_from_xyz_rpy
from retarget.retargeter import Retargeter
from retarget.spec import RetargetConfig
from retarget.synthetic import keypoints_from_robot, smooth_joint_motion

FPS = 16.0
T_CAM_BASE = pose_from_xyz_rpy([0.1, 0.45, 1.1, -np.pi / 2, 0.0, 0.3])
SHAPES = [("box", (0.03, 0.02, 0.04)), ("sphere", (0.03, 0.0, 0.0)), ("cylinder", (0.03, 0.05, 0.0)),
          ("capsule", (0.02, 0.04, 0.0)), ("ellipsoid", (0.042, 0.038, 0.0285))]


def _pose(seed: int) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = Rotation.random(random_state=seed).as_matrix(), (0.1, -0.2, 0.3)
    return T


def _mujoco_distances(kind: str, size: tuple, T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distances from ``points`` to the geom by ``mj_geomDistance`` (a 0.1 mm probe sphere), negative inside."""
    quat = Rotation.from_matrix(T[:3, :3]).as_quat()[[3, 0, 1, 2]]
    sizes = " ".join(str(s) for s in size if s > 0)
    xml = (f'<mujoco><worldbody><body pos="{" ".join(map(str, T[:3, 3]))}" quat="{" ".join(map(str, quat))}">'
           f'<geom type="{kind}" size="{sizes}"/></body><body mocap="true"><geom type="sphere" size="0.0001" '
           'contype="0" conaffinity="0"/></body></worldbody></mujoco>')
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    out = []
    for p in points:
        data.mocap_pos[0] = p
        mujoco.mj_kinematics(model, data)
        out.append(mujoco.mj_geomDistance(model, data, 0, 1, 1.0, None) + 0.0001)
    return np.array(out)


@pytest.mark.parametrize("kind, size", SHAPES)
def test_signed_distance_matches_mujoco(kind, size):
    T = _pose(1)
    points = T[:3, 3] + np.random.default_rng(0).normal(0.0, 0.04, (150, 3))
    reference = _mujoco_distances(kind, size, T, points)
    ours = signed_distance(points, ObjectGeometry("o", kind, np.array(size), T[None]).params())[0]
    outside, near = reference > 0, np.abs(reference) < 0.01
    # the ellipsoid's distance is a bound, exact on the surface; the others are exact
    tolerance = 2e-4 if kind == "ellipsoid" else 1e-7
    assert np.abs(ours - reference)[outside & near].max() < tolerance
    assert (ours[~outside] < 5e-4).all(), "points MuJoCo finds inside are inside"


def test_grasp_axis_straddles_the_narrow_side_toward_the_thumb():
    box = ObjectGeometry("box", "box", np.array([0.05, 0.02, 0.03]), np.eye(4)[None]).params()[0]
    down = np.array([0.0, 0.0, -1.0])  # grasped from above
    axis = grasp_axis(box, down, thumb_side=np.array([0.0, -1.0, 0.0]))
    assert np.allclose(axis, [0.0, -1.0, 0.0]), "across the 4 cm side, not the 10 cm one, toward the thumb"
    side = grasp_axis(box, np.array([0.0, 1.0, 0.0]), thumb_side=np.array([1.0, 0.0, 0.0]))
    assert np.allclose(side, [0.0, 0.0, 1.0]), "from the side: the 6 cm height is narrower than the 10 cm length"


def test_bad_object_geometry_raises_one_line_errors():
    with pytest.raises(RetargetError, match="kind 'mesh'") as info:
        ObjectGeometry("o", "mesh", np.ones(3), np.eye(4)[None])
    assert "\n" not in str(info.value)
    with pytest.raises(RetargetError, match="positive"):
        ObjectGeometry("o", "box", np.array([0.1, 0.0, 0.1]), np.eye(4)[None])
    with pytest.raises(RetargetError, match=r"\(T, 4, 4\)"):
        ObjectGeometry("o", "sphere", np.array([0.1, 0.0, 0.0]), np.eye(4))


@pytest.fixture(scope="module")
def held_sphere_clip(panda_allegro_model):
    """A 16-frame clip of the robot's own motion and a 3 cm sphere among its fingertips, moving with the hand."""
    model, spec = panda_allegro_model
    retargeter = Retargeter(model, spec, RetargetConfig(hand_scale=1.6))
    q = smooth_joint_motion(spec, 16, FPS, 5)
    keypoints = keypoints_from_robot(retargeter.kin, spec, q, T_CAM_BASE, "right", scale=1.6)
    T_cam_object = np.tile(np.eye(4), (16, 1, 1))
    T_cam_object[:, :3, 3] = np.nanmean(keypoints[:, [4, 8, 12, 16]], axis=1)
    sphere = ObjectGeometry("ball", "sphere", np.array([0.03, 0.0, 0.0]), T_cam_object)
    return retargeter, keypoints, sphere


def test_fingertips_close_on_a_held_object(held_sphere_clip):
    retargeter, keypoints, sphere = held_sphere_clip
    result = retargeter.retarget(keypoints, FPS, "right", T_cam_base=T_CAM_BASE, objects=[sphere])
    grasp, config = result.report["grasp"], retargeter.config
    assert grasp["enabled"] and grasp["held_frames"] == 16 and grasp["held_objects"] == ["ball"]
    assert grasp["penetration_mm"]["max"] < 2.0, "the intermediate links and the finger left off stay out of it"
    assert grasp["contact_gap_err_mm"]["max"] < 0.5, "the touching fingertips at their commanded gap (the rest left out)"
    assert grasp["wrist_followed_frames"] == 0, "held throughout: the contacts place the hand in every frame"
    targets, _ = retargeter.targets(retargeter.observe(keypoints, FPS, "right"), T_CAM_BASE, [sphere])
    touching = targets.grasp.touching[0]
    assert (targets.grasp.touching == touching).all() and touching.tolist() == [True, True, True, False], \
        "the thumb and the two fingers that fit 2 cm apart across 60 % of the 6 cm ball"
    # the thumb opposite the fingers: tips on both sides of the centre, as far apart as the ball is wide
    kin, spec = retargeter.kin, retargeter.spec
    tips = np.array([[np.array(kin.frame_position(f)(qt)).ravel() for f in spec.fingertip_frames]
                     for qt in result.q])  # (T, F, 3) base frame
    centre = (np.linalg.inv(T_CAM_BASE) @ sphere.T_cam_object)[:, :3, 3]
    thumb, index = tips[:, 0] - centre, tips[:, 1] - centre
    cos = np.einsum("ti,ti->t", thumb, index) / np.linalg.norm(thumb, axis=1) / np.linalg.norm(index, axis=1)
    assert (cos < -0.5).all()
    expected = sphere.size_m[0] + config.grasp_pad_m - config.grasp_squeeze_m
    reach = np.linalg.norm(tips - centre[:, None], axis=2)  # (T, F)
    assert np.abs(reach[:, touching] - expected).mean() < 2e-3, "fingertips at the commanded depth in the ball"
    assert (reach[:, ~touching] > sphere.size_m[0]).all(), "the finger that does not fit stays out of the ball"
    assert result.report["joint_limit_violations"] == 0 and result.report["velocity_limit_violations"] == 0


def test_away_from_objects_the_report_follows_the_wrist_in_every_frame(held_sphere_clip):
    retargeter, keypoints, sphere = held_sphere_clip
    poses = np.tile(sphere.T_cam_object[0], (16, 1, 1))
    poses[:, 0, 3] += 0.4  # 40 cm to the side, still: never touched, never held
    far = ObjectGeometry("far", "sphere", sphere.size_m, poses)
    result = retargeter.retarget(keypoints, FPS, "right", T_cam_base=T_CAM_BASE, objects=[far])
    grasp = result.report["grasp"]
    assert grasp["held_frames"] == 0 and grasp["wrist_followed_frames"] == 16
    assert grasp["wrist_followed_pos_err_mm"] == result.report["wrist_pos_err_mm"]
    assert grasp["wrist_followed_pos_err_mm"]["max"] < 1.0, "the robot's own motion: its wrist is reached"


def test_no_geometry_leaves_the_solution_unchanged_and_says_so(held_sphere_clip):
    retargeter, keypoints, _ = held_sphere_clip
    plain = retargeter.retarget(keypoints, FPS, "right", T_cam_base=T_CAM_BASE)
    empty = retargeter.retarget(keypoints, FPS, "right", T_cam_base=T_CAM_BASE, objects=())
    assert np.array_equal(plain.q, empty.q)
    assert plain.report["grasp"] == {"enabled": False, "note": plain.report["grasp"]["note"]}
    assert "no object geometry" in plain.report["grasp"]["note"]


def test_the_hand_comes_in_from_a_pregrasp_behind_the_object_and_squeezes_while_holding(panda_allegro_model):
    """A 3 cm ball lifted from frame 30 with every hand keypoint 1 cm off its surface from frame 28: before the
    hold the fingertips are drawn to contacts ``grasp_clearance_m`` out and ``2 grasp_clearance_m`` back
    against the palm normal, then forward along it to beside the ball, then in to ``grasp_standoff_m`` off its
    surface; while held, ``grasp_squeeze_m`` into it."""
    from retarget.grasp import grasp_targets

    _, spec = panda_allegro_model
    config, T, start = RetargetConfig(), 48, 28
    poses = np.tile(np.eye(4), (T, 1, 1))
    poses[30:, 2, 3] = np.linspace(0.0, 0.02, T - 30)
    ball = ObjectGeometry("ball", "sphere", np.array([0.03, 0.0, 0.0]), poses)
    keypoints = np.zeros((T, 21, 3))
    keypoints[:, :, 0] = np.where(np.arange(T) >= start, 0.04, 0.3)[:, None]
    keypoints[:, :, 2] = poses[:, None, 2, 3]
    palm_normal = np.array([-1.0, 0.0, 0.0])  # toward the ball
    R_base_palm = np.tile(np.column_stack([palm_normal, [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]), (T, 1, 1))
    targets = grasp_targets(keypoints, np.ones(T, dtype=bool), [ball], np.eye(4), R_base_palm, spec, config, FPS)
    lead = round(config.grasp_lead_s * FPS)
    assert (targets.held == (np.arange(T) >= start)).all()
    assert targets.approach[start - lead] < 0.1 and (targets.approach[start - lead // 2:start] == 1).all()
    a, ratio = targets.approach[start - lead:start - lead // 2], config.grasp_point / config.fingertip
    share = a**2 * ratio / ((1 - a) ** 2 + a**2 * ratio)  # the contacts' part in placing the hand
    assert np.allclose(np.diff(share), share[0], atol=1e-6), "the contacts take the hand over at an even pace"
    assert (targets.approach[:start - lead] == 0).all()

    def surface_gap(t):
        return np.linalg.norm(targets.contact_base[t] - poses[t, :3, 3], axis=1) - 0.03

    pre = start - lead // 2  # the lead's middle: the pre-grasp
    behind = (targets.contact_base[pre] - poses[pre, :3, 3]) @ palm_normal
    assert (surface_gap(pre) > config.grasp_clearance_m).all()
    assert (behind < -1.5 * config.grasp_clearance_m).all(), "the fingertips wait behind the ball"
    beside = start - lead + 3 * lead // 4 - 1  # half the way in: level with the contacts, open round the ball
    assert np.allclose(surface_gap(beside), config.grasp_pad_m + config.grasp_clearance_m, atol=1e-3)
    assert np.allclose((targets.contact_base[beside] - poses[beside, :3, 3]) @ palm_normal, 0.0, atol=0.02)
    assert np.allclose(surface_gap(start - 1), config.grasp_pad_m + config.grasp_standoff_m, atol=1e-4), \
        "clear of the surface before the hold"
    assert np.allclose(surface_gap(T - 1), config.grasp_pad_m - config.grasp_squeeze_m, atol=1e-4)


def test_an_object_slid_on_its_support_is_pushed_and_left_to_the_human_hand(held_sphere_clip):
    """A 3 cm ball slid 5 cm along the base's x with the hand 1 cm behind it is pushed, not held: no contacts, no
    lead-in, and the objective neither keeps the hand out of it nor pulls it in (its penetration terms off there);
    the same ball lifted 2 cm as it goes is held."""
    from retarget.grasp import PARAMS_PER_OBJECT, grasp_targets

    retargeter, _, _ = held_sphere_clip
    spec, config, T = retargeter.spec, retargeter.config, 16
    poses = np.tile(np.eye(4), (T, 1, 1))
    poses[:, 0, 3] = np.linspace(0.0, 0.05, T)
    keypoints = np.zeros((T, 21, 3))
    keypoints[:, :, 0] = poses[:, None, 0, 3] - 0.04
    R_base_palm = np.tile(np.eye(3), (T, 1, 1))
    valid = np.ones(T, dtype=bool)
    slid = grasp_targets(keypoints, valid, [ObjectGeometry("ball", "sphere", np.array([0.03, 0.0, 0.0]), poses)],
                         np.eye(4), R_base_palm, spec, config, FPS)
    assert slid.pushed.all() and not slid.held.any() and not slid.approach.any() and not slid.touching.any()
    lifted_poses = poses.copy()
    lifted_poses[:, 2, 3] = np.linspace(0.0, 0.02, T)
    lifted = grasp_targets(keypoints, valid, [ObjectGeometry("ball", "sphere", np.array([0.03, 0.0, 0.0]),
                                                             lifted_poses)], np.eye(4), R_base_palm, spec, config, FPS)
    assert lifted.held.all() and not lifted.pushed.any()
    objective = retargeter.solvers(True)[0].objective
    plain = retargeter.targets(retargeter.observe(held_sphere_clip[1], FPS, "right"), T_CAM_BASE)[0]
    known = 3 + 9 + 3 * objective.num_vectors + 2 * len(objective.pairs) + 1 + PARAMS_PER_OBJECT + 1
    for grasp, expected in ((slid, 0.0), (lifted, 1.0)):
        columns = objective.params(dataclasses.replace(plain, grasp=grasp))
        assert (columns[known] == expected).all(), "the penetration terms off while pushing, on while holding"


@pytest.mark.parametrize("low_m, palm_normal, expected_m", [(0.0, (0.0, 0.0, -1.0), 0.0),  # the default: the centre
                                                            (0.01, (0.0, 0.0, -1.0), 0.01),  # palm down
                                                            (0.02, (0.0, 0.0, -1.0), 0.012),  # 40 % of the radius
                                                            (0.01, (-1.0, 0.0, 0.0), 0.0)])  # from the side
def test_a_palm_down_hand_grasps_a_low_object_below_its_centre(panda_allegro_model, low_m, palm_normal, expected_m):
    """A 3 cm ball held from frame 0: with ``grasp_low_m`` a palm-down hand's contacts lie on the ball's section that
    far below its centre (at most ``LOW_SHARE`` of its radius), the fingertips then wrapping under its widest one; a
    hand from the side keeps them level with the centre."""
    from retarget.grasp import grasp_targets

    _, spec = panda_allegro_model
    config, T = RetargetConfig(grasp_low_m=low_m), 16
    poses = np.tile(np.eye(4), (T, 1, 1))
    poses[:, 2, 3] = np.linspace(0.0, 0.02, T)
    ball = ObjectGeometry("ball", "sphere", np.array([0.03, 0.0, 0.0]), poses)
    keypoints = np.zeros((T, 21, 3))
    keypoints[:, :, 2] = poses[:, None, 2, 3] + 0.035
    normal = np.array(palm_normal)
    R_base_palm = np.tile(np.column_stack([normal, [0.0, 1.0, 0.0], np.cross(normal, [0.0, 1.0, 0.0])]), (T, 1, 1))
    targets = grasp_targets(keypoints, np.ones(T, dtype=bool), [ball], np.eye(4), R_base_palm, spec, config, FPS)
    assert targets.held.all()
    offset = targets.contact_base[0, targets.touching[0]] - poses[0, :3, 3]  # the contacts from the ball's centre
    reach = 0.03 + config.grasp_pad_m - config.grasp_squeeze_m
    # from the side the fingers lie one above another, evenly about the centre: their mean height is the section's
    assert np.isclose(offset[:, 2].mean(), -expected_m * reach / 0.03, atol=1e-4), "on the ball's section that far down"
