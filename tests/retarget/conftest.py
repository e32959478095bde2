"""Models shared by the retargeting tests: example-robot-data URDFs and a tiny mimic finger."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from retarget_checks import random_configurations

from retarget.spec import RetargetSpec

HERE = Path(__file__).parent


def robots_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data package (data only, no Python module)."""
    prefix = Path(pin.__file__).resolve()
    for parent in prefix.parents:
        candidate = parent / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if candidate.is_dir():
            return candidate
    pytest.skip("example-robot-data is not installed")


def load_urdf_model(name: str) -> pin.Model:
    paths = {
        "panda": robots_dir() / "panda_description/urdf/panda.urdf",
        "allegro": robots_dir() / "allegro_hand_description/urdf/allegro_right_hand.urdf",
        "mimic_finger": HERE / "mimic_finger.urdf",
    }
    return pin.buildModelFromUrdf(os.fspath(paths[name]), mimic=True)


@pytest.fixture
def urdf_model():
    """``name -> pinocchio.Model`` for "panda", "allegro" (right) or "mimic_finger"."""
    return load_urdf_model


@pytest.fixture
def random_qs():
    """``(model, n, seed) -> (n, nq)`` random configurations within limits."""
    return random_configurations


def panda_allegro() -> tuple[pin.Model, RetargetSpec]:
    """A Panda arm (fingers locked) with a right Allegro hand on its flange, and its retargeting spec."""
    panda = load_urdf_model("panda")
    fingers = [panda.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2") if panda.existJointName(n)]
    arm = pin.buildReducedModel(panda, fingers, pin.neutral(panda))
    hand = load_urdf_model("allegro")
    mount = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, -np.pi / 4), np.array([0.0, 0.0, 0.02]))
    model = pin.appendModel(arm, hand, arm.getFrameId("panda_link8"), mount)
    names = tuple(model.names[1:])
    arm_joints, hand_joints = names[:7], names[7:]
    spec = RetargetSpec(
        ee_frame="palm_link", joint_names=names, arm_joints=arm_joints, hand_joints=hand_joints,
        q_lower=model.lowerPositionLimit, q_upper=model.upperPositionLimit, v_max=model.velocityLimit,
        fingertip_frames=("link_15.0_tip", "link_3.0_tip", "link_7.0_tip", "link_11.0_tip"),
        fingertip_keypoints=(4, 8, 12, 16),
        intermediate_frames=("link_14.0", "link_2.0", "link_6.0", "link_10.0"),
        intermediate_keypoints=(3, 6, 10, 14), hand_scale=1.6, side="right")
    return model, spec


@pytest.fixture(scope="session")
def panda_allegro_model():
    """``(model, spec)`` of a Panda with an Allegro hand, assembled from the example-robot-data URDFs."""
    return panda_allegro()


@pytest.fixture
def smooth_qs():
    """``(spec, T, fps, seed) -> (T, nq)`` smooth joint trajectories within position and velocity limits."""
    from retarget.synthetic import smooth_joint_motion

    return smooth_joint_motion
