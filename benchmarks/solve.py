"""Solve benchmark: the reference problems under RPROP and IPOPT.

    python benchmarks/solve.py [--repeats N] [--no-compile] [--all-placements]
                               [--case I ...] [--avoidance-gain BETA] [--no-process]

For cylinder_table with its exact target, cylinder_table with its task map
and the basket with its handle map (placement 1; `--all-placements` for 0-2),
prints: the graph build time (first run: build + C compile into an empty
cache; cached on disk: build + loading the compiled libraries, as a new process
does; a placement never seen before in the same process, which binds its
numbers to the model already built, and how many libraries it compiled), the time of one forward
evaluation and of one cost-and-gradient evaluation (and their ratio), per
solver the median solve time over N runs, iterations (and the rollouts and gradients
they took), convergence and the
final cost terms (and IPOPT's time over RPROP's), the warm start after the object moved 5 cm
(`solve_warm`: the previous solution's attractors shifted with the goal,
against the same attractors unshifted and a cold start), for map problems the time of
one nearest-grasp Callback call and the chosen grasp, and the median wall time
of `reachgrasp solve` as a whole process with the cache warm, for the problem
and for a placement never seen before. The map problems' build includes
scoring straight reaches to 40 spread map grasps and to the neighbours of the best
three (the initial guess).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from casadi_reachgrasp import solve, solve_warm
from casadi_reachgrasp.apps.problem_files import load_problem_module
from casadi_reachgrasp.reach.controller import ControllerConfig
from casadi_reachgrasp.reach.motion_model import clear_models
from casadi_reachgrasp.solvers.warm import WARM_START_CARRIED

CASES = [("cylinder_table", {}), ("cylinder_table", {"goal": "map"}), ("basket", {"placement": 1})]
# Placements of each problem that none of the others uses: one built in this process,
# one solved by a new process.
NEW_PLACEMENT = {"cylinder_table": {"stick_x": 0.41, "stick_y": -0.07, "stick_yaw": 0.3},
                 "basket": {"yaw": 1.75}}
FRESH_PLACEMENT = {"cylinder_table": {"stick_x": 0.40, "stick_y": 0.05, "stick_yaw": -0.2},
                   "basket": {"yaw": 1.42}}
# The object moved 5 cm, for the warm start from the previous solution's attractors.
WARM_MOVE = {"cylinder_table": {"stick_x": 0.38 + 0.05}, "basket": {"basket_x": 0.42 + 0.05}}
CLI = "import sys; from casadi_reachgrasp.apps.cli import main; sys.exit(main(sys.argv[1:]))"


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def graph_guess_s(graph) -> float:
    """Seconds of the initial guess (scoring straight reaches) in a graph's build."""
    t = time.perf_counter()
    graph.initial_guess()
    return time.perf_counter() - t


def process_seconds(name: str, overrides: dict, compile_: bool, repeats: int) -> float:
    """Median wall time of `reachgrasp solve NAME --set ...` as a new process."""
    sets = [a for k, v in overrides.items() for a in ("--set", f"{k}={v}")]
    cmd = [sys.executable, "-c", CLI, "solve", name, "--quiet", *sets,
           "--compile" if compile_ else "--no-compile"]
    return median_time(lambda: subprocess.run(cmd, stdout=subprocess.DEVNULL, check=False), repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-compile", action="store_true", help="run on CasADi's virtual machine")
    parser.add_argument("--all-placements", action="store_true", help="basket placements 0, 1 and 2")
    parser.add_argument("--case", type=int, action="append", metavar="I",
                        help="run only these cases (0: cylinder exact, 1: cylinder map, 2: basket)")
    parser.add_argument("--avoidance-gain", type=float, metavar="BETA",
                        help="the controller's null-space collision-avoidance gain (default 1000)")
    parser.add_argument("--no-process", action="store_true",
                        help="skip timing `reachgrasp solve` as a whole process")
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
            clear_models()  # as a new process would: the libraries from the disk cache
            t = time.perf_counter()
            graph = build(make_problem, overrides)
            cached_s = time.perf_counter() - t
            mode = "compiled C" if graph.compiled else "CasADi VM"
            print(f"{name} {overrides or ''} ({mode})")
            print(f"  build: first run {first_s:.1f} s (of which C compile {first.compile_s:.1f} s), "
                  f"cached on disk {cached_s:.2f} s")
            before = set(Path(cache).glob("*.so"))
            moved = {**overrides, **NEW_PLACEMENT[name]}
            t = time.perf_counter()
            rebound = build(make_problem, moved)
            print(f"  build of a placement never seen before {NEW_PLACEMENT[name]}, in the same "
                  f"process: {time.perf_counter() - t:.3f} s (model reused: "
                  f"{rebound.model is graph.model}; initial guess {graph_guess_s(rebound):.3f} s of it), "
                  f"{len(set(Path(cache).glob('*.so')) - before)} libraries compiled")
            forward_s = median_time(lambda: graph.cost(graph.x0), 20)
            gradient_s = median_time(lambda: graph.cost_grad(graph.x0), 20)
            print(f"  forward (rollout and cost) {1e3 * forward_s:.2f} ms; with the gradient "
                  f"{1e3 * gradient_s:.2f} ms: {gradient_s / forward_s:.1f}× the forward")
            if graph.placed_map is not None:
                rng = np.random.default_rng(0)
                es = graph.placed_map.points[rng.integers(len(graph.placed_map.points), size=2000)]
                es = es + rng.normal(0, 0.02, es.shape)
                t = time.perf_counter()
                for e in es:
                    graph.nearest(e)
                print(f"  nearest-grasp Callback: {1e6 * (time.perf_counter() - t) / len(es):.1f} µs "
                      f"per call ({len(graph.placed_map.points)} map grasps)")
            medians = {}
            for solver in ("rprop", "ipopt"):
                times, solution = [], None
                for _ in range(args.repeats):
                    solution = solve(graph, solver)
                    times.append(solution.timings["solve_s"])
                terms = ", ".join(f"{k}={v:.4g}" for k, v in solution.terms.items())
                medians[solver] = statistics.median(times)
                stats = solution.solver_stats
                print(f"  {solver:6s} median solve {medians[solver]:.3f} s over {args.repeats} "
                      f"runs, {solution.iterations} iterations ({stats['rollouts']} rollouts, "
                      f"{stats['gradients']} gradients), converged={solution.converged}")
                print(f"         final cost {solution.cost:.5g}: {terms}")
                if solution.grasp:
                    g = solution.grasp
                    print(f"         grasp {g['map_index']} at {np.round(g['map_grasp_position_in_object'], 3).tolist()} "
                          f"(object frame), {1000 * g['map_distance_m']:.1f} mm from the hand")
            print(f"  IPOPT / RPROP solve time: {medians['ipopt'] / medians['rprop']:.1f}×")
            previous = solve(graph, "rprop")
            moved_graph = build(make_problem, {**overrides, **WARM_MOVE[name]})
            unshifted = solve(moved_graph, "rprop", x0=previous.attractors)
            runs = [solve_warm(moved_graph, previous, graph) for _ in range(args.repeats)]
            cold = solve(moved_graph, "rprop")
            print(f"  warm start after the object moved 5 cm {WARM_MOVE[name]}: solve_warm (the previous "
                  f"attractors shifted with the goal, its last RPROP steps, {WARM_START_CARRIED}) median "
                  f"{statistics.median(r.timings['solve_s'] for r in runs):.3f} s, {runs[0].iterations} "
                  f"iterations, cost {runs[0].cost:.5g}, converged={runs[0].converged}; RPROP from the "
                  f"unshifted attractors {unshifted.timings['solve_s']:.3f} s, {unshifted.iterations} "
                  f"iterations, cost {unshifted.cost:.5g}; from the problem's own start "
                  f"{cold.timings['solve_s']:.3f} s, {cold.iterations} iterations, cost {cold.cost:.5g}")
            if not args.no_process:
                whole = process_seconds(name, overrides, compile_, args.repeats)
                fresh = process_seconds(name, {**overrides, **FRESH_PLACEMENT[name]}, compile_, 1)
                print(f"  `reachgrasp solve` as a whole process, cache warm: median {whole:.2f} s; "
                      f"a placement never seen before: {fresh:.2f} s")


if __name__ == "__main__":
    main()
