"""What the commands share: exit codes, argument types, the compile switch, the outputs check."""
from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path

import numpy as np

from ..files import check_writable
from ..io.export import check_distinct, sidecar_path
from ..reach.codegen import compiler

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as a shell reports a pipe whose reader left


DEFAULT_PROBLEM = "cylinder_table"


def bounded(kind, low: float, high: float | None = None, *, low_open: bool = False):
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


positive_int = bounded(int, 1)


def velocity(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or not np.isfinite(values).all():
        raise argparse.ArgumentTypeError(f"expected VX,VY: two finite numbers in m/s, e.g. 0,0.05; "
                                         f"got {text!r}")
    return values


def solve_outputs(args: argparse.Namespace, *, posture: bool = True) -> dict[str, Path]:
    """Every file ``solve`` (or ``track``: no ``posture`` plot) will write, checked up
    front: writable, and no two the same."""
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


@contextlib.contextmanager
def none_written_if_interrupted(outputs: dict[str, Path]):
    """Interrupted (Ctrl-C) while writing ``outputs``: leave none of this run's files."""
    try:
        yield
    except KeyboardInterrupt:
        for path in outputs.values():
            path.unlink(missing_ok=True)
        raise


def posture_path(plot: str | os.PathLike) -> Path:
    return Path(plot).with_name(Path(plot).stem + "_posture.png")


COMPILE_HELP = ("compile the controller step and its adjoint to C (the default when a C compiler "
                "is found and $REACHGRASP_COMPILE is not 0): about 20-30 s once per robot, hand and "
                "scene structure, then cached; a new placement compiles nothing. --no-compile "
                "runs on CasADi's virtual machine, several times slower")


def want_compile(flag: bool | None) -> bool:
    """--compile / --no-compile as given; unset: compile when a C compiler is found,
    unless $REACHGRASP_COMPILE is 0."""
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
