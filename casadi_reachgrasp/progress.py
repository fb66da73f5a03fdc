"""Progress bars on a terminal (tqdm), for long work: map learning, compiles, map seeds.

A bar appears only when stderr is a terminal and the caller is not quiet; in a
log or a pipe the callers print their few plain lines instead (or nothing).
"""

from __future__ import annotations

import shutil
import sys


def progress_bar(total: int | None, description: str, *, quiet: bool = False, unit: str = "it"):
    """A tqdm bar on stderr, or None when quiet or stderr is not a terminal."""
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    # A terminal that reports no size (a bare pseudo-terminal) gets 80 × 24: with 0 rows
    # tqdm would hide the bar.
    columns, rows = shutil.get_terminal_size((80, 24))
    return tqdm(total=total, desc=description, unit=unit, file=sys.stderr, leave=False,
                ncols=columns if columns > 0 else 80, nrows=rows if rows > 0 else 24)
