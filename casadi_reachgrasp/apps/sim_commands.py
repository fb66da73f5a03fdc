"""``reachgrasp simulate``: an exported motion executed on the whole robot in MuJoCo."""
from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace

import numpy as np

from ..exceptions import ProblemError
from ..files import check_writable
from ..io.export import check_distinct
from .cli_common import EXIT_FAILED, EXIT_OK, bounded


def add_parsers(sub: argparse._SubParsersAction, common: argparse.ArgumentParser,
                exported: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "simulate", help="execute an exported motion on the whole robot in MuJoCo, grasp and lift",
        parents=[exported],
        description="Execute a trajectory on the whole simulated robot in MuJoCo: its URDF with a "
                    "free base standing on a floor, every joint a force-limited motor (the URDF's "
                    "effort limits) tracking the motion; then, as the grasp evaluator does, the "
                    "hand approaches the object along its approach axis (at most 4 cm) and "
                    "closes; the same whole-body controller (feet and centre of mass held) lifts "
                    "the object 10 cm, and holds it 1 s. Reports the tracking errors, the "
                    "pelvis' tilt, the feet's slip, every unplanned contact, the object's lift "
                    "and whether it stays held. "
                    "Exits 0 on success, 1 if a criterion fails (the reason is printed), 2 on bad "
                    "input.")
    p.add_argument("--json", metavar="FILE", help="write the report as JSON (docs/formats.md)")
    p.add_argument("--gif", metavar="FILE", help="draw the simulated robot (not the plan) as an animated GIF")
    p.add_argument("--frames", type=bounded(int, 2, 400), default=40,
                   help="frames of the GIF, evenly spaced over the simulation (default 40)")
    p.add_argument("--realtime", action="store_true",
                   help="pace the simulation to the wall clock, in MuJoCo's viewer when there is a display")
    p.set_defaults(func=cmd_simulate)


def cmd_simulate(args: argparse.Namespace) -> int:
    # MuJoCo loads only for the commands that simulate.
    from ..sim.report import SimSettings, simulate

    outputs = {k: v for k, v in (("JSON report", args.json), ("GIF", args.gif)) if v}
    check_distinct(outputs)
    for path in outputs.values():
        check_writable(path)
    if args.gif and not args.gif.lower().endswith(".gif"):
        raise ProblemError(f"--gif must name a .gif file; got {args.gif}")
    settings = SimSettings(realtime=args.realtime)
    open_viewer = None
    if args.realtime:
        if os.environ.get("DISPLAY"):
            import mujoco.viewer  # a window only when asked for, on a display

            open_viewer = mujoco.viewer.launch_passive
        else:
            print("no display: the simulation is paced to the wall clock, without a viewer", file=sys.stderr)
    print(f"simulating {args.trajectory} in MuJoCo ...", flush=True)

    def progress(phase: str, t: float, total: float) -> None:
        print(f"  {phase:<8} done at t = {t:.2f} s (of at most {total - settings.settle_s:.2f} s)", flush=True)

    result, run = simulate(args.trajectory, settings, progress=progress, open_viewer=open_viewer)
    for line in result.lines():
        print(line, flush=True)
    if args.json:
        result.write(args.json)
        print(f"wrote {args.json}")
    if args.gif:
        frames = write_simulated_gif(run, args.gif, args.frames)
        print(f"wrote {args.gif} ({frames} frames of the simulated robot)")
    return EXIT_OK if result.success else EXIT_FAILED


def write_simulated_gif(run, out: str, frames: int) -> int:
    """The simulated robot's meshes, its fingers and the object as simulated."""
    from ..viz.animation import write_gif  # matplotlib loads only for a command that draws

    tr = run.trace
    Q = np.array(tr.q).T
    target = run.scene.target.name if run.grasps else None
    moved = None
    if run.grasps:
        obj = run.scene.target
        # Drawn at its simulated position and heading (its tilt is not drawn).
        moved = [{obj.name: replace(obj, position=tuple(p), yaw=float(np.arctan2(R[1, 0], R[0, 0])))}
                 for p, R in tr.object_pose]
    return write_gif(out, run.robot, run.scene.objects, Q, np.array(tr.t), target=target,
                     title=f"simulated: {run.meta.get('problem', '')}", fingers=tr.fingers, moved=moved,
                     frames=frames)
