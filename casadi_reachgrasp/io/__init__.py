"""Files: the exported trajectory (CSV and its JSON sidecar) and ``reachgrasp check``."""

from .check import Verdict, check_solution
from .export import read_sidecar, read_trajectory, write_solution
from .exported import read_exported

__all__ = ["Verdict", "check_solution", "read_exported", "read_sidecar", "read_trajectory", "write_solution"]
