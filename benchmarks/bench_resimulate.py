"""Execute a finished benchmark's successes in MuJoCo again, without solving them again.

    python benchmarks/bench_resimulate.py DIR [--workers 2]

For a folder written by ``reachgrasp bench --simulate`` (its trajectories kept): each
``success`` row's exported motion is executed again by ``reachgrasp simulate``'s code, and
the rows' ``executed``, ``executed_reason`` and ``sim_s``, ``summary.json``, ``summary.md``
and ``summary.png`` are rewritten; the solves' own columns stay as they were measured. For a
change to the simulation alone, where solving the problems again would only repeat the
solves.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from casadi_reachgrasp.bench.report import summary, write_report
from casadi_reachgrasp.sim.report import simulate


def typed(value: str):
    """A results.csv cell as the run wrote it: a bool, a number, None or the text."""
    if value in ("True", "False"):
        return value == "True"
    if value == "":
        return None
    try:
        return int(value)
    except ValueError:
        try:
            return float(value)
        except ValueError:
            return value


def execute(path: str) -> dict:
    t0 = time.perf_counter()
    result, _ = simulate(path)
    return {"executed": result.success, "executed_reason": "; ".join(result.reasons),
            "sim_s": round(time.perf_counter() - t0, 3)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    out = Path(args.folder)
    rows = [{k: typed(v) for k, v in row.items()} for row in csv.DictReader((out / "results.csv").open())]
    old = json.loads((out / "summary.json").read_text())
    successes = [r for r in rows if r["outcome"] == "success"]
    with ProcessPoolExecutor(args.workers) as pool:
        for row, executed in zip(successes, pool.map(execute, [str(out / r["csv"]) for r in successes])):
            row.update(executed)
    # summary.md quotes the command in backticks: the second command joins it, quoted alike.
    settings = dict(old["settings"], command=f"{old['settings']['command']}`, then "
                                             f"`python benchmarks/bench_resimulate.py {args.folder}")
    s = summary(rows, settings, old["wall_s"], old["environment"])
    write_report(out, rows, s)
    done = sum(bool(r["executed"]) for r in successes)
    print(f"executed {done} of {len(successes)} successes; rewrote {out}/results.csv and its summary")
    return 0


if __name__ == "__main__":
    sys.exit(main())
