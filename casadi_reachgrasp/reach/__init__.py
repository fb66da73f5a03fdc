"""The reaching motion as one CasADi graph: the whole-body controller, the attractor rollout
and its adjoint, the cost terms, the task-map cost, the problem and its graph.
"""

from .adjoint import RolloutAdjoint, cost_and_seeds, first_param
from .codegen import (
    NumericFunction,
    code_fingerprint,
    compile_function,
    compile_functions,
    compiled_by_structure,
    compiler,
    default_flags,
    library_path,
)
from .controller import ControllerConfig, WholeBodyController
from .costs import (
    BuildContext,
    Collision,
    CostStack,
    CostTerm,
    ExactTarget,
    FinalHandVelocity,
    JointLimits,
    JointRange,
    PathLength,
    StanceStep,
    SweptCollision,
    default_collision_pairs,
    parameter_value,
    parameter_values,
    require_positive,
)
from .graph import NLP, Evaluation, ReachGraph, TermValues
from .map_cost import MapSurface, MapTarget, NearestGrasp, PlacedMap
from .map_placement import MapPlacement
from .mapaccum import nested_mapaccum
from .motion_model import (
    CollisionLayout,
    MotionModel,
    cached_model,
    clear_models,
    collision_layout,
    described,
    keep_model,
    model_key,
    structure_key,
)
from .problem import ReachProblem, add_map_target, add_motion_costs, add_stance, with_overrides
from .rollout import AttractorConfig, Rollout, stage_pullback, tape_nodes
from .seeding import Seeding, farthest_points
from .start_guard import check_start_posture
from .task_points import TaskPoints

__all__ = [
    "AttractorConfig",
    "BuildContext",
    "Collision",
    "CollisionLayout",
    "ControllerConfig",
    "CostStack",
    "CostTerm",
    "Evaluation",
    "ExactTarget",
    "FinalHandVelocity",
    "JointLimits",
    "JointRange",
    "MapPlacement",
    "MapSurface",
    "MapTarget",
    "MotionModel",
    "NLP",
    "NearestGrasp",
    "NumericFunction",
    "PathLength",
    "PlacedMap",
    "ReachGraph",
    "ReachProblem",
    "Rollout",
    "RolloutAdjoint",
    "Seeding",
    "StanceStep",
    "SweptCollision",
    "TaskPoints",
    "TermValues",
    "WholeBodyController",
    "add_map_target",
    "add_motion_costs",
    "add_stance",
    "cached_model",
    "check_start_posture",
    "clear_models",
    "code_fingerprint",
    "collision_layout",
    "compile_function",
    "compile_functions",
    "compiled_by_structure",
    "compiler",
    "cost_and_seeds",
    "default_collision_pairs",
    "default_flags",
    "described",
    "farthest_points",
    "first_param",
    "keep_model",
    "library_path",
    "model_key",
    "nested_mapaccum",
    "parameter_value",
    "parameter_values",
    "require_positive",
    "stage_pullback",
    "structure_key",
    "tape_nodes",
    "with_overrides",
]
