"""The package's front: the solvers wired to the Bullet evaluator, as a user calls them.

The optimiser's stages never import the evaluator; here, above both, the continuum
strategy gets the Bullet replay of its end (:func:`learn.replay.replay_final_pose`).
"""
from __future__ import annotations

from ..learn.replay import replay_final_pose
from ..reach.graph import ReachGraph
from ..solvers import registry
from ..solvers.solution import Solution


def solve(graph: ReachGraph, solver: str = "rprop", settings=None, **options) -> Solution:
    """Minimise the graph's cost with the named solver (``rprop`` or ``ipopt``).

    With a continuous task map the motion is found on the continuum first, then snapped
    to a learned grasp; a continuum end that the snap cannot reach is replayed in the
    Bullet evaluator (``replay=None`` turns that off). ``settings`` are the solver's
    options (:class:`~casadi_reachgrasp.solvers.options.RpropOptions`,
    :class:`~casadi_reachgrasp.solvers.options.IpoptOptions`); keyword ``options`` override
    them, and take ``callback`` (an observer of the iterations) and ``x0`` (the start)."""
    options.setdefault("replay", replay_final_pose)
    return registry.solve(graph, solver, settings, **options)
