"""Robots: named arm + hand/gripper models (Pinocchio with mimic joints, MuJoCo), and user YAML robots.

The palm convention of ``Robot.ee_frame`` is written in ``h2r.robots.spec``.
"""

from h2r.robots.registry import DEFAULT_ROBOT, load_robot, robot_names
from h2r.robots.spec import Mimic, Robot, VisualGeometry

__all__ = ["DEFAULT_ROBOT", "Mimic", "Robot", "VisualGeometry", "load_robot", "robot_names"]
