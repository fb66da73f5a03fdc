"""Solution export: a CSV trajectory and a JSON sidecar, written completely or not at all.

CSV: one row per time step, header
``t, base_x … base_yaw, <URDF joints of the active model>, hand_x, hand_y,
hand_z, hand_phi, hand_theta, hand_roll`` (no ``hand_roll`` with a 5-D hand task)
where t is in seconds, joints in rad (or m), and the hand columns are the
actual hand task values φ(q_t): the grasp-centre position [m] and the grasp
axis' polar angles and the palm roll [rad]. The sidecar ``<csv stem>.json`` holds the robot,
problem, solver, convergence, final cost terms, attractors and timings.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .exceptions import OutputPathError

def hand_columns(task_dim: int) -> list[str]:
    return ["hand_x", "hand_y", "hand_z", "hand_phi", "hand_theta", "hand_roll"][:task_dim]


def check_writable(path: str | os.PathLike) -> Path:
    """Raise OutputPathError now, before any work, if ``path`` cannot be written."""
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{path} is a directory; give a file name such as {path / 'out.csv'}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputPathError(f"cannot write {path}: folder {parent} does not exist; create it first")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise OutputPathError(f"cannot write {path}: permission denied; choose another path")
    return path


def atomic_write(path: str | os.PathLike, data: str | bytes) -> None:
    """Write to a temporary file in the same folder, then rename over ``path``."""
    path = check_writable(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def sidecar_path(csv_path: str | os.PathLike) -> Path:
    return Path(csv_path).with_suffix(".json")


def trajectory_table(joint_names: list[str], dt: float, Q: np.ndarray, hand: np.ndarray) -> str:
    """The CSV text of a trajectory."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["t", *joint_names, *hand_columns(hand.shape[0])])
    for k in range(Q.shape[1]):
        writer.writerow([f"{k * dt:.6f}", *(f"{v:.12g}" for v in Q[:, k]),
                         *(f"{v:.12g}" for v in hand[:, k])])
    return buf.getvalue()


def write_solution(path: str | os.PathLike, solution, graph, problem_name: str) -> tuple[Path, Path]:
    """Write the CSV trajectory and its JSON sidecar; return both paths."""
    problem = graph.problem
    robot = problem.robot
    csv_text = trajectory_table(robot.names, problem.dt, solution.Q, solution.hand)
    meta = {
        "robot": robot.name,
        "problem": problem_name,
        "solver": solution.solver,
        "converged": solution.converged,
        "reason": solution.reason,
        "iterations": solution.iterations,
        "cost": solution.cost,
        "terms": solution.terms,
        "weights": dict(zip(graph.term_names, graph.weights.tolist())),
        "attractors": np.asarray(solution.attractors).tolist(),
        "attractor_rows": hand_columns(np.asarray(solution.attractors).shape[0]),
        "timings": solution.timings,
        "dt_s": problem.dt,
        "hand_frame": robot.hand_frame,
        "min_ssv_distance_m": solution.min_distance_m,
        "solver_stats": solution.solver_stats,
        "grasp": solution.grasp,
        "scene": problem.arrangement,
        "hand_side": robot.active_hand,
        "hand_history": solution.hand_history,
    }
    atomic_write(path, csv_text)
    side = sidecar_path(path)
    atomic_write(side, json.dumps(meta, indent=2) + "\n")
    return Path(path), side


def read_trajectory(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """Header and data (rows = time steps) of an exported CSV."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path} is empty")
    return rows[0], np.array(rows[1:], dtype=float)
