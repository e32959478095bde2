"""CasADi forward kinematics vs Pinocchio, vs finite differences, and mimic couplings."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from retarget.errors import RetargetError
from retarget.kinematics import CasadiKinematics


def all_frames_function(kin: CasadiKinematics) -> ca.Function:
    """``q -> (R (3, 3F), p (3, F))`` for every frame, in model order."""
    exprs = [kin.frame_expr(i) for i in range(kin.model.nframes)]
    return ca.Function("all", [kin.q], [ca.horzcat(*[R for R, _ in exprs]), ca.horzcat(*[p for _, p in exprs])])


def assert_fk_matches_pinocchio(model: pin.Model, random_qs, n: int = 100) -> None:
    kin = CasadiKinematics(model)
    fk = all_frames_function(kin)
    data = model.createData()
    for q in random_qs(model, n, 0):
        R_all, p_all = (np.array(x) for x in fk(q))
        pin.framesForwardKinematics(model, data, q)
        for j in range(model.nframes):
            ref = data.oMf[j]
            assert np.abs(p_all[:, j] - ref.translation).max() < 1e-9, model.frames[j].name
            R = R_all[:, 3 * j:3 * j + 3]
            assert np.linalg.norm(pin.log3(ref.rotation.T @ R)) < 1e-9, model.frames[j].name


@pytest.mark.parametrize("name", ["panda", "allegro", "mimic_finger"])
def test_fk_equals_pinocchio_on_every_frame(name, urdf_model, random_qs):
    assert_fk_matches_pinocchio(urdf_model(name), random_qs)


def assert_jacobian_matches(model: pin.Model, frame: str, random_qs) -> None:
    kin = CasadiKinematics(model)
    pose, jac = kin.frame_pose(frame), kin.frame_jacobian(frame)
    data = model.createData()
    eps = 1e-6
    for q in random_qs(model, 5, 1):
        J = np.array(jac(q))
        J_fd = np.zeros_like(J)
        for k in range(model.nq):
            dq = np.zeros(model.nq)
            dq[k] = eps
            (R_plus, p_plus), (R_minus, p_minus) = pose(q + dq), pose(q - dq)
            J_fd[:3, k] = (np.array(p_plus) - np.array(p_minus)).ravel() / (2 * eps)
            J_fd[3:, k] = pin.log3(np.array(R_plus) @ np.array(R_minus).T) / (2 * eps)
        assert np.abs(J - J_fd).max() < 1e-6
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J_pin = pin.getFrameJacobian(model, data, model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED)
        assert np.abs(J - J_pin).max() < 1e-9


@pytest.mark.parametrize("name", ["panda", "allegro", "mimic_finger"])
def test_jacobian_equals_finite_differences_and_pinocchio(name, urdf_model, random_qs):
    model = urdf_model(name)
    assert_jacobian_matches(model, model.frames[-1].name, random_qs)


def test_mimic_joint_follows_multiplier_and_offset(urdf_model, random_qs):
    model = urdf_model("mimic_finger")
    assert model.nq == 3, "mimic coordinates are not part of q"
    assert [model.joints[i].shortname() for i in range(1, model.njoints)][-1] == "JointModelMimic"
    kin = CasadiKinematics(model)
    proximal, distal = kin.frame_pose("proximal"), kin.frame_pose("distal")
    for q in random_qs(model, 20, 2):
        R_prox, _ = proximal(q)
        R_dist, _ = distal(q)
        R_rel = np.array(R_prox).T @ np.array(R_dist)
        angle = 0.7 * q[2] + 0.1  # <mimic multiplier="0.7" offset="0.1"/>, axis (0, -1, 0)
        expected = pin.exp3(np.array([0.0, -angle, 0.0]))
        assert np.abs(R_rel - expected).max() < 1e-12


def test_unknown_frame_lists_frames(urdf_model):
    kin = CasadiKinematics(urdf_model("mimic_finger"))
    with pytest.raises(RetargetError, match="frames: .*tip"):
        kin.frame_position("no_such_frame")


def test_every_registered_robot(random_qs):
    robots = pytest.importorskip("h2r.robots")
    if not hasattr(robots, "robot_names"):
        pytest.skip("h2r.robots is not complete yet")
    for name in robots.robot_names():
        robot = robots.load_robot(name)
        assert_fk_matches_pinocchio(robot.model, random_qs, n=100)
        for frame in (robot.ee_frame, robot.fingertip_frames[0]):
            assert_jacobian_matches(robot.model, frame, random_qs)
