"""The solvers by name: the one place where a solver's name and its options are checked.

Each entry pairs a solver's frozen options (:mod:`.options`) with the function that
runs it on a graph's NLP view. ``solve(graph, "ipopt", max_iter=50)`` and
``solve(graph, "ipopt", IpoptOptions(max_iter=50))`` are the same call.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..exceptions import ProblemError, UnknownNameError
from ..reach.graph import ReachGraph
from .continuum import Replay, solve_on_continuum
from .grasp_check import solve_verified
from .ipopt import solve_ipopt
from .options import IpoptOptions, RpropOptions
from .rprop import solve_rprop
from .solution import IterationCallback, Solution


@dataclass(frozen=True)
class SolverEntry:
    """A solver: its options' dataclass and ``run(graph, options, *, callback, x0) -> Solution``."""

    options: type
    run: Callable[..., Solution]


SOLVERS: dict[str, SolverEntry] = {"rprop": SolverEntry(RpropOptions, solve_rprop),
                                   "ipopt": SolverEntry(IpoptOptions, solve_ipopt)}


def option_names(solver: str) -> list[str]:
    """The options that ``solver`` takes."""
    return [f.name for f in dataclasses.fields(SOLVERS[solver].options)]


def solver_options(solver: str, settings=None, **overrides):
    """The named solver's options: ``settings`` (its dataclass, default its defaults) with
    ``overrides`` replaced, each checked. An unknown solver lists the valid ones; an
    option of another solver says which one takes it."""
    if solver not in SOLVERS:
        raise UnknownNameError("solver", solver, SOLVERS)
    cls = SOLVERS[solver].options
    if settings is None:
        settings = cls()
    elif not isinstance(settings, cls):
        raise ProblemError(f"the {solver} solver takes {cls.__name__}; got {type(settings).__name__}")
    for name in overrides:
        if name in option_names(solver):
            continue
        owners = [s for s in SOLVERS if s != solver and name in option_names(s)]
        if owners:
            raise ProblemError(f"--{name.replace('_', '-')} needs --solver {owners[0]} ({name} is an "
                               f"option of {owners[0]}, not of {solver})")
        raise ProblemError(f"{solver} has no option {name!r}; its options are: {option_names(solver)}")
    return dataclasses.replace(settings, **overrides)


def solve(graph: ReachGraph, solver: str = "rprop", settings=None, *,
          callback: IterationCallback | None = None, x0: np.ndarray | None = None,
          replay: Replay | None = None, **overrides) -> Solution:
    """Minimise the graph's cost with the named solver (``rprop`` or ``ipopt``): its options
    (``settings``, or keyword ``overrides`` of its defaults), an observer
    ``callback(iteration, cost, terms)`` and a start ``x0``. With a continuous map, on
    the continuum first (:func:`~.continuum.solve_on_continuum`, which judges the
    continuum's end with ``replay``). A converged grasp is replayed with ``replay`` as
    ``check`` replays it, and is converged only if it holds (:func:`~.grasp_check.solve_verified`)."""
    options = solver_options(solver, settings, **overrides)
    entry = SOLVERS[solver]

    def run(graph: ReachGraph, x0: np.ndarray | None = None) -> Solution:
        return entry.run(graph, options, callback=callback, x0=x0)

    def strategy(graph: ReachGraph, x0: np.ndarray | None = None) -> Solution:
        if graph.placed_map is not None and graph.placed_map.surface is not None:
            return solve_on_continuum(graph, run, replay, x0=x0)
        return run(graph, x0=x0)

    return solve_verified(graph, strategy, replay, x0=x0)
