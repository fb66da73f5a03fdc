"""Observers of a solve: called once per iteration with (iteration, total cost, terms).

Either solver takes one as ``callback``; the command line's progress table is
:class:`IterationPrinter`.
"""
from __future__ import annotations

import sys
from typing import TextIO


class IterationPrinter:
    """Prints a table: the iteration, the total cost and each term's unweighted value.

    Terms are named in the header, cut to 12 characters; the header is printed with
    the first iteration, so that a solve that fails before it prints nothing."""

    def __init__(self, term_names: list[str], stream: TextIO | None = None) -> None:
        self.term_names = list(term_names)
        self.stream = stream
        self._header = False

    def __call__(self, iteration: int, cost: float, values: dict[str, float]) -> None:
        out = self.stream or sys.stdout
        if not self._header:
            print(f"{'iter':>5} {'cost':>11} " + " ".join(f"{n[:12]:>12}" for n in self.term_names),
                  file=out, flush=True)
            self._header = True
        print(f"{iteration:5d} {cost:11.5g} " + " ".join(f"{values[n]:12.4g}" for n in self.term_names),
              file=out, flush=True)
