"""The flat module path of earlier versions, kept for problem files that define a robot with
it; new code imports from :mod:`casadi_reachgrasp` or :mod:`casadi_reachgrasp.model`."""

from .model.robot import Robot, load_robot
from .model.specs import EVALUATED_ROBOTS, ROBOT_SPECS, RobotSpec

__all__ = ["EVALUATED_ROBOTS", "ROBOT_SPECS", "Robot", "RobotSpec", "load_robot"]
