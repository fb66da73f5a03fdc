"""casadi_reachgrasp: choose which grasp to take while optimising how to reach it.

The pipeline (DESIGN §1): robot → kinematic tree → whole-body controller →
attractor rollout → costs → solver → solution.
"""

from .controller import ControllerConfig, WholeBodyController
from .costs import (Collision, CostTerm, ExactTarget, FinalHandVelocity, JointLimits, JointRange,
                    PathLength, SweptCollision)
from .exceptions import (OutputPathError, ProblemError, ReachGraspError, ShapeError,
                         UnknownNameError)
from .kinematics import KinematicTree
from .problem import ReachGraph, ReachProblem
from .robot import Robot, RobotSpec, load_robot
from .rollout import AttractorConfig, Rollout
from .scene import Cylinder, Scene, Table
from .solvers import Solution, solve, solve_warm

__all__ = [
    "AttractorConfig", "Collision", "ControllerConfig", "CostTerm", "Cylinder", "ExactTarget",
    "FinalHandVelocity", "JointLimits", "JointRange", "KinematicTree", "OutputPathError", "PathLength",
    "ProblemError", "ReachGraph", "ReachGraspError", "ReachProblem", "Robot", "RobotSpec",
    "Rollout", "Scene", "ShapeError", "Solution", "SweptCollision", "Table", "UnknownNameError",
    "WholeBodyController", "load_robot", "solve", "solve_warm",
]
