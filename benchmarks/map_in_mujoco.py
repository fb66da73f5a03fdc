"""A task map's grasps, learned in Bullet, replayed by the evaluator's sequence in MuJoCo.

    python benchmarks/map_in_mujoco.py [--maps maps/basket_g1_with_hands_right.npz ...]
                                       [--out benchmarks/results/map_in_mujoco.md]

Every grasp of a committed map held in Bullet when it was learned. Here each is replayed
by :class:`casadi_reachgrasp.sim.hand_grasp.MujocoGraspEvaluator` (the same hand, object,
sequence and pass rule, in MuJoCo), and the table says how many hold in both engines,
overall and by the grasp's Bullet robustness (the share of its 8 perturbed replays that
hold), and what a map kept to the grasps that hold in both would keep: its grasps, and the
spread of their positions on the object.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from casadi_reachgrasp.files import atomic_write
from casadi_reachgrasp.learn.hand import load_hand
from casadi_reachgrasp.scene.arrangements import arrangement
from casadi_reachgrasp.sim.hand_grasp import MujocoGraspEvaluator
from casadi_reachgrasp.taskmaps.task_map import load_map, maps_dir

DEFAULT_MAPS = ["basket_g1_with_hands_right.npz", "cylinder_g1_with_hands_right.npz",
                "basket_g1_with_hands_left.npz", "cylinder_g1_with_hands_left.npz"]


def spread(positions: np.ndarray) -> float:
    """The largest distance between two grasp centres [m]."""
    if len(positions) < 2:
        return 0.0
    d = np.linalg.norm(positions[:, None] - positions[None], axis=2)
    return float(d.max())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=[str(maps_dir() / m) for m in DEFAULT_MAPS])
    parser.add_argument("--out", default="benchmarks/results/map_in_mujoco.md")
    args = parser.parse_args()
    lines = ["# Task-map grasps learned in Bullet, replayed in MuJoCo", "",
             "`python benchmarks/map_in_mujoco.py`; the evaluator's sequence and pass rule in MuJoCo "
             "(`casadi_reachgrasp.sim.hand_grasp`).", "",
             "| map | grasps | hold in MuJoCo too | of those with Bullet robustness ≥ 0.75 | below 0.75 "
             "| spread of the map's grasps [cm] | spread of those that hold in both [cm] | seconds |",
             "|---|---|---|---|---|---|---|---|"]
    for path in args.maps:
        task_map = load_map(path)
        robot, side = task_map.meta["hand"].rsplit("_", 1)
        t0 = time.perf_counter()
        evaluator = MujocoGraspEvaluator(arrangement(task_map.meta["object"]), load_hand(robot, side))
        held = np.array([evaluator.holds(p, q) for p, q in zip(task_map.positions, task_map.quaternions)])
        seconds = time.perf_counter() - t0
        robust = (task_map.robustness >= 0.75) if task_map.robustness.size else np.ones(len(held), bool)
        row = (f"| {Path(path).name} | {len(held)} | {held.sum()} ({100 * held.mean():.0f} %) | "
               f"{(held & robust).sum()} of {robust.sum()} | {(held & ~robust).sum()} of {(~robust).sum()} | "
               f"{100 * spread(task_map.positions):.1f} | {100 * spread(task_map.positions[held]):.1f} | "
               f"{seconds:.0f} |")
        print(row, flush=True)
        lines.append(row)
    atomic_write(args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
