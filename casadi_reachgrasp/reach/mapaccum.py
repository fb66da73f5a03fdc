"""Long chains of one step as nested ``mapaccum`` blocks: the graph holds one copy of the
step however long the motion, and each level stays small for CasADi's code generator.
"""
from __future__ import annotations

import casadi as ca

MAPACCUM_BASE = 10  # calls per block of :func:`nested_mapaccum` (at T = 100: two levels)


def nested_mapaccum(f: ca.Function, name: str, N: int, n_accum: int, *, reverse: bool = False,
                    base: int = MAPACCUM_BASE) -> ca.Function:
    """``f.mapaccum(name, N, n_accum)``: N calls of f, its first ``n_accum`` outputs fed
    back as its first ``n_accum`` inputs, nested as CasADi nests them: N = Σ d_k base^k
    is d_k calls of a block of base^k calls, so that the graph stays small. With
    ``reverse``, the calls run from the last column to the first (a backward sweep),
    column t of every input and output still being step t's: nothing is reversed.

    CasADi's own decomposition also builds the block one level above the largest it
    calls, and a block's build costs in proportion to its stacked outputs: at N = 100
    that unused block (1000 steps in blocks of 10: 47–49 ms a sweep, which every new
    process pays; 256 in blocks of 4) was most of a sweep's build. Without it, blocks
    of 10 build faster than blocks of 4, and run as fast or faster: each level of
    nesting copies the tape once more."""
    chain, block = [], f
    while N:
        chain += [block] * (N % base)
        N //= base
        if N:
            block = _chained(f, f"{block.name()}_acc{base}", [block] * base, n_accum, reverse)
    return _chained(f, name, chain, n_accum, reverse)


def _chained(f: ca.Function, name: str, calls: list[ca.Function], n_accum: int, reverse: bool) -> ca.Function:
    """One function calling ``calls`` in turn (each a block of steps of f), threading the
    accumulators; each call's other inputs and its outputs are its columns."""
    start = state = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(n_accum)]
    inputs = [[ca.MX()] * len(calls) for _ in range(f.n_in())]
    outputs = [[ca.MX()] * len(calls) for _ in range(f.n_out())]
    for k in (reversed(range(len(calls))) if reverse else range(len(calls))):
        g = calls[k]
        args = state + [ca.MX.sym(f"{f.name_in(i)}_{k}", g.sparsity_in(i)) for i in range(n_accum, f.n_in())]
        # A lone block, and an MX wrapper of the step (the untaped one), are inlined:
        # each level of MX functions copies its outputs once more.
        inline = g.is_a("MXFunction") and (len(calls) == 1 or g is f)
        res = g.call(args, inline, False)
        for i in range(n_accum, f.n_in()):
            inputs[i][k] = args[i]
        for i, r in enumerate(res):
            outputs[i][k] = r
        # The state after a block: its last step's accumulators, in its first columns if reversed.
        state = [res[i][:, :f.size2_out(i)] if reverse else res[i][:, res[i].size2() - f.size2_out(i):]
                 for i in range(n_accum)]
    return ca.Function(name, start + [ca.horzcat(*x) for x in inputs[n_accum:]],
                       [ca.horzcat(*x) for x in outputs],
                       [f.name_in(i) for i in range(f.n_in())], [f.name_out(i) for i in range(f.n_out())])
