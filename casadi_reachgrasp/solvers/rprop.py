"""RPROP (iRprop+, the paper's solver) on the attractors (docs/design.md §7).

Each coordinate has its own step, grown while the gradient's sign holds and shrunk
when it flips; the solve stops when the cost stalls.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..exceptions import require
from ..reach.graph import ReachGraph
from .iterates import EvaluationCache, finish_solution, stall_reason, stalled, start_point
from .options import RpropOptions
from .solution import IterationCallback, Solution


@dataclass
class RpropState:
    """iRprop+'s memory between iterations (Igel & Hüsken 2000): per coordinate the step Δ,
    the last gradient and step, and the last cost. :meth:`update` is one iteration."""

    delta: np.ndarray
    g_prev: np.ndarray
    step_prev: np.ndarray
    eta_plus: float = 1.2
    eta_minus: float = 0.5
    max_step: float = 0.1
    bounds: tuple[np.ndarray, np.ndarray] | None = None
    C_prev: float = np.inf

    @classmethod
    def start(cls, x: np.ndarray, initial_step: float, **options) -> "RpropState":
        return cls(np.full_like(x, initial_step), np.zeros_like(x), np.zeros_like(x), **options)

    def update(self, x: np.ndarray, C: float, g: np.ndarray) -> np.ndarray:
        """The next x from x, its cost C and gradient g. Δ grows by η⁺ while a coordinate's
        gradient keeps its sign and shrinks by η⁻ when it flips; on a flip that raised the
        cost the last step is taken back. The result is projected onto ``bounds``."""
        sign = np.sign(g) * np.sign(self.g_prev)  # not g * g_prev: that overflows on a diverging rollout
        grow, shrink = sign > 0, sign < 0
        self.delta[grow] = np.minimum(self.delta[grow] * self.eta_plus, self.max_step)
        self.delta[shrink] = self.delta[shrink] * self.eta_minus
        step = -np.sign(g) * self.delta
        if C > self.C_prev:  # iRprop+: undo the flipped coordinates' last step
            step[shrink] = -self.step_prev[shrink]
        else:
            step[shrink] = 0.0
        x = x + step
        if self.bounds is not None:  # projected onto the box (the free stance's)
            x = np.clip(x, *self.bounds)
        self.g_prev, self.step_prev, self.C_prev = np.where(shrink, 0.0, g), step, C
        return x


@dataclass
class RpropRun:
    """What :func:`rprop` did: every finite iterate as (iteration, cost, x, extras), the
    cheapest first, the per-iteration history (terms and "total"), why it stopped."""

    iterates: list[tuple[int, float, np.ndarray, tuple]]
    history: list[dict[str, float]]
    converged: bool
    reason: str
    iterations: int
    step_sizes: np.ndarray | None = None  # Δ when it stopped


def rprop(cost_grad: Callable[[np.ndarray], tuple], x: np.ndarray, term_names: list[str],
          options: RpropOptions = RpropOptions(), *, bounds: tuple[np.ndarray, np.ndarray] | None = None,
          callback: IterationCallback | None = None,
          cost_first: Callable[[np.ndarray], tuple] | None = None) -> RpropRun:
    """iRprop+ (Igel & Hüsken 2000) on ``x``, given ``cost_grad: x -> (C, dC/dx, c, *extras)``
    (c: the unweighted terms, in ``term_names`` order). ``cost_first``, if given, is
    used instead where an iterate may be the last: the same, with dC/dx a callable that
    is called only if the iteration goes on. The loop of :func:`solve_rprop`,
    also run by the tracker (:mod:`.tracking`) on its own functions."""
    o = options
    max_iter, initial_step, step_tol, cost_rtol, window = o.max_iter, o.initial_step, o.step_tol, o.cost_rtol, o.window
    if isinstance(initial_step, np.ndarray):  # per coordinate (a warm start's carried Δ)
        require(initial_step.shape == np.shape(x),
                f"initial_step must be a positive number or a positive array of x's shape "
                f"{np.shape(x)}; got an array of shape {initial_step.shape}")
    if bounds is not None:
        x = np.clip(x, *bounds)
    state = RpropState.start(x, initial_step, eta_plus=o.eta_plus, eta_minus=o.eta_minus,
                             max_step=o.max_step, bounds=bounds)
    iterates: list[tuple[int, float, np.ndarray, tuple]] = []
    history: list[dict[str, float]] = []
    reason, converged = f"reached the iteration cap ({max_iter})", False
    it = 0
    for it in range(1, max_iter + 1):
        # Where this iterate may be the last (the cap, or the stall rule could fire whatever
        # its cost), price it first and sweep back only if the iteration goes on.
        last = cost_first is not None and (it == max_iter or stalled(
            [h["total"] for h in history] + [np.inf], window, cost_rtol))
        C, g, c, *extras = (cost_first if last else cost_grad)(x)
        C = np.asarray(C, dtype=float).item()
        values = dict(zip(term_names, np.array(c).ravel().tolist()))
        history.append({**values, "total": C})
        if callback:
            callback(it, C, values)
        if not np.isfinite(C):
            reason = f"the cost is not finite at iteration {it}"
            break
        iterates.append((it, C, x.copy(), tuple(extras)))
        if stalled([h["total"] for h in history], window, cost_rtol):
            reason, converged = stall_reason(cost_rtol, window), True
            break  # before the gradient: the last iterate needs none
        if it == max_iter:
            break
        g = np.array(g() if last else g)
        if not np.isfinite(g).all():
            reason = f"the gradient is not finite at iteration {it}"
            break
        x = state.update(x, C, g)
        if state.delta.max() < step_tol:
            reason, converged = f"every step below {step_tol:g}", True
            break
    iterates.sort(key=lambda item: item[1])
    return RpropRun(iterates, history, converged, reason, it, state.delta.copy())


def solve_rprop(graph: ReachGraph, options: RpropOptions = RpropOptions(), *,
                callback: IterationCallback | None = None, x0: np.ndarray | None = None) -> Solution:
    """iRprop+ on the attractors (and a free stance), from ``x0`` or the graph's own start.

    Per coordinate: the step Δ grows by η⁺ while the gradient keeps its sign
    and shrinks by η⁻ when it flips; on a flip that raised the cost the last
    step is taken back. Stops when every Δ < ``step_tol`` [task units], when
    the best cost improved by less than ``cost_rtol`` (relative) over
    ``window`` iterations, or at ``max_iter`` (:class:`~.options.RpropOptions`).
    """
    t0 = time.perf_counter()
    start = start_point(graph, x0)
    evaluations = EvaluationCache(graph)

    view = graph.nlp()

    def cost_grad(x: np.ndarray) -> tuple:  # the fused rollout and sweep, counted
        evaluations.rollouts += 1
        evaluations.gradients += 1
        return view.f_grad(x)

    run = rprop(cost_grad, start, view.term_names, options, bounds=view.bounds,
                callback=callback, cost_first=evaluations.cost_first)
    iterates = [(it, C, x) for it, C, x, _ in run.iterates]
    if not iterates:  # the first cost was not finite
        iterates = [(1, np.inf, start)]
    # The final hand at every iteration, in iteration order (cost_grad's fourth output).
    by_iteration = sorted(run.iterates, key=lambda item: item[0])
    hand_history = [np.array(extras[0]).ravel().tolist() for *_, extras in by_iteration]
    solution = finish_solution(graph, "rprop", iterates, run.history, run.converged, run.reason,
                       run.iterations, time.perf_counter() - t0, hand_history=hand_history,
                       evaluations=evaluations, x_history=[x for _, _, x, _ in by_iteration])
    solution.step_sizes = run.step_sizes
    return solution
