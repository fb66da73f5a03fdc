"""What both solvers share: the evaluation cache, the start, the stopping rule and the finish.

:func:`finish_solution` turns the best iterate into a :class:`~solvers.solution.Solution`:
converged only if the solver met its criterion and the verdict finds nothing wrong.
"""
from __future__ import annotations

import time

import numpy as np

from ..exceptions import require
from ..reach.graph import Evaluation, ReachGraph
from .solution import Solution, grasp_report
from .verdict import acceptance, safety_failures

SAFE_FALLBACK_TRIES = 20  # iterates, cheapest first, tried for a safe one when the best is not


def finish_solution(graph: ReachGraph, solver: str, iterates: list[tuple[int, float, np.ndarray]],
            history: list[dict[str, float]], converged: bool, reason: str, iterations: int,
            solve_s: float, stats: dict | None = None, hand_history: list | None = None,
            evaluations: EvaluationCache | None = None, x_history: list | None = None) -> Solution:
    """The Solution of the best iterate: converged only if the solver met its criterion
    and :func:`acceptance` finds nothing wrong with the motion.

    ``iterates``: (iteration, cost, attractors), the best first. When the best motion is
    unsafe (:func:`safety_failures`), the cheapest of the next ones that is safe is
    exported instead, so that a failed run never hands on a motion that breaks a
    limit, moves the feet or penetrates; the verdict still names what the best broke.
    """
    t_verdict = time.perf_counter()
    evaluations = evaluations or EvaluationCache(graph)
    iteration, _, x_best = iterates[0]
    outcome = evaluations.at(x_best).outcome()  # (Q, X, hand, D, c, held): at most one rollout
    unsafe = safety_failures(graph, outcome[0], outcome[3], outcome[5])
    if unsafe:
        for k, _, x in iterates[1:SAFE_FALLBACK_TRIES + 1]:
            outcome_k = evaluations.at(x).outcome()
            if not safety_failures(graph, outcome_k[0], outcome_k[3], outcome_k[5]):
                reason = (f"{reason}; the cheapest iterate ({iteration}) is unsafe ("
                          + "; ".join(unsafe) + f"): iteration {k}, the cheapest safe one, "
                          "is exported")
                converged, x_best, iteration, outcome = False, x, k, outcome_k
                break
    Q, X, hand, D, c, held = outcome
    values = graph.values_of_terms(c)
    grasp = grasp_report(graph, Q[:, -1]) if graph.placed_map is not None else {}
    failures = acceptance(graph, Q, grasp, D, held)
    if failures:
        converged = False
        reason = f"{reason}; but " + "; ".join(failures)
    # The solve's time includes its verdict: a caller waits for it too.
    timings = {"build_s": graph.build_s, "compile_s": graph.compile_s,
               "solve_s": solve_s + time.perf_counter() - t_verdict}
    d_min = closest = None
    if D.size:
        pair, step = np.unravel_index(int(np.argmin(D)), D.shape)
        d_min = float(D[pair, step])
        closest = f"{graph.collision.pair_names()[pair]} at step {step}"
    stats = {**(stats or {}), "rollouts": evaluations.rollouts, "gradients": evaluations.gradients}
    return Solution(solver, converged, reason, iterations, history, graph.attractors_of(x_best),
                    Q, X, hand, values.values, values.total, timings, stats, d_min, closest,
                    hand_history or [], grasp, iteration, x_best, graph.stance_report(x_best),
                    x_history=x_history or [])


def start_point(graph: ReachGraph, x0: np.ndarray | None) -> np.ndarray:
    """The initial decision: ``x0`` (checked: the graph's shape, finite; attractors alone
    keep the stance where it is) or the graph's own."""
    if x0 is None:
        return np.array(graph.x0, dtype=float)
    x = np.asarray(x0, dtype=float)
    if graph.stance_term is not None and x.shape == graph.attractors_of(graph.x0).shape:
        x = graph.decision(x)
    require(x.shape == graph.x0.shape and np.isfinite(x).all(),
            f"x0 must be a finite {graph.x0.shape[0]} × {graph.x0.shape[1]} array of attractors; "
            f"got shape {x.shape}")
    return x.copy()


def stalled(totals: list[float], window: int, rtol: float) -> bool:
    """The stopping rule both solvers share: the best of ``totals`` (one cost per
    iteration, inf where an iterate does not count) improved on the best before the
    last ``window`` iterations by less than ``rtol`` (relative)."""
    if len(totals) <= window:
        return False
    old, best = min(totals[:-window]), min(totals)
    return bool(np.isfinite(old)) and old - best <= rtol * abs(old)


def stall_reason(rtol: float, window: int) -> str:
    return f"cost improved less than {rtol:g} (relative) in {window} iterations"


class EvaluationCache:
    """The graph's evaluations of one solve (:meth:`ReachGraph.evaluate`), the last few
    kept by decision: the cost, the gradient and the verdict asked for at the same x
    share its one rollout. IPOPT asks for C at a trial point, then ∇C there, and its
    iteration callback wants the terms and the final hand; RPROP's last iterate needs
    no gradient; the verdict of an iterate kept here needs no rollout of its own."""

    KEEP = 8

    def __init__(self, graph: ReachGraph) -> None:
        self.graph = graph
        self.shape = graph.x0.shape
        self.kept: dict[bytes, Evaluation] = {}
        self.rollouts = self.gradients = 0  # what the solve cost: Solution.solver_stats

    def at(self, x: np.ndarray) -> Evaluation:
        key = np.asarray(x, float).tobytes()
        evaluation = self.kept.pop(key, None)
        if evaluation is None:
            evaluation = self.graph.evaluate(x)
            self.rollouts += 1
        self.kept[key] = evaluation  # the most recently used last
        while len(self.kept) > self.KEEP:
            self.kept.pop(next(iter(self.kept)))
        return evaluation

    def cost_first(self, x: np.ndarray) -> tuple:
        """``(C, dC/dx, c, hand_T)``, dC/dx a callable: the sweep runs when it is called.
        (Split, the gradient costs 7 % more than ``graph.cost_grad``'s fused one.)"""
        evaluation = self.at(x)
        return evaluation.C, lambda: self.gradient(evaluation), evaluation.c, evaluation.hand_T

    def gradient(self, evaluation: Evaluation) -> np.ndarray:
        self.gradients += not evaluation.swept
        return evaluation.gradient()

    def cost(self, x_vec: np.ndarray) -> float:
        return self.at(x_vec.reshape(self.shape, order="F")).C

    def everything(self, x_vec: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(C, dC/dx* as a flat vector, the unweighted terms, the final hand pose)."""
        evaluation = self.at(x_vec.reshape(self.shape, order="F"))
        return evaluation.C, self.gradient(evaluation).ravel(order="F"), evaluation.c, evaluation.hand_T
