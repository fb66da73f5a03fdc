"""Warm starts: replan from a previous solution after the goal moved.
"""
from __future__ import annotations

import numpy as np

from ..exceptions import is_number
from ..reach.graph import ReachGraph
from .options import STEP_TOL
from .registry import solver_options
from .rprop import solve_rprop
from .solution import IterationCallback, Solution

# RPROP from a warm start: small first steps (the shifted attractors are close) and a
# short stall window, so that a replan near the previous optimum ends in 3 evaluations.
WARM_START_OPTIONS = {"initial_step": 1e-3, "window": 2}


# From an RPROP solution: its own last steps Δ, whose first step lands well enough that
# a window of one iteration suffices. A gradient and a rollout, where uniform first
# steps took two gradients and a rollout: on 20 replans after a 5 cm move the costs
# came out within 0.1 % of those (lower on the stick's exact target: 0.431–0.439
# against 0.437–0.444).
WARM_START_CARRIED = {"window": 1}


def solve_warm(graph: ReachGraph, previous: Solution, previous_graph: ReachGraph, *,
               callback: IterationCallback | None = None, **options) -> Solution:
    """Replan after the goal moved: RPROP from ``previous``'s attractors, shifted with
    the goal (:meth:`ReachGraph.shifted_attractors`), starting with ``previous``'s last
    RPROP steps (:data:`WARM_START_CARRIED`; from an IPOPT solution with
    :data:`WARM_START_OPTIONS`) unless ``options`` say otherwise. The verdict is
    checked as for any solve."""
    x0 = graph.shifted_attractors(previous.x, previous_graph)
    steps = previous.step_sizes
    if steps is not None and np.shape(steps) == x0.shape:
        # Floored at the step tolerance: a solve that stopped on it would otherwise
        # hand on steps that stop the replan before it moves.
        floor = options["step_tol"] if is_number(options.get("step_tol")) else STEP_TOL
        defaults = {**WARM_START_CARRIED, "initial_step": np.maximum(np.array(steps, dtype=float), floor)}
    else:
        defaults = WARM_START_OPTIONS
    return solve_rprop(graph, solver_options("rprop", **{**defaults, **options}), callback=callback, x0=x0)
