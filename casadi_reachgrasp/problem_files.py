"""The flat module path of earlier versions, kept for scripts written for it; new code imports
from :mod:`casadi_reachgrasp.apps.problem_files`."""

from .apps.problem_files import builtin_problems, load_problem_module, make_problem, parse_overrides

__all__ = ["builtin_problems", "load_problem_module", "make_problem", "parse_overrides"]
