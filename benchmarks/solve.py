"""Solve benchmark: the reference problems under RPROP and IPOPT.

    python benchmarks/solve.py [--repeats N] [--no-compile] [--all-placements]
                               [--case I ...] [--avoidance-gain BETA]

For cylinder_table with its exact target, cylinder_table with its task map
and the basket with its handle map (placement 1; `--all-placements` for 0-2),
prints: the graph build time (first run: build + C compile into an empty
cache; cached: build + loading the compiled library), per solver the median
solve time over N runs, iterations, convergence and the final cost terms, and
for map problems the time of one nearest-grasp Callback call, the time of one
cost-and-gradient evaluation and the chosen grasp. The map problems' build
includes scoring straight reaches to every map grasp (the initial guess).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import numpy as np

from casadi_reachgrasp import solve
from casadi_reachgrasp.problem_files import load_problem_module
from casadi_reachgrasp.controller import ControllerConfig

CASES = [("cylinder_table", {}), ("cylinder_table", {"goal": "map"}), ("basket", {"placement": 1})]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-compile", action="store_true", help="run on CasADi's virtual machine")
    parser.add_argument("--all-placements", action="store_true", help="basket placements 0, 1 and 2")
    parser.add_argument("--case", type=int, action="append", metavar="I",
                        help="run only these cases (0: cylinder exact, 1: cylinder map, 2: basket)")
    parser.add_argument("--avoidance-gain", type=float, metavar="BETA",
                        help="the controller's null-space collision-avoidance gain (default 1000)")
    args = parser.parse_args()
    compile_ = not args.no_compile
    cases = CASES + ([("basket", {"placement": p}) for p in (0, 2)] if args.all_placements else [])
    if args.case:
        cases = [cases[i] for i in args.case]

    def build(make_problem, overrides):
        problem = make_problem(**overrides)
        if args.avoidance_gain is not None:
            problem.controller_config = ControllerConfig(avoidance_gain=args.avoidance_gain)
        return problem.build(compile=compile_)

    with tempfile.TemporaryDirectory() as cache:
        os.environ["REACHGRASP_CACHE"] = cache  # an empty cache: the first build compiles
        for name, overrides in cases:
            make_problem = load_problem_module(name).make_problem
            t = time.perf_counter()
            first = build(make_problem, overrides)
            first_s = time.perf_counter() - t
            t = time.perf_counter()
            graph = build(make_problem, overrides)
            cached_s = time.perf_counter() - t
            mode = "compiled C" if graph.compiled else "CasADi VM"
            print(f"{name} {overrides or ''} ({mode})")
            print(f"  build: first run {first_s:.1f} s (of which C compile {first.compile_s:.1f} s), "
                  f"cached {cached_s:.2f} s")
            if graph.placed_map is not None:
                rng = np.random.default_rng(0)
                es = graph.placed_map.points[rng.integers(len(graph.placed_map.points), size=2000)]
                es = es + rng.normal(0, 0.02, es.shape)
                t = time.perf_counter()
                for e in es:
                    graph.nearest(e)
                print(f"  nearest-grasp Callback: {1e6 * (time.perf_counter() - t) / len(es):.1f} µs "
                      f"per call ({len(graph.placed_map.points)} map grasps)")
            t = time.perf_counter()
            for _ in range(20):
                graph.cost_grad(graph.x0)
            print(f"  one cost-and-gradient evaluation (rollout, map lookup if any, adjoint sweep): "
                  f"{1e3 * (time.perf_counter() - t) / 20:.2f} ms")
            for solver in ("rprop", "ipopt"):
                times, solution = [], None
                for _ in range(args.repeats):
                    solution = solve(graph, solver)
                    times.append(solution.timings["solve_s"])
                terms = ", ".join(f"{k}={v:.4g}" for k, v in solution.terms.items())
                print(f"  {solver:6s} median solve {statistics.median(times):.3f} s over {args.repeats} "
                      f"runs, {solution.iterations} iterations, converged={solution.converged}")
                print(f"         final cost {solution.cost:.5g}: {terms}")
                if solution.grasp:
                    g = solution.grasp
                    print(f"         grasp {g['map_index']} at {np.round(g['map_grasp_position_in_object'], 3).tolist()} "
                          f"(object frame), {1000 * g['map_distance_m']:.1f} mm from the hand")


if __name__ == "__main__":
    main()
