"""The flat module path of earlier versions, kept so that problem files written for it still
load: ``from casadi_reachgrasp.problem import add_motion_costs, with_overrides``. New code
imports from :mod:`casadi_reachgrasp.reach` (and declares ``Parameters``, docs/problems.md)."""

from .reach.graph import ReachGraph
from .reach.parameters import add_map_target, add_motion_costs, add_stance, with_overrides
from .reach.problem import ReachProblem

__all__ = ["ReachGraph", "ReachProblem", "add_map_target", "add_motion_costs", "add_stance", "with_overrides"]
