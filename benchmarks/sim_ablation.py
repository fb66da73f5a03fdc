"""Why plans and their execution disagreed: the reproduce cases solved with the two plan-side
fixes of the simulation issue on and off, each executed in MuJoCo (`reachgrasp simulate`).

    python benchmarks/sim_ablation.py [--out benchmarks/results/sim_ablation.md] [--no-compile]

For each case and each setting it prints (and writes as Markdown) whether the solve
converged and whether the motion executes, with the first reason it does not. The settings:

- ``both off``: ``w_approach=0 w_acceleration=0``, the costs before the issue;
- ``approach only``: the hand kept out of the object it grasps until the last 0.2 s;
- ``acceleration only``: the joints' squared accelerations priced;
- ``both on``: the defaults.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from casadi_reachgrasp import solve
from casadi_reachgrasp.apps.problem_files import load_problem_module
from casadi_reachgrasp.files import atomic_write
from casadi_reachgrasp.io.export import write_solution
from casadi_reachgrasp.sim.report import simulate

CASES = [
    ("stick, exact, rprop", "cylinder_table", {"goal": "exact", "stick_y": 0.25}, "rprop"),
    ("stick, exact, ipopt", "cylinder_table", {"goal": "exact", "stick_y": 0.25}, "ipopt"),
    ("stick, map, rprop", "cylinder_table", {"goal": "map", "stick_y": 0.25}, "rprop"),
    ("stick, the default problem", "cylinder_table", {}, "rprop"),
    *[(f"basket {p}, rprop", "basket", {"placement": p}, "rprop") for p in (0, 1, 2)],
]
SETTINGS = [("both off", {"w_approach": 0.0, "w_acceleration": 0.0}),
            ("approach only", {"w_acceleration": 0.0}),
            ("acceleration only", {"w_approach": 0.0}),
            ("both on (default)", {})]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/sim_ablation.md")
    parser.add_argument("--compile", action=argparse.BooleanOptionalAction, default=True,
                        help="compile the graphs to C (default; each setting has its own)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    cells: dict[tuple[str, str], str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, problem, overrides, solver in CASES:
            module = load_problem_module(problem)
            for name, weights in SETTINGS:
                graph = module.make_problem(**overrides, **weights).build(compile=args.compile)
                solution = solve(graph, solver)
                csv, _ = write_solution(Path(tmp) / "motion.csv", solution, graph, problem)
                result, _ = simulate(csv)
                cell = ("converged" if solution.converged else "not converged") + ", " + (
                    "executes" if result.success else "fails: " + result.reasons[0])
                cells[label, name] = cell
                print(f"{label} | {name} | {cell}", flush=True)
    done = {name: sum(c.endswith("executes") for (_, n), c in cells.items() if n == name) for name, _ in SETTINGS}
    lines = ["# Plans executed in MuJoCo, with the plan-side fixes on and off", "",
             f"`python benchmarks/sim_ablation.py{'' if args.compile else ' --no-compile'}`, "
             f"{time.perf_counter() - t0:.0f} s.", "",
             "| case | " + " | ".join(name for name, _ in SETTINGS) + " |",
             "|---|" + "---|" * len(SETTINGS)]
    for label, *_ in CASES:
        lines.append(f"| {label} | " + " | ".join(cells[label, name] for name, _ in SETTINGS) + " |")
    lines.append("| **executes** | " + " | ".join(f"{done[name]} of {len(CASES)}" for name, _ in SETTINGS) + " |")
    atomic_write(args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
