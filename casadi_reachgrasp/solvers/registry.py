"""The solvers by name: the one place where a solver's name and options are checked.
"""
from __future__ import annotations

from collections.abc import Callable

from ..exceptions import UnknownNameError
from ..reach.graph import ReachGraph
from .continuum import Replay, solve_on_continuum
from .ipopt import solve_ipopt
from .rprop import solve_rprop
from .solution import Solution

SOLVERS: dict[str, Callable[..., Solution]] = {"rprop": solve_rprop, "ipopt": solve_ipopt}


def solve(graph: ReachGraph, solver: str = "rprop", *, replay: Replay | None = None, **options) -> Solution:
    """Minimise the graph's cost with the named solver (``rprop`` or ``ipopt``); with a
    continuous map, on the continuum first (:func:`solve_on_continuum`, which judges the
    continuum's end with ``replay``)."""
    if solver not in SOLVERS:
        raise UnknownNameError("solver", solver, SOLVERS)
    if graph.placed_map is not None and graph.placed_map.surface is not None:
        return solve_on_continuum(graph, SOLVERS[solver], replay, **options)
    return SOLVERS[solver](graph, **options)
