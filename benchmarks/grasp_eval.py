"""Grasp-evaluation benchmark: Bullet evaluation speed and RRT against the grid.

    python benchmarks/grasp_eval.py [--object cylinder] [--budget 600] [--grid 9 8 4 8]
                                    [--executor local ray] [--seed 0]

Prints the evaluator's rate: evaluations per second of one fixed batch (the
grasps an RRT run tried, about half of them valid) on workers that are already
up, with 1 and 2 workers under each executor (local processes; Ray actors on
a local Ray instance), and the rate of a whole RRT run, start-up included. Then
for the exhaustive grid over the grasp-parameter box, the RRT (budget 600) and
the frontier explorer (at the grid's number of evaluations): evaluations per
valid grasp, and the share of the grid's valid grasps that lie within ε of a
node (within each one's step ε). The last line gives the frontier explorer's figures (the "rrt" of the
line is RRT-style exploration).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_reachgrasp.learn.evaluator import EvaluatorConfig
from casadi_reachgrasp.learn.executors import evaluations
from casadi_reachgrasp.learn.explorers import FRONTIER_STEP, coverage, learn_frontier, learn_grid, learn_rrt
from casadi_reachgrasp.scene.arrangements import arrangement
from casadi_reachgrasp.taskmaps.families import grasp_family


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--object", default="cylinder")
    parser.add_argument("--budget", type=int, default=600, help="RRT evaluations")
    parser.add_argument("--step", type=float, default=0.08, help="RRT step ε (normalised box)")
    parser.add_argument("--frontier-step", type=float, default=FRONTIER_STEP, help="the frontier explorer's ε")
    parser.add_argument("--grid", type=int, nargs=4, default=(9, 8, 4, 8), metavar=("NU", "NPSI", "ND", "NBETA"))
    parser.add_argument("--speed-budget", type=int, default=200, help="evaluations for the speed test")
    parser.add_argument("--seed", type=int, default=0, help="the RRT's and the frontier explorer's seed")
    parser.add_argument("--executor", nargs="+", default=["local", "ray"], choices=["local", "ray"])
    parser.add_argument("--hull-tolerance", type=float, default=0.00025, metavar="M",
                        help="also time the batch with the hand's hulls thinned to M [m]")
    args = parser.parse_args()

    config = EvaluatorConfig()
    thin = EvaluatorConfig(hull_tolerance_m=args.hull_tolerance)
    batch = list(learn_rrt(args.object, budget=args.speed_budget, step=args.step, workers=2,
                           quiet=True).thetas)
    # One worker, the URDF's meshes and the thinned hulls taking turns on the same batch.
    rates, outcomes = {config: [], thin: []}, {}
    for _ in range(2):
        for c in rates:
            with evaluations(args.object, 1, c, tasks=len(batch), side="right") as evaluate:
                evaluate(batch[:1])
                t = time.perf_counter()
                outcomes[c] = np.array(evaluate(batch)) > 0
                rates[c].append(len(batch) / (time.perf_counter() - t))
    print(f"{args.object}, {len(batch)} grasps, 1 local worker, two turns each: the URDF's meshes "
          f"{max(rates[config]):.1f} evaluations/s, the hulls thinned to {1000 * args.hull_tolerance:g} "
          f"mm {max(rates[thin]):.1f} ({max(rates[thin]) / max(rates[config]):.2f}x); "
          f"{int((outcomes[config] != outcomes[thin]).sum())} outcomes differ, valid "
          f"{int(outcomes[config].sum())} and {int(outcomes[thin].sum())}")

    def rates(executor: str) -> None:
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
              f"RRT run of {args.speed_budget}, start-up included: {whole[1]:.1f} and {whole[2]:.1f}",
              flush=True)

    for executor in args.executor:
        rates(executor)

    rrt = learn_rrt(args.object, budget=args.budget, step=args.step, workers=2, quiet=True, seed=args.seed)
    grid = learn_grid(args.object, counts=tuple(args.grid), workers=2, quiet=True)
    frontier = learn_frontier(args.object, budget=grid.evaluations, step=args.frontier_step,
                              workers=2, quiet=True, seed=args.seed)  # at the grid's evaluations, no more
    fam = grasp_family(arrangement(args.object))
    grid_valid = grid.thetas[grid.qualities > 0]
    grid_per = grid.evaluations / max(grid.valid, 1)
    print(f"grid    : {grid.valid:5d} valid of {grid.evaluations:5d} evaluations = {grid_per:6.2f} "
          f"evaluations per valid grasp ({grid.seconds:.0f} s, {tuple(args.grid)} points)")
    for name, run, eps in (("RRT", rrt, args.step), ("frontier", frontier, args.frontier_step)):
        per = run.evaluations / max(run.valid, 1)
        cov = coverage(fam, grid_valid, run.task_map.params, eps)
        span = np.ptp(run.task_map.params, axis=0) / fam.span
        print(f"{name:8s}: {run.valid:5d} valid of {run.evaluations:5d} evaluations = {per:6.2f} "
              f"evaluations per valid grasp ({run.seconds:.0f} s): {grid_per / per:.2f}x fewer than "
              f"the grid; {100 * cov:.1f}% ({round(cov * len(grid_valid))} of {len(grid_valid)}) of "
              f"the grid's valid grasps within its step {eps} of a node; spread over the box: " + ", ".join(
                  f"{n} {100 * v:.0f}%" for n, v in zip(("u", "psi", "d", "beta"), span)))
    per = frontier.evaluations / max(frontier.valid, 1)
    cov = coverage(fam, grid_valid, frontier.task_map.params, args.frontier_step)
    # Two decimals and one: the aims are 5 and 80 %, and the explorer's seeds give 5.3-5.4x
    # and 81-93 %, so a rounded figure could read as met when it is not.
    print(f"grid/rrt evaluations per valid grasp: {grid_per / per:.2f}; coverage of the grid's "
          f"valid region: {100 * cov:.1f} %")


if __name__ == "__main__":
    main()
