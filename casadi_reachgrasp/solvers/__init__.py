"""The solvers of min C(x*): RPROP and IPOPT over the graph's NLP view, the verdict, the
continuum strategy, warm starts and tracking a moving object.
"""

from .continuum import solve_on_continuum
from .ipopt import solve_ipopt
from .iterates import EvaluationCache
from .observers import IterationPrinter
from .options import IpoptOptions, RpropOptions
from .registry import SolverEntry, solve, solver_options
from .rprop import RpropRun, RpropState, solve_rprop
from .solution import Solution
from .tracking import Tick, Tracker
from .warm import solve_warm

__all__ = [
    "EvaluationCache",
    "IpoptOptions",
    "IterationPrinter",
    "RpropOptions",
    "RpropRun",
    "RpropState",
    "Solution",
    "SolverEntry",
    "Tick",
    "Tracker",
    "solve",
    "solve_ipopt",
    "solve_on_continuum",
    "solve_rprop",
    "solve_warm",
    "solver_options",
]
