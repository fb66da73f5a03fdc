"""Compile CasADi Functions to C once and cache the shared library.

CasADi's virtual machine interprets SX instructions; generated C is several
times faster. A function is keyed by the hash of its serialisation, so a
changed graph recompiles and an unchanged one loads in milliseconds.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

from .exceptions import ReachGraspError

DEFAULT_FLAGS = ("-O2", "-march=native")


def cache_dir() -> Path:
    """Where compiled functions live: ``$REACHGRASP_CACHE`` or ``~/.cache/casadi_reachgrasp``."""
    root = os.environ.get("REACHGRASP_CACHE")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "casadi_reachgrasp"


def compiler() -> str | None:
    """The C compiler to use (``$CC``, else cc/gcc/clang on PATH), or None."""
    for name in filter(None, (os.environ.get("CC"), "cc", "gcc", "clang")):
        path = shutil.which(name)
        if path:
            return path
    return None


def compile_function(fn: ca.Function, *, flags: tuple[str, ...] = DEFAULT_FLAGS,
                     verbose: bool = False) -> ca.Function:
    """Return ``fn`` compiled to C and loaded with ``casadi.external``.

    Raises ReachGraspError when there is no C compiler; callers that can run
    uncompiled catch it and fall back to ``fn`` itself.
    """
    cc = compiler()
    if cc is None:
        raise ReachGraspError("no C compiler found (set $CC); run with compile=False")
    key = hashlib.sha256((fn.serialize() + " ".join(flags) + ca.__version__).encode()).hexdigest()[:20]
    directory = cache_dir()
    lib = directory / f"{fn.name()}_{key}.so"
    if not lib.is_file():
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=directory) as tmp:
            c_file = f"{fn.name()}.c"
            gen = ca.CodeGenerator(c_file)
            gen.add(fn)
            gen.generate(tmp + os.sep)
            tmp_lib = Path(tmp, lib.name)
            cmd = [cc, *flags, "-fPIC", "-shared", str(Path(tmp, c_file)), "-o", str(tmp_lib), "-lm"]
            if verbose:
                print(f"compiling {fn.name()} ({fn.n_instructions()} instructions) ...",
                      file=sys.stderr, flush=True)
            done = subprocess.run(cmd, capture_output=True, text=True)
            if done.returncode != 0:
                raise ReachGraspError(f"compiling {fn.name()} failed:\n{done.stderr[-2000:]}")
            os.replace(tmp_lib, lib)  # atomic: a concurrent run sees all of it or nothing
    return ca.external(fn.name(), str(lib))
