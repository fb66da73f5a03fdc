"""Learning task maps in Bullet: the robot's own hand as the grasp evaluator, the executors
(local processes or Ray), the explorers (RRT, frontier, grid) and the replay of a grasp.
"""

from .evaluator import EvaluatorConfig, GraspEvaluator, Perturbations, import_pybullet
from .executors import Evaluations, RayEvaluations, available_cpus, evaluations, worker_count
from .explorers import (
    LearnResult,
    Progress,
    coverage,
    grid_points,
    learn_frontier,
    learn_grid,
    learn_rrt,
    likely_to_fail,
    meta_json,
    score_robustness,
)
from .hand import HandModel, extract_hand_urdf, hand_with_simplified_hulls, load_hand, simplified_hull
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
    "available_cpus",
    "coverage",
    "evaluations",
    "extract_hand_urdf",
    "grid_points",
    "hand_with_simplified_hulls",
    "import_pybullet",
    "learn_frontier",
    "learn_grid",
    "learn_rrt",
    "likely_to_fail",
    "load_hand",
    "meta_json",
    "replay_final_pose",
    "replay_grasp",
    "score_robustness",
    "simplified_hull",
    "worker_count",
]
