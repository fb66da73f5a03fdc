"""Files: the exported trajectory (CSV and its JSON sidecar) and ``reachgrasp check``."""

from .check import Verdict, check_collisions, check_grasp, check_robot, check_solution
from .export import (
    check_distinct,
    hand_columns,
    read_sidecar,
    read_trajectory,
    sidecar_path,
    stance_line,
    trajectory_table,
    write_solution,
)
from .exported import read_exported

__all__ = [
    "Verdict",
    "check_collisions",
    "check_distinct",
    "check_grasp",
    "check_robot",
    "check_solution",
    "hand_columns",
    "read_exported",
    "read_sidecar",
    "read_trajectory",
    "sidecar_path",
    "stance_line",
    "trajectory_table",
    "write_solution",
]
