"""Grasp replay: pure contact physics decides where the objects end up."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import LIFT_M, simulated_clip

from h2r.pipeline import ConvertConfig, retarget_stage
from h2r.robots import load_robot
from h2r.sim.grasp_replay import NO_MOVED_OBJECTS, SUCCESS_RADIUS_M, replay_grasp
from h2r.sim.ground_truth import base_in_world


@pytest.fixture(scope="module")
def lifted():
    clip, truth = simulated_clip(5, moving=True)
    trajectory, _ = retarget_stage(clip, ConvertConfig())
    return clip, truth, trajectory


def _with_base(clip, trajectory, T_world_base):
    return dataclasses.replace(trajectory, T_cam_base=np.linalg.inv(clip.T_world_cam[0]) @ T_world_base)


def _far_away(clip, trajectory):
    """The same motion with the base 2 m from the table, out of the objects' reach."""
    T_world_base = base_in_world(clip, trajectory)
    T_world_base[:3, 3] = (-2.0, 0.0, 0.0)
    return _with_base(clip, trajectory, T_world_base)


def _wiggled(truth):
    """Object 0 shifted 2 cm mid-clip and back: moved, with its last pose where it started."""
    poses = np.repeat(truth.T_world_object[:1], truth.num_frames, axis=0)
    poses[1:-1, 0, 0, 3] += 0.02
    return dataclasses.replace(truth, T_world_object=poses)


def test_an_object_lifted_in_the_clip_but_never_touched_stays_on_the_table(lifted):
    clip, truth, trajectory = lifted
    result = replay_grasp(clip, truth, _far_away(clip, trajectory))
    assert result.moved == ("object0",) and result.success is False
    assert result.final_err_m[0] == pytest.approx(LIFT_M, abs=0.005)


def test_an_untouched_object_whose_clip_ends_where_it_started_succeeds(lifted):
    clip, truth, trajectory = lifted
    result = replay_grasp(clip, _wiggled(truth), _far_away(clip, trajectory))
    assert result.success is True and result.final_err_m[0] < 0.005


def test_a_palm_driven_through_an_object_knocks_it_away(lifted):
    """Contacts are real: the robot placed so that its palm passes through object 0 mid-clip displaces it."""
    clip, truth, trajectory = lifted
    robot = load_robot(trajectory.robot)
    T_world_base = base_in_world(clip, trajectory)
    palm_base = robot.frame_pose(trajectory.q[len(trajectory.q) // 2], robot.ee_frame)[:3, 3]
    T_world_base[:3, 3] = truth.T_world_object[0, 0, :3, 3] - T_world_base[:3, :3] @ palm_base
    result = replay_grasp(clip, _wiggled(truth), _with_base(clip, trajectory, T_world_base))
    assert result.success is False and result.final_err_m[0] > SUCCESS_RADIUS_M


def test_a_clip_without_moved_objects_has_no_verdict(lifted):
    clip, truth, trajectory = lifted
    still = dataclasses.replace(truth, T_world_object=np.repeat(truth.T_world_object[:1], truth.num_frames, axis=0))
    result = replay_grasp(clip, still, trajectory)
    assert result.moved == () and result.success is None
    assert result.to_json() == {"success": None, "moved": [], "final_err_m": {}, "why": NO_MOVED_OBJECTS}
