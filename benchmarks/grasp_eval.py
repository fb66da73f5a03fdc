"""Grasp-evaluation benchmark: Bullet evaluation speed and RRT against the grid.

    python benchmarks/grasp_eval.py [--object cylinder] [--budget 600] [--grid 9 8 4 8]
                                    [--executor local ray]

Prints the evaluator's rate: evaluations per second of one fixed batch (the
grasps an RRT run tried, about half of them valid) on workers that are already
up, with 1 and 2 workers under each executor (local processes; Ray actors on
a local Ray instance), and the rate of a whole RRT run, start-up included. Then
for the RRT map and the exhaustive grid over the same grasp-parameter box:
evaluations per valid grasp, and the share of the grid's valid grasps that lie
within ε of some RRT node.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_reachgrasp.grasp_eval import EvaluatorConfig
from casadi_reachgrasp.map_learning import (coverage, evaluations, grasp_family, learn_grid,
                                          learn_rrt)
from casadi_reachgrasp.scene import arrangement


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--object", default="cylinder")
    parser.add_argument("--budget", type=int, default=600, help="RRT evaluations")
    parser.add_argument("--step", type=float, default=0.08, help="RRT step ε (normalised box)")
    parser.add_argument("--grid", type=int, nargs=4, default=(9, 8, 4, 8), metavar=("NU", "NPSI", "ND", "NBETA"))
    parser.add_argument("--speed-budget", type=int, default=200, help="evaluations for the speed test")
    parser.add_argument("--executor", nargs="+", default=["local", "ray"], choices=["local", "ray"])
    args = parser.parse_args()

    config = EvaluatorConfig()
    batch = list(learn_rrt(args.object, budget=args.speed_budget, step=args.step, workers=2,
                           quiet=True).thetas)
    for executor in args.executor:
        speed, whole = {}, {}
        for workers in (1, 2):
            with evaluations(args.object, workers, config, tasks=len(batch), side="right",
                             executor=executor) as evaluate:
                evaluate(batch[:workers])  # every worker up, its world built
                t = time.perf_counter()
                evaluate(batch)
                speed[workers] = len(batch) / (time.perf_counter() - t)
            r = learn_rrt(args.object, budget=args.speed_budget, step=args.step, workers=workers,
                          quiet=True, executor=executor)
            whole[workers] = r.evaluations / r.seconds
        print(f"{args.object}, {executor} executor, {len(batch)} grasps: {speed[1]:.1f} evaluations/s "
              f"with 1 worker, {speed[2]:.1f} with 2 (speed-up {speed[2] / speed[1]:.2f}x); a whole "
              f"RRT run of {args.speed_budget}, start-up included: {whole[1]:.1f} and {whole[2]:.1f}")

    rrt = learn_rrt(args.object, budget=args.budget, step=args.step, workers=2, quiet=True)
    grid = learn_grid(args.object, counts=tuple(args.grid), workers=2, quiet=True)
    fam = grasp_family(arrangement(args.object))
    cov = coverage(fam, grid.thetas[grid.qualities > 0], rrt.task_map.params, args.step)
    rrt_per, grid_per = rrt.evaluations / max(rrt.valid, 1), grid.evaluations / max(grid.valid, 1)
    print(f"RRT : {rrt.valid:5d} valid of {rrt.evaluations:5d} evaluations = {rrt_per:6.2f} "
          f"evaluations per valid grasp ({rrt.seconds:.0f} s)")
    print(f"grid: {grid.valid:5d} valid of {grid.evaluations:5d} evaluations = {grid_per:6.2f} "
          f"evaluations per valid grasp ({grid.seconds:.0f} s, {tuple(args.grid)} points)")
    print(f"the RRT needs {grid_per / rrt_per:.1f}x fewer evaluations per valid grasp; "
          f"{100 * cov:.0f}% of the grid's valid grasps lie within eps = {args.step} of an RRT node")
    span = np.ptp(rrt.task_map.params, axis=0) / fam.span
    print("RRT spread over the box (share of each parameter's range): "
          + ", ".join(f"{n} {100 * s:.0f}%" for n, s in zip(("u", "psi", "d", "beta"), span)))


if __name__ == "__main__":
    main()
