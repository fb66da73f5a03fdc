"""The ``reachgrasp`` command line.

    reachgrasp solve [PROBLEM] [--solver rprop|ipopt] [--csv PATH] [--plot PATH]
                     [--max-iter N] [--set KEY=VALUE ...] [--[no-]compile] [--check]
                     [--hard-collisions] [--hard-map] [--quiet]
    reachgrasp learn-map OBJECT [--method rrt|frontier|grid] [--budget N] [--step M]
                     [--workers N] [--seed S] [--out PATH]
    reachgrasp check TRAJ.csv [--simulate]
    reachgrasp simulate TRAJ.csv [--json OUT] [--gif OUT] [--realtime]
    reachgrasp reproduce [--out DIR] [--solver rprop|ipopt ...] [--csv-dir DIR] [--[no-]compile]
    reachgrasp map-info PATH
    reachgrasp plot-map PATH --out PNG
    reachgrasp bench --count N --seed S --out DIR [--workers W] [--executor local|ray]
                     [--solver rprop|ipopt] [--[no-]compile]

Exit codes: 0 success, 1 the solver did not converge (the best iterate is
still reported and exported), 2 bad input (one line saying what was wrong
and what to do; ``--debug`` adds the traceback), 130 interrupted (Ctrl-C:
nothing is written).
"""
from __future__ import annotations

import argparse
import os
import sys
import traceback

from ..exceptions import ReachGraspError
from . import bench_commands, map_commands, output_commands, sim_commands, solve_commands
from .cli_common import EXIT_BAD_INPUT, EXIT_BROKEN_PIPE, EXIT_INTERRUPTED


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reachgrasp",
        description="Choose which grasp to take while optimising how to reach it: whole-body "
                    "reaching motions from task-space attractors, optimised with exact CasADi "
                    "gradients (Gienger, Toussaint & Goerick, IROS 2008).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true",
                        help="on an error, print the full traceback too")
    exported = argparse.ArgumentParser(add_help=False, parents=[common])  # commands on a CSV
    exported.add_argument("trajectory",
                          help="a CSV written by `reachgrasp solve --csv` (with its .json)")
    for add_parsers in (solve_commands.add_parsers, output_commands.add_parsers, map_commands.add_parsers,
                        sim_commands.add_parsers, bench_commands.add_parsers):
        add_parsers(sub, common, exported)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("interrupted: stopped, and nothing of this run was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader stopped reading (`| head`): no error message into a closed pipe, and
        # none at exit either; the exit status is the shell's for SIGPIPE.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except ReachGraspError as err:
        if args.debug:
            traceback.print_exc()
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as err:  # not foreseen: still one line, and the traceback on request
        if args.debug:
            traceback.print_exc()
        print(f"error: {type(err).__name__}: {err} (an input this version does not check, or a "
              "bug; rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_BAD_INPUT
