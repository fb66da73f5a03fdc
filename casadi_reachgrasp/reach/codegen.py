"""Compile CasADi Functions to C once and cache the shared library.

CasADi's virtual machine interprets SX instructions; generated C is several
times faster. A function is keyed by the hash of its serialisation, so a
changed graph recompiles and an unchanged one loads in milliseconds.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from ..exceptions import ReachGraspError
from ..files import atomic_write, cache_dir
from ..progress import progress_bar

DEFAULT_FLAGS = ("-O2", "-march=native")


# Partial-redundancy elimination and code hoisting find nothing to gain in CasADi's
# straight-line code, whose common subexpressions are already shared, but took a
# third of gcc's time on the adjoint step; without them it runs as fast. gcc 12's -O2
# vectorizes only under its "very cheap" cost model, which leaves the step's copy loops
# (its tape, the pairs' gathers) scalar because their operands might alias; the dynamic
# model checks at run time. Nothing reads errno, so sqrt needs no errno branch, and
# calls into libm need no PLT jump. Before C99, CasADi's generated C computes fmax, fmin
# and fabs with comparisons, which gcc inlines, where C99's are libm calls: the same
# numbers but for NaN arguments (which then propagate further, not less) and signed
# zeros. Together a gradient 13 % faster, at the same compile time (HISTORY, release 39).
GCC_FLAGS = ("-O2", "-fno-tree-pre", "-fno-code-hoisting", "-ftree-vectorize",
             "-fvect-cost-model=dynamic", "-fno-math-errno", "-fno-plt", "-std=gnu89",
             "-march=native")


def compiler() -> str | None:
    """The C compiler to use (``$CC``, else cc/gcc/clang on PATH), or None."""
    for name in filter(None, (os.environ.get("CC"), "cc", "gcc", "clang")):
        path = shutil.which(name)
        if path:
            return path
    return None


@functools.lru_cache(maxsize=4)
def _flags_for(cc: str) -> tuple[str, ...]:
    try:
        version = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        version = ""
    return GCC_FLAGS if "Free Software Foundation" in version else DEFAULT_FLAGS


def default_flags() -> tuple[str, ...]:
    """The compiler's flags: :data:`GCC_FLAGS` for gcc, else :data:`DEFAULT_FLAGS`."""
    cc = compiler()
    return _flags_for(cc) if cc else DEFAULT_FLAGS


def library_path(fn: ca.Function, flags: tuple[str, ...] | None = None) -> Path:
    """Where ``fn``'s compiled library is cached: keyed by its serialisation (so by its
    structure and every constant in it), the flags and the CasADi version."""
    flags = default_flags() if flags is None else flags
    key = hashlib.sha256((fn.serialize() + " ".join(flags) + ca.__version__).encode()).hexdigest()[:20]
    return cache_dir() / f"{fn.name()}_{key}.so"


def compile_functions(fns: list[ca.Function], *, flags: tuple[str, ...] | None = None,
                      verbose: int = 0) -> list[ca.Function]:
    """Each of ``fns`` compiled to C and loaded with ``casadi.external``; the ones not
    cached yet are compiled at the same time, one compiler process each.

    ``verbose``: 0 prints nothing; 1 (or True) one short line when a library is built;
    2 also the compiler's flags and the cache folder before it starts.

    Raises ReachGraspError when there is no C compiler or a compile fails; callers
    that can run uncompiled catch it and fall back to the functions themselves.
    """
    cc = compiler()
    if cc is None:
        raise ReachGraspError("no C compiler found (set $CC); run uncompiled (--no-compile)")
    flags = _flags_for(cc) if flags is None else flags
    libs = [library_path(fn, flags) for fn in fns]
    todo = [(fn, lib) for fn, lib in zip(fns, libs) if not lib.is_file()]
    if todo:
        directory = cache_dir()
        directory.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        what = ", ".join(fn.name() for fn, _ in todo)
        if verbose >= 2:
            print(f"compiling {what} to C with {' '.join(flags)}: once for this structure, cached in "
                  f"{directory} ...", file=sys.stderr, flush=True)
        bar = progress_bar(len(todo), "compiling", quiet=not verbose, unit="library")
        with tempfile.TemporaryDirectory(dir=directory) as tmp:
            running = []
            for fn, lib in todo:
                c_file = f"{fn.name()}.c"
                gen = ca.CodeGenerator(c_file)
                gen.add(fn)
                gen.generate(tmp + os.sep)
                tmp_lib = Path(tmp, lib.name)
                cmd = [cc, *flags, "-fPIC", "-shared", str(Path(tmp, c_file)), "-o", str(tmp_lib), "-lm"]
                # The compiler's messages go to a file, not a pipe that could fill while
                # the bar below polls.
                err = open(Path(tmp, f"{fn.name()}.err"), "w+")
                running.append((fn, lib, tmp_lib, err, subprocess.Popen(
                    cmd, stdout=subprocess.DEVNULL, stderr=err, text=True)))
            try:
                while bar is not None and any(proc.poll() is None for *_, proc in running):
                    bar.update(sum(proc.poll() is not None for *_, proc in running) - bar.n)
                    time.sleep(0.25)  # the bar's clock shows the compile's time so far
                for fn, lib, tmp_lib, err, proc in running:
                    proc.wait()
                    if proc.returncode != 0:
                        err.seek(0)
                        raise ReachGraspError(f"compiling {fn.name()} failed:\n{err.read()[-2000:]}")
                    os.replace(tmp_lib, lib)  # atomic: a concurrent run sees all of it or nothing
            finally:
                if bar is not None:
                    bar.close()
                for *_, err, proc in running:
                    if proc.poll() is None:  # an error or Ctrl-C: no compiler left behind
                        proc.kill()
                        proc.wait()
                    err.close()
        if verbose >= 2:
            print(f"compiled in {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)
        elif verbose:  # a newcomer needs no flags: what was built, how long, that it is kept
            print(f"compiled {what} to C in {time.perf_counter() - t:.1f} s (once; cached)",
                  file=sys.stderr, flush=True)
    return [ca.external(fn.name(), str(lib)) for fn, lib in zip(fns, libs)]


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Hash of this package's source: a structure key includes it, so a changed
    controller or cost never loads a library built from the old code (read once
    per process)."""
    h = hashlib.sha256(ca.__version__.encode())
    package = Path(__file__).resolve().parents[1]
    for path in source_files():
        h.update(path.relative_to(package).as_posix().encode() + path.read_bytes())
    return h.hexdigest()


def source_files() -> list[Path]:
    """The package's Python files, every stage's: the model's kinematics and SSVs shape the
    compiled step as much as the controller does."""
    return sorted(Path(__file__).resolve().parents[1].rglob("*.py"))


def compiled_by_structure(key: str, build: Callable[[], list[ca.Function]], *,
                          flags: tuple[str, ...] | None = None,
                          verbose: int = 0) -> tuple[list[ca.Function], bool]:
    """The functions ``build()`` returns, compiled; and whether they came straight from
    the cache. ``key`` names everything the functions depend on (see
    ``ReachGraph.structure_key``): when it was compiled before, the libraries are
    loaded without calling ``build``, which saves constructing and serialising them.
    """
    flags = default_flags() if flags is None else flags
    index = cache_dir() / f"structure_{hashlib.sha256((key + ' '.join(flags)).encode()).hexdigest()[:20]}.json"
    try:
        entries = json.loads(index.read_text())
        libs = [(e["name"], cache_dir() / e["library"]) for e in entries]
        if all(lib.is_file() for _, lib in libs):
            return [ca.external(name, str(lib)) for name, lib in libs], True
    except (OSError, ValueError, KeyError, TypeError, RuntimeError):
        pass  # not compiled yet, or an unreadable index: build and compile
    fns = build()
    compiled = compile_functions(fns, flags=flags, verbose=verbose)
    try:
        atomic_write(index, json.dumps([{"name": fn.name(), "library": library_path(fn, flags).name}
                                        for fn in fns]))
    except (OSError, ReachGraspError):
        pass  # a read-only cache: the next build serialises again to find the libraries
    return compiled, False


def compile_function(fn: ca.Function, *, flags: tuple[str, ...] | None = None,
                     verbose: int = 0) -> ca.Function:
    """``fn`` compiled to C (:func:`compile_functions`)."""
    return compile_functions([fn], flags=flags, verbose=verbose)[0]


class NumericFunction:
    """A CasADi Function called on numpy arrays through its FunctionBuffer.

    ``Function.__call__`` converts every input to a DM and allocates a DM per output,
    and numpy converts those element by element: on the basket that was 0.5 ms of a
    5 ms rollout, and 1.3 ms of the verdict's 3 ms (its D is 214 × 101). Here the
    inputs' own memory is read and the outputs are written straight into new numpy
    arrays (Fortran order, the Function's shapes). Each thread gets its own buffer: a
    FunctionBuffer holds one set of work vectors. Only for dense inputs and outputs.
    """

    def __init__(self, fn: ca.Function) -> None:
        sparsities = [fn.sparsity_in(i) for i in range(fn.n_in())] + \
                     [fn.sparsity_out(i) for i in range(fn.n_out())]
        if not all(s.is_dense() for s in sparsities):
            raise ValueError(f"{fn.name()}: a NumericFunction needs dense inputs and outputs")
        self.function = fn
        self._sizes_in = [fn.numel_in(i) for i in range(fn.n_in())]
        self._shapes_out = [fn.sparsity_out(i).shape for i in range(fn.n_out())]
        self._local = threading.local()

    def __call__(self, *args) -> list[np.ndarray]:
        local = self._local
        if not hasattr(local, "buffer"):
            local.buffer, local.evaluate = self.function.buffer()
        buffer = local.buffer
        if len(args) != len(self._sizes_in):
            raise TypeError(f"{self.function.name()} takes {len(self._sizes_in)} inputs, got {len(args)}")
        held = []  # the flat inputs stay alive until the call returns
        for i, (a, size) in enumerate(zip(args, self._sizes_in)):
            flat = np.asarray(a, dtype=float).reshape(-1, order="F")
            if flat.size != size:
                raise ValueError(f"{self.function.name()} input {i}: {size} numbers expected, got {flat.size}")
            if not flat.flags.c_contiguous:
                flat = flat.copy()
            held.append(flat)
            buffer.set_arg(i, memoryview(flat))
        outputs = []
        for i, shape in enumerate(self._shapes_out):
            out = np.empty(shape, order="F")
            buffer.set_res(i, memoryview(out.reshape(-1, order="F")))
            outputs.append(out)
        local.evaluate()
        if buffer.ret() != 0:
            raise RuntimeError(f"{self.function.name()} failed to evaluate (return code {buffer.ret()})")
        return outputs
