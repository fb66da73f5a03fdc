"""The ``reachgrasp`` command line.

    reachgrasp solve [PROBLEM] [--solver rprop|ipopt] [--csv PATH] [--plot PATH]
                     [--max-iter N] [--set KEY=VALUE ...] [--[no-]compile] [--check]
                     [--hard-collisions] [--hard-map] [--quiet]
    reachgrasp learn-map OBJECT [--method rrt|frontier|grid] [--budget N] [--step M]
                     [--workers N] [--seed S] [--out PATH]
    reachgrasp check TRAJ.csv
    reachgrasp reproduce [--out DIR] [--solver rprop|ipopt ...] [--csv-dir DIR] [--[no-]compile]
    reachgrasp map-info PATH
    reachgrasp plot-map PATH --out PNG

Exit codes: 0 success, 1 the solver did not converge (the best iterate is
still reported and exported), 2 bad input (one line saying what was wrong
and what to do; ``--debug`` adds the traceback), 130 interrupted (Ctrl-C:
nothing is written).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from .exceptions import OutputPathError, ProblemError, ReachGraspError, UnknownNameError
from .problem_files import (builtin_problems, describe_problems, load_problem_module, make_problem,
                            parse_overrides)

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as a shell reports a pipe whose reader left
DEFAULT_PROBLEM = "cylinder_table"


def _bounded(kind, low: float, high: float | None = None, *, low_open: bool = False):
    """An argparse type: ``kind`` within [low, high] (or (low, high] with ``low_open``)."""
    name = {int: "an integer", float: "a number"}[kind]
    bound = (f"> {low:g}" if low_open else f"≥ {low:g}") + (f" and ≤ {high:g}" if high else "")

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {name} {bound}; got {text!r}") from None
        ok = (value > low if low_open else value >= low) and (high is None or value <= high)
        if not ok or value != value:  # value != value: NaN
            raise argparse.ArgumentTypeError(f"expected {name} {bound}; got {text!r}")
        return value

    return parse


positive_int = _bounded(int, 1)


def _progress_printer(names: list[str], quiet: bool):
    short = {n: n[:12] for n in names}
    state = {"header": False}

    def callback(it: int, cost: float, values: dict[str, float]) -> None:
        if quiet:
            return
        if not state["header"]:
            print(f"{'iter':>5} {'cost':>11} " + " ".join(f"{short[n]:>12}" for n in names), flush=True)
            state["header"] = True
        print(f"{it:5d} {cost:11.5g} " + " ".join(f"{values[n]:12.4g}" for n in names), flush=True)

    return callback


def solve_outputs(args: argparse.Namespace, *, posture: bool = True) -> dict[str, Path]:
    """Every file ``solve`` (or ``track``: no ``posture`` plot) will write, checked up
    front: writable, and no two the same."""
    from .export import check_distinct, check_writable, sidecar_path

    outputs: dict[str, Path] = {}
    if args.csv:
        outputs["trajectory CSV (--csv)"] = Path(args.csv)
        outputs["JSON sidecar of --csv"] = sidecar_path(args.csv)
    if args.plot:
        outputs["cost plot (--plot)"] = Path(args.plot)
        if posture:
            outputs["posture plot beside --plot"] = posture_path(args.plot)
    check_distinct(outputs)
    for path in outputs.values():
        check_writable(path)
    return outputs


def posture_path(plot: str | os.PathLike) -> Path:
    return Path(plot).with_name(Path(plot).stem + "_posture.png")


COMPILE_HELP = ("compile the controller step and its adjoint to C (the default when a C compiler "
                "is found and $REACHGRASP_COMPILE is not 0): about 20-30 s once per robot, hand and "
                "scene structure, then cached; a new placement compiles nothing. --no-compile "
                "runs on CasADi's virtual machine, several times slower")


def want_compile(flag: bool | None) -> bool:
    """--compile / --no-compile as given; unset: compile when a C compiler is found,
    unless $REACHGRASP_COMPILE is 0."""
    from .codegen import compiler

    if flag is not None:
        return flag
    return os.environ.get("REACHGRASP_COMPILE", "1").strip() not in ("0", "no", "false") \
        and compiler() is not None


def compiled_note(graph) -> str:
    if not graph.compiled:
        return "running on CasADi's virtual machine"
    if graph.compile_s > 1.0:
        return f"compiled to C ({graph.compile_s:.1f} s of it)"
    return "compiled C loaded from the cache"


def cmd_solve(args: argparse.Namespace) -> int:
    from .export import stance_line, write_solution
    from .solvers import SOLVERS, penalty_note, solve

    if args.solver not in SOLVERS:
        raise UnknownNameError("solver", args.solver, SOLVERS)
    for flag, wanted in (("--hard-collisions", args.hard_collisions), ("--hard-map", args.hard_map)):
        if wanted and args.solver != "ipopt":
            raise ProblemError(f"{flag} needs --solver ipopt")
    if args.check and not args.csv:
        raise ProblemError("--check needs --csv PATH: the check reads the exported trajectory")
    outputs = solve_outputs(args)  # fail before the work, not after
    module = load_problem_module(args.problem)
    problem = make_problem(module, parse_overrides(args.set or [], module))
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    log(f"problem {problem.name}: robot {problem.robot.name}, T={problem.attractor_config.steps}, "
        f"K={problem.attractor_config.attractors}, solver {args.solver}")
    t = time.perf_counter()
    graph = problem.build(compile=want_compile(args.compile), verbose=not args.quiet)
    log(f"built the CasADi graph in {time.perf_counter() - t:.2f} s, " + compiled_note(graph))
    if graph.seed_costs:
        best = min(graph.seed_costs, key=graph.seed_costs.get)
        log(f"scored straight reaches to {len(graph.seed_costs)} map grasps; starting from "
            f"grasp #{best} (cost {graph.seed_costs[best]:.5g})")
    options = {"callback": _progress_printer(graph.term_names, args.quiet)}
    if args.max_iter is not None:
        options["max_iter"] = args.max_iter
    if args.hard_collisions:
        options["hard_collisions"] = True
    if args.hard_map:
        if graph.placed_map is None:
            raise ProblemError("--hard-map needs a problem with a task map (a MapTarget cost)")
        options["hard_map"] = True
    solution = solve(graph, args.solver, **options)

    status = "converged" if solution.converged else "NOT converged"
    print(f"{status} after {solution.iterations} iterations: {solution.reason}")
    print(f"cost {solution.cost:.6g}; terms: "
          + ", ".join(f"{k}={v:.4g}" for k, v in solution.terms.items()))
    note = penalty_note(solution.terms, dict(zip(graph.term_names, graph.weights.tolist())),
                        solution.cost)
    if note:
        one_seed = graph.map_term is not None and graph.map_term.seeds == 1
        print(f"warning: {note}" + (" (map_seeds > 1 scores several grasps)" if one_seed else ""))
    hand = solution.hand[:, -1]
    print(f"final hand [{' '.join(graph.controller.task_names())}] = "
          f"[{' '.join(f'{v:.4f}' for v in hand)}]")
    if solution.grasp:
        g = solution.grasp
        where = ", ".join(f"{v:+.3f}" for v in g["map_grasp_position_in_object"])
        if "map_parameters" in g:  # a continuous map
            print(f"grasp: on the continuous map {1000 * g['map_distance_m']:.1f} mm from the final "
                  f"hand pose, in the box of map grasp #{g['map_index']} at ({where}) m in the "
                  f"{g['object']}'s frame ({1000 * g['grasp_distance_m']:.1f} mm from that grasp)")
        else:
            print(f"grasp: map grasp #{g['map_index']} at ({where}) m in the {g['object']}'s frame, "
                  f"{1000 * g['map_distance_m']:.1f} mm from the final hand pose")
    if solution.stance is not None:
        print(stance_line(solution.stance))
    if solution.min_distance_m is not None:
        print(f"smallest SSV distance {1000 * solution.min_distance_m:.1f} mm ({solution.closest_pair})")
    stats = solution.solver_stats
    print(f"solve time {solution.timings['solve_s']:.3f} s: {stats['rollouts']} rollouts, "
          f"{stats['gradients']} gradients (build {solution.timings['build_s']:.2f} s)")
    try:
        if args.csv:
            csv_path, side = write_solution(args.csv, solution, graph, args.problem)
            print(f"wrote {csv_path} and {side}")
        if args.plot:
            from .plotting import plot_cost_history, plot_posture

            plot_cost_history([(args.solver, solution.history)], args.plot, title=problem.name)
            posture = posture_path(args.plot)
            plot_posture(graph, [(f"{args.solver}: final posture", solution)], posture,
                         title=problem.name)
            print(f"wrote {args.plot} and {posture}")
    except KeyboardInterrupt:  # interrupted while writing: leave none of this run's outputs
        for path in outputs.values():
            path.unlink(missing_ok=True)
        raise
    code = EXIT_OK if solution.converged else EXIT_FAILED
    if args.check:
        args.trajectory = args.csv
        code = max(code, cmd_check(args))
    return code


def _velocity(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or not np.isfinite(values).all():
        raise argparse.ArgumentTypeError(f"expected VX,VY: two finite numbers in m/s, e.g. 0,0.05; "
                                         f"got {text!r}")
    return values


def cmd_track(args: argparse.Namespace) -> int:
    from .export import write_solution
    from .tracking import Tracker

    outputs = solve_outputs(args, posture=False)
    module = load_problem_module(args.problem)
    problem = make_problem(module, parse_overrides(args.set or [], module))
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    compile_ = want_compile(args.compile)
    graph = problem.build(compile=compile_, verbose=not args.quiet)
    tracker = Tracker(graph, rate_hz=args.rate, predict=args.predict)
    v = np.array([*args.object_velocity, 0.0])
    moving_s = tracker.end_s if args.duration is None else args.duration
    start = tracker.origin.copy()

    def observe(t: float) -> np.ndarray:  # the object slides at v for moving_s seconds
        return start + v * min(t, moving_s)

    log(f"tracking the {tracker.object_name} of {problem.name}: it moves at ({v[0]:g}, {v[1]:g}) m/s "
        f"for {moving_s:g} s; replanning at {tracker.rate_hz:g} Hz ({tracker.steps_per_tick} "
        f"steps of {1000 * tracker.dt:g} ms per tick), {compiled_note(graph)}")
    log(f"{'tick':>4} {'t [s]':>6} {'object x, y [m]':>16} {'planned for x, y':>17} "
        f"{'latency':>8} {'evals':>5} {'cost':>8}  grasp")
    for tick in tracker.run(observe):
        grasp = "" if tick.grasp is None else f"#{tick.grasp}" + (" (switched)" if tick.switched else "")
        log(f"{tick.index:4d} {tick.time_s:6.2f} {tick.observed[0]:7.3f} {tick.observed[1]:8.3f} "
            f"{tick.goal[0]:8.3f} {tick.goal[1]:8.3f} {1000 * tick.latency_s:6.1f}ms {tick.evaluations:5d} "
            f"{tick.cost:8.4f}  {grasp}")
    solution, final_graph = tracker.finish(observe(tracker.end_s), compile=compile_)
    timings = solution.timings
    status = "converged" if solution.converged else "NOT converged"
    print(f"{status}: {solution.reason}")
    print(f"replans: median {1000 * timings['replan_median_s']:.1f} ms, 95th percentile "
          f"{1000 * timings['replan_p95_s']:.1f} ms, max {1000 * timings['replan_max_s']:.1f} ms "
          f"(first plan {timings['first_plan_s']:.3f} s); cost of the executed motion {solution.cost:.5g}")
    grasps = [t.grasp for t in tracker.ticks if t.grasp is not None]
    if grasps:
        changes = [t for t in tracker.ticks[1:] if t.grasp != tracker.ticks[t.index - 1].grasp]
        print(f"grasp: map grasp #{solution.grasp['map_index']} at the end "
              f"({1000 * solution.grasp['map_distance_m']:.1f} mm from the final hand pose); "
              f"{len(changes)} change(s) of the chosen grasp during the motion")
    try:
        if args.csv:
            csv_path, side = write_solution(args.csv, solution, final_graph, args.problem)
            print(f"wrote {csv_path} and {side}")
        if args.plot:
            from .plotting import plot_tracking

            plot_tracking(solution.solver_stats, args.plot, title=f"{problem.name}: tracking at "
                          f"({v[0]:g}, {v[1]:g}) m/s", map_positions=None if graph.task_map is None
                          else graph.task_map.positions)
            print(f"wrote {args.plot}")
    except KeyboardInterrupt:
        for path in outputs.values():
            path.unlink(missing_ok=True)
        raise
    return EXIT_OK if solution.converged else EXIT_FAILED


def cmd_learn_map(args: argparse.Namespace) -> int:
    from .export import check_writable
    from .grasp_eval import EvaluatorConfig, Perturbations, load_hand
    from .map_learning import (FRONTIER_STEP, MESH_GRID, available_cpus, grasp_family, grid_points,
                               learn_frontier, learn_grid, learn_rrt, score_robustness, worker_count)
    from .scene import MeshObject, arrangement, mesh_meta, mesh_spec

    if args.mesh:
        if args.object:
            raise ProblemError(f"give an object name or --mesh, not both (got {args.object!r} and "
                               f"--mesh {args.mesh})")
        from .meshes import PYBULLET_DATA, portable_mesh_path, urdf_mesh

        name = args.name or Path(str(args.mesh).removeprefix(PYBULLET_DATA)).stem
        fields = {"mesh_path": args.mesh, "scale": 1.0}
        if Path(args.mesh).suffix.lower() == ".urdf":  # its mesh, scale, friction and mass
            fields = urdf_mesh(args.mesh)
        mass = fields.pop("mass_kg", None)
        fields["mesh_path"] = portable_mesh_path(fields["mesh_path"])
        fields["scale"] *= args.scale
        obj = MeshObject(name, (0.0, 0.0, 0.0), roll=args.roll, pitch=args.pitch, **fields)
        if mass is not None:  # the URDF's mass, spread over the mesh's volume
            obj = dataclasses.replace(obj, density_kg_m3=mass / obj.prepared.volume)
        args.object = mesh_spec(obj)
    elif not args.object:
        raise ProblemError("give the object to learn: cylinder, basket, or --mesh PATH")
    else:
        name = args.object
    arr = arrangement(args.object)  # an unknown object or a broken mesh fails here
    if args.mesh:
        mesh = arr.obj.prepared
        size = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
        print(f"mesh {arr.obj.mesh_path}: {len(mesh.faces)} triangles, {100 * size[0]:.1f} × "
              f"{100 * size[1]:.1f} × {100 * size[2]:.1f} cm at scale {arr.obj.scale:g}, "
              f"{len(mesh.pieces)} convex pieces, {1000 * arr.obj.mass_kg:.0f} g", flush=True)
    if args.method not in ("rrt", "frontier", "grid"):
        raise UnknownNameError("method", args.method, ["rrt", "frontier", "grid"])
    out = Path(args.out or f"maps/{name}_{load_hand(side=args.hand).name}.npz")
    check_writable(out)
    counts = None
    if args.method in ("rrt", "frontier"):
        tasks = args.budget or (400 if args.method == "rrt" else 2000)
    else:
        fam = grasp_family(arr)
        counts = tuple(args.grid) if args.grid else ((11, 8, 5, 8) if fam.dim == 4 else MESH_GRID)
        if len(counts) != fam.dim:
            raise ProblemError(f"--grid needs {fam.dim} counts for {name} "
                               f"({', '.join(fam.parameter_names)}); got {len(counts)}")
        tasks = min(len(grid_points(fam, counts)), args.budget or np.inf)
    # On a Ray cluster the workers are the cluster's; locally at most one per CPU.
    workers = min(args.workers, tasks) if args.address else worker_count(args.workers, tasks)
    if workers < args.workers and not args.address:
        print(f"asked for {args.workers} workers; using {workers}: at most one per CPU "
              f"({available_cpus()}) and one per evaluation ({tasks})", file=sys.stderr, flush=True)
    where = f" on Ray{f' at {args.address}' if args.address else ''}" if args.executor == "ray" else ""
    hulls = f", the hand's hulls thinned to {1000 * args.hull_tolerance:g} mm" if args.hull_tolerance else ""
    print(f"learning a task map of {name} for the {args.hand} hand by {args.method} with "
          f"{workers} worker(s){where}{hulls}", flush=True)
    run = dict(workers=workers, quiet=args.quiet, hand=args.hand, executor=args.executor,
               address=args.address, config=EvaluatorConfig(hull_tolerance_m=args.hull_tolerance))
    if args.method == "rrt":
        result = learn_rrt(args.object, budget=tasks, step=args.step or 0.08, seed=args.seed, **run)
    elif args.method == "frontier":
        result = learn_frontier(args.object, budget=tasks, step=args.step or FRONTIER_STEP, seed=args.seed,
                                **run)
    else:
        result = learn_grid(args.object, budget=args.budget, counts=counts, **run)
    if not result.valid:
        print(f"no valid grasp in {result.evaluations} evaluations; nothing written. Raise --budget "
              "or widen the grid")
        return EXIT_FAILED
    per_valid = result.evaluations / result.valid
    print(f"{result.valid} valid grasps in {result.evaluations} evaluations "
          f"({per_valid:.2f} evaluations per valid grasp) in {result.seconds:.1f} s", flush=True)
    task_map = result.task_map
    if args.robustness:
        shake = Perturbations(samples=args.robustness)
        print(f"scoring robustness: {shake.samples} replays of each grasp, moved up to "
              f"{1000 * shake.position_m:g} mm and turned up to {shake.angle_deg:g}°", flush=True)
        task_map = score_robustness(task_map, args.object, perturbations=shake, **run)
        r = task_map.robustness
        print(f"robustness: {np.mean(r == 1):.0%} of the grasps held in every replay, "
              f"{np.mean(r >= 0.75):.0%} in at least 3 of 4 "
              f"({task_map.meta['robustness']['seconds']:.1f} s)")
    if args.mesh:  # what the map was learned on, for a problem to place the same object
        task_map = dataclasses.replace(task_map, meta={**task_map.meta, "mesh": mesh_meta(arr.obj)})
    task_map.save(out)
    print(f"wrote {out}")
    return EXIT_OK


def cmd_map_info(args: argparse.Namespace) -> int:
    from .task_map import load_map

    task_map = load_map(args.path)
    meta = task_map.meta
    print(f"{args.path}: {len(task_map)} grasps of {meta['object']} by {meta['hand']}")
    print(f"learned by {meta['method']}, seed {meta['seed']}, {meta['evaluations']} evaluations, "
          f"{meta['date']}")
    q = task_map.quality
    print(f"quality: min {q.min():.3f}, mean {q.mean():.3f}, max {q.max():.3f}")
    lo, hi = task_map.positions.min(axis=0), task_map.positions.max(axis=0)
    print(f"grasp centres ({meta.get('hand_frame', '?')}) in the object frame [m]:")
    for k, axis in enumerate("xyz"):
        print(f"  {axis} from {lo[k]:.3f} to {hi[k]:.3f}")
    roots = int(np.sum(task_map.parent < 0))
    print(f"tree: {roots} root(s)")
    r = task_map.robustness
    if r.size:
        how = meta.get("robustness", {})
        print(f"robustness ({how.get('samples', '?')} replays, up to {1000 * how.get('position_m', np.nan):g} mm "
              f"and {how.get('angle_deg', '?')}°): {np.mean(r == 1):.0%} held in every replay, "
              f"{np.mean(r >= 0.75):.0%} in at least 3 of 4, mean {r.mean():.2f}")
    else:
        print("robustness: not scored (learn-map --robustness N scores it)")
    evaluator = meta.get("evaluator", {})
    if evaluator:
        print("evaluator settings:")
        for key, value in evaluator.items():
            shown = f"{value:.6g}" if isinstance(value, float) else json.dumps(value)
            print(f"  {key}: {shown}")
    return EXIT_OK


def cmd_plot_map(args: argparse.Namespace) -> int:
    from .export import check_writable
    from .plotting import plot_task_map
    from .task_map import load_map

    check_writable(args.out)
    plot_task_map(load_map(args.path), args.out)
    print(f"wrote {args.out}")
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    from .check import check_solution

    verdicts = check_solution(args.trajectory)
    for v in verdicts:
        print(f"{v.label} {v.name}: {v.detail}", flush=True)
    return EXIT_OK if all(v.passed for v in verdicts) else EXIT_FAILED


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .export import check_writable
    from .reproduce import reproduce
    from .solvers import SOLVERS

    solvers = args.solver or ["rprop", "ipopt"]
    for name in solvers:
        if name not in SOLVERS:
            raise UnknownNameError("solver", name, SOLVERS)
    out = Path(args.out)
    for folder in filter(None, (out, args.csv_dir)):  # fail now, not after minutes of solving
        try:
            Path(folder).mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputPathError(f"cannot create the output folder {folder}: {err.strerror}; "
                                  "choose another with --out / --csv-dir") from err
        check_writable(Path(folder) / "RESULTS.md")
    command = "reachgrasp reproduce" + "".join(f" --solver {s}" for s in args.solver or [])
    compile_ = want_compile(args.compile)
    command += "" if compile_ else " --no-compile"
    checks, _ = reproduce(out, solvers=solvers, csv_dir=args.csv_dir, compile=compile_,
                          command=command)
    return EXIT_OK if all(ok for _, ok in checks) else EXIT_FAILED


def cmd_animate(args: argparse.Namespace) -> int:
    from .animation import animate

    frames = animate(args.trajectory, args.out, frames=args.frames, fps=args.fps)
    print(f"wrote {args.out} ({frames} frames, {args.fps:g} per second)")
    return EXIT_OK


def cmd_view(args: argparse.Namespace) -> int:
    from .viewer import serve, write_page

    if args.html:
        size = write_page(args.trajectory, args.html)
        print(f"wrote {args.html} ({size / 1e6:.1f} MB, self-contained: open it in any browser, offline)")
        return EXIT_OK
    try:
        serve(args.trajectory, host=args.host, port=args.port)
    except OSError as err:
        raise OutputPathError(f"cannot listen on {args.host}:{args.port}: {err.strerror or err}; "
                              "choose another --port") from err
    return EXIT_OK


def cmd_problems(args: argparse.Namespace) -> int:
    print(describe_problems())
    return EXIT_OK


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
    p = sub.add_parser(
        "solve", help="optimise a reaching motion", parents=[common],
        description="Optimise the attractors of a reaching motion and report the result. "
                    "Exits 1 if the solver did not converge (the best iterate is still "
                    "reported and exported), 2 on bad input.")
    p.add_argument("problem", nargs="?", default=DEFAULT_PROBLEM,
                   help="a problem file (path ending in .py) or a built-in problem: "
                        f"{', '.join(builtin_problems())} (default: {DEFAULT_PROBLEM}; "
                        "`reachgrasp problems` lists their --set keys)")
    p.add_argument("--solver", default="rprop", help="rprop (default, the paper's) or ipopt")
    p.add_argument("--csv", metavar="PATH", help="write the trajectory as CSV (+ a .json sidecar)")
    p.add_argument("--plot", metavar="PATH", help="write the cost history as PNG "
                                                  "(and the final posture next to it)")
    p.add_argument("--max-iter", type=positive_int, metavar="N",
                   help="iteration cap of the solver, ≥ 1 (default: rprop 100, ipopt 200)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a problem parameter, e.g. --set stick_x=0.4 (repeatable)")
    p.add_argument("--compile", action=argparse.BooleanOptionalAction, default=None,
                   help=COMPILE_HELP)
    p.add_argument("--hard-collisions", action="store_true",
                   help="with ipopt: every SSV distance >= 0 as a hard constraint")
    p.add_argument("--hard-map", action="store_true",
                   help="with ipopt: the final hand within the map's tolerance of its nearest "
                        "grasp as a hard constraint (e.g. with --set w_map=0)")
    p.add_argument("--check", action="store_true",
                   help="then run `reachgrasp check` on the exported CSV (needs --csv)")
    p.add_argument("--quiet", action="store_true", help="no per-iteration progress")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser(
        "track", help="follow a moving object: replan the reach at a fixed rate", parents=[common],
        description="The problem's object slides on the table at a constant velocity while the "
                    "robot reaches for it. At each tick the reach is re-solved from the state "
                    "the robot is in, for the object's pose predicted at the reach's end (the "
                    "task map moving with it), warm-started from the last plan, and the next "
                    "slice of it is executed. Prints every replan's latency and chosen grasp; "
                    "exports the executed, stitched trajectory. The verdict and `reachgrasp "
                    "check` judge it at the object's final pose. Exits 1 if it is not "
                    "converged, 2 on bad input.")
    p.add_argument("problem", nargs="?", default=DEFAULT_PROBLEM,
                   help=f"a problem file or a built-in problem (default: {DEFAULT_PROBLEM})")
    p.add_argument("--object-velocity", type=_velocity, required=True, metavar="VX,VY",
                   help="the object's velocity on the table [m/s], e.g. 0,0.05")
    p.add_argument("--rate", type=_bounded(float, 0.0, low_open=True), default=25.0, metavar="HZ",
                   help="replanning rate (default 25 Hz: 2 controller steps of 20 ms per tick; "
                        "rounded to a whole number of steps)")
    p.add_argument("--duration", type=_bounded(float, 0.0), metavar="S",
                   help="how long the object moves [s] (default: the whole reach)")
    p.add_argument("--predict", action=argparse.BooleanOptionalAction, default=True,
                   help="plan for the object's pose at the reach's end, extrapolated from the "
                        "last two observations (default); --no-predict plans for the pose seen")
    p.add_argument("--csv", metavar="PATH", help="write the executed trajectory as CSV (+ a .json sidecar)")
    p.add_argument("--plot", metavar="PATH", help="write the replan latencies and the grasp "
                                                  "chosen at each tick as PNG")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a problem parameter, e.g. --set goal=map (repeatable)")
    p.add_argument("--compile", action=argparse.BooleanOptionalAction, default=None,
                   help=COMPILE_HELP)
    p.add_argument("--quiet", action="store_true", help="no per-tick progress")
    p.set_defaults(func=cmd_track)

    p = sub.add_parser(
        "check", help="check an exported solution in Bullet and against the URDF meshes",
        parents=[exported],
        description="Independent checks of a trajectory: (a) the final grasp replayed in the "
                    "Bullet evaluator, (b) the URDF collision meshes against the scene at every "
                    "step, (c) joint limits and feet / centre-of-mass drift. Exits 1 if one fails.")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser(
        "view", help="view an exported motion in the browser (the robot's meshes, animated)",
        parents=[exported],
        description="An interactive 3-D view of an exported motion in the browser: the robot's "
                    "URDF meshes animated over the motion (play, pause, a time slider; drag to "
                    "turn, wheel to zoom), the scene, the hand path and the chosen grasp. "
                    "With --html, one self-contained page that works offline; otherwise the "
                    "page is served on 127.0.0.1 until Ctrl-C.")
    p.add_argument("--html", metavar="FILE", help="write the page to FILE instead of serving it")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    p.add_argument("--port", type=_bounded(int, 0, 65535), default=8765,
                   help="port to serve on (default 8765; 0: any free port)")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser(
        "animate", help="render an exported motion as an animated GIF of the robot's meshes",
        parents=[exported],
        description="Render the robot's URDF visual meshes over the motion of an exported CSV "
                    "(with its .json sidecar), the scene and the hand path, as an animated GIF. "
                    "Offline: no display, no browser.")
    p.add_argument("--out", required=True, metavar="GIF", help="the animation to write (.gif)")
    p.add_argument("--frames", type=_bounded(int, 2, 400), default=30,
                   help="frames, evenly spaced over the motion, 2 to 400 (default 30)")
    p.add_argument("--fps", type=_bounded(float, 0.0, low_open=True), default=10.0,
                   help="frames per second of the GIF, > 0 (default 10)")
    p.set_defaults(func=cmd_animate)

    p = sub.add_parser(
        "learn-map", help="learn a task map of valid grasps in Bullet", parents=[common],
        description="Explore the valid grasps of an object with the robot's hand in a Bullet "
                    "simulation (approach, close, lift, check) and write a task map.")
    p.add_argument("object", nargs="?", help="cylinder or basket (or give --mesh)")
    p.add_argument("--mesh", metavar="PATH",
                   help="learn the map of a mesh object instead (OBJ, STL, GLB or PLY, or a "
                        "one-link URDF that names one): it stands "
                        "on a table and the RRT explores 6-D hand poses around it, seeded from "
                        "its surface")
    p.add_argument("--name", help="the mesh object's name, in the map's meta and the default "
                                  "output name (default: the file's stem)")
    p.add_argument("--scale", type=_bounded(float, 0.0, low_open=True), default=1.0,
                   help="scale of the mesh's coordinates to metres (default 1)")
    p.add_argument("--roll", type=_bounded(float, -10.0, 10.0), default=0.0, metavar="RAD",
                   help="turn the mesh about x before it is stood on the table, e.g. 1.5708 for "
                        "a y-up mesh (default 0)")
    p.add_argument("--pitch", type=_bounded(float, -10.0, 10.0), default=0.0, metavar="RAD",
                   help="then about y (default 0)")
    p.add_argument("--method", default="rrt",
                   help="rrt (default: the paper's), frontier (RRT steps from the tree's frontier "
                        "and samples of unexplored space: more grasps per evaluation) or grid "
                        "(the exhaustive baseline)")
    p.add_argument("--hand", default="right", choices=["right", "left"],
                   help="the G1 hand that grasps (default right)")
    p.add_argument("--budget", type=positive_int,
                   help="evaluations, ≥ 1 (rrt: default 400; frontier: 2000; grid: default the "
                        "whole grid)")
    p.add_argument("--step", type=_bounded(float, 0.0, 1.0, low_open=True),
                   help="RRT step ε in the grasp-parameter box normalised to unit edges, "
                        "in (0, 1] (default 0.08; frontier: 0.11)")
    p.add_argument("--grid", type=positive_int, nargs="+", metavar="N",
                   help="grid points per grasp parameter, each ≥ 1 (grid method; default 11 8 5 8 "
                        "over u, ψ, d, β; 5 5 4 4 4 4 over a mesh's x, y, z, r)")
    p.add_argument("--workers", type=positive_int, default=1,
                   help="worker processes, each with its own Bullet (at most the CPU count and "
                        "the number of evaluations; default 1)")
    p.add_argument("--seed", type=_bounded(int, 0), default=0, help="random seed, ≥ 0 (default 0)")
    p.add_argument("--robustness", type=_bounded(int, 0), default=8, metavar="N",
                   help="then replay each valid grasp N times, moved up to 2 mm and turned up to "
                        "2°, and store the share that holds (default 8; 0: skip). The map cost "
                        "uses the grasps that hold in at least 3 of 4")
    p.add_argument("--executor", default="local", choices=["local", "ray"],
                   help="local: worker processes on this machine (default); ray: Ray actors, on "
                        "a local Ray instance or the cluster at --address. The same seed learns "
                        "the same map on either")
    p.add_argument("--address", metavar="HOST:PORT",
                   help="with --executor ray: the Ray cluster to join (what `ray start --head` "
                        "prints); --workers then counts the cluster's CPUs to use")
    p.add_argument("--hull-tolerance", type=_bounded(float, 0.0, 0.005), default=0.0, metavar="M",
                   help="simulate the hand with its collision hulls thinned to this tolerance "
                        "[m], e.g. 0.00025: evaluations run about 1.6× faster, and a grasp at "
                        "the edge of holding may turn out otherwise (default 0: the URDF's "
                        "meshes, as the committed maps were learned)")
    p.add_argument("--out", metavar="PATH", help="map file (default maps/<object>_<hand>.npz)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_learn_map)

    p = sub.add_parser(
        "reproduce", help="solve, check and plot the paper's scenarios (Figs. 7-9, RESULTS.md)",
        parents=[common],
        description="Solve the cylinder (exact target and task map) and the three basket "
                    "placements, each basket placement also from one seed and with a bottle "
                    "before the handle's middle, and placement 1 empty from that seed (Fig. 8's "
                    "third scene); check every solution as `reachgrasp check` "
                    "does, and write fig7_cylinder_exact_vs_map.png, "
                    "fig8_basket_pregrasp_travel.png, fig8_basket_bottle_travel.png, "
                    "fig8_basket_bottle_snapshots.png, "
                    "fig9_basket_placements.png and RESULTS.md. Exits 1 if a claim of the paper "
                    "is not met (RESULTS.md says which).")
    p.add_argument("--out", default="plots", metavar="DIR", help="output folder (default plots)")
    p.add_argument("--solver", action="append", metavar="NAME",
                   help="rprop and/or ipopt (repeatable; default both). The figures use the first")
    p.add_argument("--csv-dir", metavar="DIR", help="keep the trajectories (CSV + sidecar) here")
    p.add_argument("--compile", action=argparse.BooleanOptionalAction, default=None,
                   help=COMPILE_HELP)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser(
        "problems", help="list the built-in problems and the --set keys of each",
        parents=[common],
        description="The built-in problems (problems/), each with its --set keys, their "
                    "defaults and meanings. A problem file of your own takes the same form.")
    p.set_defaults(func=cmd_problems)

    p = sub.add_parser("map-info", help="summarise a task map file", parents=[common])
    p.add_argument("path")
    p.set_defaults(func=cmd_map_info)

    p = sub.add_parser("plot-map", help="plot a task map (the RRT tree, or grid qualities)",
                       parents=[common])
    p.add_argument("path")
    p.add_argument("--out", required=True, metavar="PNG")
    p.set_defaults(func=cmd_plot_map)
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


if __name__ == "__main__":
    sys.exit(main())
