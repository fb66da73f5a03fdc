"""The simulation's speed: a 2 s motion with its grasp executed in MuJoCo, on one core.

    python benchmarks/sim_speed.py [--repeats 3]

Solves the default problem (the stick, 2 s, 100 controller steps), exports it, then times
`reachgrasp simulate`'s pieces: building the model (compile, gains, the lift's controller)
and simulating the phases (follow 2 s, approach, close, lift, hold), against the aim of
no more than 2 s of wall time for the 2 s motion.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from casadi_reachgrasp import solve
from casadi_reachgrasp.apps.problem_files import load_problem_module
from casadi_reachgrasp.io.export import write_solution
from casadi_reachgrasp.io.exported import read_exported
from casadi_reachgrasp.sim.execute import Execution


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    graph = load_problem_module("cylinder_table").make_problem().build()
    solution = solve(graph, "rprop")
    with tempfile.TemporaryDirectory() as tmp:
        csv, _ = write_solution(Path(tmp) / "motion.csv", solution, graph, "cylinder_table")
        meta, robot, Q, dt = read_exported(csv)
        for k in range(args.repeats):
            t0 = time.perf_counter()
            run = Execution(meta, robot, Q, dt)
            t1 = time.perf_counter()
            run.run()
            follow = sum(s for p, s in run.spans if p == "follow")
            simulated = sum(s for _, s in run.spans)
            print(f"run {k + 1}: build {t1 - t0:.2f} s; simulated {simulated:.2f} s (the motion {follow:.2f} s) "
                  f"in {run.wall_s:.2f} s of wall time: {simulated / run.wall_s:.1f}× real time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
