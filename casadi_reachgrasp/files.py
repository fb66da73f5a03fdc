"""Files written completely or not at all, and the cache folder of compiled and fitted data.

Every output (CSV, JSON, NPZ, PNG, GIF, HTML, a compiled library) goes through
:func:`atomic_write`: a temporary file in the target's folder, renamed over the
target once it is complete, so that a crash or Ctrl-C never leaves half a file.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .exceptions import OutputPathError


def check_writable(path: str | os.PathLike) -> Path:
    """Raise OutputPathError now, before any work, if ``path`` cannot be written.

    The test creates and removes a file in the target folder: ``os.access``
    says yes to root even under /sys or /proc, where writing fails.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{path} is a directory; give a file name such as {path / 'out.csv'}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputPathError(f"cannot write {path}: folder {parent} does not exist; create it first")
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=".probe")
    except OSError as err:
        raise OutputPathError(f"cannot write {path}: {err.strerror or err} in {parent}; "
                              "choose another path") from err
    os.close(fd)
    os.unlink(probe)
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, data: str | bytes) -> None:
    """Write to a temporary file in the same folder, then rename over ``path``.

    The file gets the mode a plain ``open`` would give (0666 less the umask),
    not the temporary file's 0600.
    """
    path = check_writable(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, mode) as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def cache_dir() -> Path:
    """Where compiled functions live: ``$REACHGRASP_CACHE`` or ``~/.cache/casadi_reachgrasp``."""
    root = os.environ.get("REACHGRASP_CACHE")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "casadi_reachgrasp"
