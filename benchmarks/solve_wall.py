"""Wall-clock solves of the three reference problems, as one JSON line.

    python benchmarks/solve_wall.py

For cylinder_table (exact target and task map) and the basket (placement 1),
compiled: the best of 5 RPROP solves, of 7 warm starts after the object moved
5 cm and of 2 IPOPT solves, each timed around the `solve()` call (the verdict
included), with iterations and costs. To compare two versions of the code,
run it alternately under each checkout, e.g. with `git worktree add
/tmp/old REV` and `PYTHONPATH=/tmp/old python benchmarks/solve_wall.py`,
each on its own warm cache, a few rounds: this machine's speed changes
within a minute.
"""

from __future__ import annotations

import json
import time

from casadi_reachgrasp import solve, solve_warm
from casadi_reachgrasp.apps.problem_files import load_problem_module

CASES = [("cylinder_table", {}, {"stick_x": 0.43}), ("cylinder_table", {"goal": "map"}, {"stick_x": 0.43}),
         ("basket", {"placement": 1}, {"basket_x": 0.47})]


def best_of(fn, repeats: int):
    """(the shortest wall time of ``repeats`` calls [s], the last result)."""
    times, result = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return min(times), result


def main() -> None:
    out = {}
    for name, overrides, moved in CASES:
        module = load_problem_module(name)
        graph = module.make_problem(**overrides).build(compile=True)
        moved_graph = module.make_problem(**overrides, **moved).build(compile=True)
        t_rprop, cold = best_of(lambda: solve(graph, "rprop"), 5)
        t_warm, warm = best_of(lambda: solve_warm(moved_graph, cold, graph), 7)
        t_ipopt, ipopt = best_of(lambda: solve(graph, "ipopt"), 2)
        out[f"{name} {overrides}"] = {
            "ms": {"rprop": round(1e3 * t_rprop, 1), "warm": round(1e3 * t_warm, 1), "ipopt": round(1e3 * t_ipopt, 1)},
            "iterations": [cold.iterations, warm.iterations, ipopt.iterations],
            "cost": [round(cold.cost, 6), round(warm.cost, 6), round(ipopt.cost, 6)]}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
