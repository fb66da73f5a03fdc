"""The solvers of min C(x*): RPROP and IPOPT over the graph's NLP view, the verdict, the
continuum strategy, warm starts and tracking a moving object.
"""

from .continuum import solve_on_continuum
from .interrupts import casadi_interrupt_warning_dropped, interrupts_noted
from .ipopt import solve_ipopt
from .iterates import EvaluationCache, finish_solution, stall_reason, stalled, start_point
from .observers import IterationPrinter
from .options import IpoptOptions, RpropOptions
from .registry import SolverEntry, option_names, solve, solver_options
from .rprop import RpropRun, RpropState, rprop, solve_rprop
from .solution import Solution, grasp_report
from .tracking import Tick, Tracker, moved_attractors, moved_problem
from .verdict import acceptance, goal_failures, penalty_note, safety_failures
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
    "acceptance",
    "casadi_interrupt_warning_dropped",
    "finish_solution",
    "goal_failures",
    "grasp_report",
    "interrupts_noted",
    "moved_attractors",
    "moved_problem",
    "option_names",
    "penalty_note",
    "rprop",
    "safety_failures",
    "solve",
    "solve_ipopt",
    "solve_on_continuum",
    "solve_rprop",
    "solve_warm",
    "solver_options",
    "stall_reason",
    "stalled",
    "start_point",
]
