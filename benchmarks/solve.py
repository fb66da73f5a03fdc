"""Solve benchmark: cylinder_table (exact target) under RPROP and IPOPT.

    python benchmarks/solve.py [--repeats N] [--no-compile]

Prints, per solver: the graph build time (first run: build + C compile into an
empty cache; cached: build + loading the compiled library), the median solve
time over N runs, iterations, convergence and the final cost terms.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

from casadi_reachgrasp import solve
from casadi_reachgrasp.cli import load_problem_module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-compile", action="store_true", help="run on CasADi's virtual machine")
    args = parser.parse_args()
    make_problem = load_problem_module("cylinder_table").make_problem
    compile_ = not args.no_compile

    with tempfile.TemporaryDirectory() as cache:
        os.environ["REACHGRASP_CACHE"] = cache  # an empty cache: the first build compiles
        t = time.perf_counter()
        first = make_problem().build(compile=compile_)
        first_s = time.perf_counter() - t
        t = time.perf_counter()
        graph = make_problem().build(compile=compile_)
        cached_s = time.perf_counter() - t
        mode = "compiled C" if graph.compiled else "CasADi VM"
        print(f"cylinder_table, exact target, {mode}")
        print(f"build: first run {first_s:.1f} s (of which C compile {first.compile_s:.1f} s), "
              f"cached {cached_s:.2f} s (of which loading the library {graph.compile_s:.2f} s)")
        for solver in ("rprop", "ipopt"):
            times, solution = [], None
            for _ in range(args.repeats):
                solution = solve(graph, solver)
                times.append(solution.timings["solve_s"])
            terms = ", ".join(f"{k}={v:.4g}" for k, v in solution.terms.items())
            print(f"{solver:6s} median solve {statistics.median(times):.3f} s over {args.repeats} runs, "
                  f"{solution.iterations} iterations, converged={solution.converged}")
            print(f"       final cost {solution.cost:.5g}: {terms}")


if __name__ == "__main__":
    main()
