"""Ctrl-C during a solve: noted, so that the solver stops and hands back its best iterate.
"""
from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


@contextlib.contextmanager
def interrupts_noted() -> Iterator[list[bool]]:
    """Note every Ctrl-C while the block runs, and raise KeyboardInterrupt as usual.

    CasADi catches a KeyboardInterrupt raised inside IPOPT (in a callback, or
    from its own signal check) and returns User_Requested_Stop as if IPOPT had
    finished; the note lets the caller re-raise it instead of reporting the
    interrupted iterate as a result.
    """
    noted = [False]
    if threading.current_thread() is not threading.main_thread():
        yield noted  # signal handlers can only be set in the main thread
        return

    def handler(signum, frame):
        noted[0] = True
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield noted
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def casadi_interrupt_warning_dropped() -> Iterator[None]:
    """Hold back what C code writes to stderr while the block runs, then pass it on
    without CasADi's own "KeyboardInterruptException" warning: a Ctrl-C is
    reported once, by the command line."""
    import os
    import sys
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            held.seek(0)
            text = held.read().decode("utf-8", "replace")
            kept = [line for line in text.splitlines(keepends=True)
                    if "KeyboardInterruptException" not in line]
            if kept:
                sys.stderr.write("".join(kept))
                sys.stderr.flush()
