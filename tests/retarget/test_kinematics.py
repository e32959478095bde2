"""CasADi forward kinematics vs Pinocchio, vs finite differences, and mimic couplings."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from retarget_checks import assert_fk_matches_pinocchio, assert_jacobian_matches

from retarget.errors import RetargetError
from retarget.kinematics import CasadiKinematics


@pytest.mark.parametrize("name", ["panda", "allegro", "mimic_finger"])
def test_fk_equals_pinocchio_on_every_frame(name, urdf_model, random_qs):
    assert_fk_matches_pinocchio(urdf_model(name), random_qs)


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
