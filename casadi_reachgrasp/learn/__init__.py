"""Learning task maps in Bullet: the robot's own hand as the grasp evaluator, the executors
(local processes or Ray), the explorers (RRT, frontier, grid) and the replay of a grasp.
"""

from .evaluator import EvaluatorConfig, GraspEvaluator, Perturbations
from .executors import Evaluations, RayEvaluations, evaluations
from .explorers import LearnResult, Progress, learn_frontier, learn_grid, learn_rrt, score_robustness
from .hand import HandModel, load_hand
from .replay import GraspReplay, replay_final_pose, replay_grasp

__all__ = [
    "Evaluations",
    "EvaluatorConfig",
    "GraspEvaluator",
    "GraspReplay",
    "HandModel",
    "LearnResult",
    "Perturbations",
    "Progress",
    "RayEvaluations",
    "evaluations",
    "learn_frontier",
    "learn_grid",
    "learn_rrt",
    "load_hand",
    "replay_final_pose",
    "replay_grasp",
    "score_robustness",
]
