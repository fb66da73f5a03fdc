"""IPOPT on the attractors (docs/design.md §7), through CasADi's ``nlpsol`` with callbacks.

The cost and its exact gradient come from the graph's :class:`~reach.graph.ReachGraph`
NLP view; IPOPT approximates the Hessian with L-BFGS. The stance's feet and the
final attractor's scale make the problem better conditioned.
"""
from __future__ import annotations

import time
from collections.abc import Callable

import casadi as ca
import numpy as np

from ..exceptions import require
from ..reach.graph import ReachGraph
from .interrupts import casadi_interrupt_warning_dropped, interrupts_noted
from .iterates import EvaluationCache, finish_solution, stall_reason, stalled, start_point
from .options import IpoptOptions
from .solution import IterationCallback, Solution

FEASIBLE_VIOLATION = 1e-4  # IPOPT's default constr_viol_tol


class _IterationRecorder(ca.Callback):
    """IPOPT iteration callback: keeps every iterate's x and reports progress;
    ``on_iterate`` returning True stops IPOPT (User_Requested_Stop)."""

    def __init__(self, nx: int, ng: int,
                 on_iterate: Callable[[np.ndarray, np.ndarray], bool]) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.on_iterate = nx, ng, on_iterate
        self.construct("ipopt_iterations", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        g = np.array(arg[ca.nlpsol_out().index("g")]).ravel() if self.ng else np.zeros(0)
        return [1 if self.on_iterate(np.array(arg[0]).ravel(), g) else 0]


class _CostCallback(ca.Callback):
    """C(x*) for nlpsol, with the graph's adjoint-sweep gradient as its Jacobian.

    nlpsol would otherwise differentiate the cost graph itself (the slower
    whole-graph reverse mode, and never the compiled code).
    """

    def __init__(self, evaluations: EvaluationCache) -> None:
        ca.Callback.__init__(self)
        self.evaluations = evaluations
        self.nx = int(np.prod(evaluations.shape))
        self.gradient = None
        self.construct("reach_cost", {"enable_fd": False})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.nx, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.scalar()

    def eval(self, arg):
        return [self.evaluations.cost(np.array(arg[0]).ravel())]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self.gradient = _CostGradient(name, self.evaluations, inames, onames)  # kept alive here
        return self.gradient


class _CostGradient(ca.Callback):
    """(x*, C) -> dC/dx* (a row), from :class:`EvaluationCache`."""

    def __init__(self, name: str, evaluations: EvaluationCache, inames, onames) -> None:
        ca.Callback.__init__(self)
        self.evaluations = evaluations
        self.nx = int(np.prod(evaluations.shape))
        self.names = list(inames), list(onames)
        self.construct(name, {"enable_fd": False})

    def get_n_in(self):
        return 2

    def get_name_in(self, i):
        return self.names[0][i]

    def get_name_out(self, i):
        return self.names[1][i]

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.nx, 1) if i == 0 else ca.Sparsity.scalar()

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, self.nx)

    def eval(self, arg):
        return [self.evaluations.everything(np.array(arg[0]).ravel())[1][None, :]]


def solve_ipopt(graph: ReachGraph, options: IpoptOptions = IpoptOptions(), *,
                callback: IterationCallback | None = None, x0: np.ndarray | None = None) -> Solution:
    """IPOPT through ``casadi.nlpsol``: exact gradients, limited-memory Hessian.

    With ``hard_collisions`` every SSV distance at every step must be ≥ 0;
    with ``hard_map`` the final hand must lie within the map term's tolerance
    of its nearest map grasp. The SSV penalties make the cost stiff, so L-BFGS rarely meets a tight
    dual-infeasibility ``tol``; IPOPT's "acceptable" exit is therefore set to
    fire when the objective changes by less than ``obj_change_rtol``
    (relative) for 10 iterations, and reports Solved_To_Acceptable_Level.
    L-BFGS on these costs also creeps: it can gain a fraction of a percent per
    iteration for a hundred iterations. So IPOPT also stops on RPROP's rule (the best
    feasible cost improved less than ``cost_rtol`` over ``window`` iterations) and
    returns that best iterate. A 30-pair L-BFGS memory was the most robust on the reference problems.
    ``trust_box`` bounds the attractors to ±(metres, radians) around the
    initial ones: far outside, the controller leaves its workspace and the
    cost is not informative. IPOPT sees the final attractor's coordinates divided by
    ``final_attractor_scale`` (see :data:`~.options.FINAL_ATTRACTOR_SCALE`); ``options.options``
    are passed to nlpsol as they are (:class:`~.options.IpoptOptions`).
    """
    o = options
    max_iter, tol, obj_change_rtol, cost_rtol, window = o.max_iter, o.tol, o.obj_change_rtol, o.cost_rtol, o.window
    hard_collisions, hard_map, trust_box = o.hard_collisions, o.hard_map, o.trust_box
    # IPOPT differentiates a hard constraint through CasADi's graph of the motion; the
    # compiled step and verdict are external code without those derivatives.
    require(not ((hard_collisions or hard_map) and graph.compiled),
            "hard constraints (hard_collisions, hard_map; --hard-collisions, --hard-map) need the "
            "uncompiled graph: build it with compile=False (--no-compile)")
    t0 = time.perf_counter()
    shape = graph.x0.shape
    scale = np.ones(shape)
    scale[:, graph.problem.attractor_config.attractors - 1] = o.final_attractor_scale
    scale_vec = scale.ravel(order="F")
    z_sym = ca.MX.sym("z", int(np.prod(shape)))  # IPOPT's variable: x = scale ⊙ z
    x_sym = z_sym * ca.DM(scale_vec)
    A = ca.reshape(x_sym, *shape)
    evaluations = EvaluationCache(graph)
    cost = _CostCallback(evaluations)
    view = graph.nlp(hard_collisions=hard_collisions, hard_map=hard_map)
    nlp = {"x": z_sym, "f": cost(x_sym)}
    if view.g is not None:
        nlp["g"] = view.g(A)
    ng = nlp["g"].numel() if "g" in nlp else 0
    history: list[dict[str, float]] = []
    hand_history: list[list[float]] = []
    iterates: list[np.ndarray] = []

    violations: list[float] = []
    feasible_costs: list[float] = []
    stall = [False]

    def on_iterate(z_vec: np.ndarray, g: np.ndarray) -> bool:
        x_vec = z_vec * scale_vec
        x_mat = x_vec.reshape(shape, order="F")
        violations.append(float(np.max(-g, initial=0.0)))  # every g must be ≥ 0
        evaluation = evaluations.at(x_mat)
        c, hand = evaluation.c, evaluation.hand_T
        values = dict(zip(graph.term_names, c.tolist()))
        total = float(graph.weights @ c)
        iterates.append(x_mat)
        history.append({**values, "total": total})
        hand_history.append(hand.tolist())
        counts = violations[-1] <= FEASIBLE_VIOLATION and np.isfinite(total)
        feasible_costs.append(total if counts else np.inf)
        if callback:
            callback(len(history), total, values)
        stall[0] = stalled(feasible_costs, window, cost_rtol)
        return stall[0]

    recorder = _IterationRecorder(x_sym.numel(), ng, on_iterate)
    opts = {"ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": max_iter,
            "ipopt.limited_memory_max_history": 30,
            # L-BFGS's initial Hessian σI with σ the mean of s'y/s's (IPOPT's default, the
            # smaller: long steps that backtrack) and y'y/s'y: on seven reference solves the
            # line search's extra rollouts fell from 152 to 30 and six took 15–41 % less
            # time, basket placement 2 16 % more; costs within 0.5 % (benchmarks/HISTORY.md).
            "ipopt.limited_memory_initialization": "scalar3",
            "ipopt.tol": tol, "ipopt.acceptable_tol": 1e3, "ipopt.acceptable_iter": 10,
            "ipopt.acceptable_obj_change_tol": obj_change_rtol,
            "ipopt.print_level": o.print_level, "print_time": False, "ipopt.sb": "yes",
            "iteration_callback": recorder}
    if not ng:
        # IPOPT tries a second-order correction after a rejected trial step whose
        # infeasibility did not fall; with bounds alone it is always 0, so each one is a
        # wasted rollout (13–17 of the 58–82 per reference solve; the same iterates).
        opts["ipopt.max_soc"] = 0
    opts.update(o.options or {})
    solver = ca.nlpsol("reach_ipopt", "ipopt", nlp, opts)
    start = start_point(graph, x0)
    box = np.repeat(np.array([trust_box[0]] * 3 + [trust_box[1]] * (shape[0] - 3))[:, None],
                    shape[1], axis=1)
    lower, upper = view.x0 - box, view.x0 + box
    if view.bounds is not None:
        lower, upper = np.maximum(lower, view.bounds[0]), np.minimum(upper, view.bounds[1])
    args = {"x0": np.clip(start, lower, upper).ravel(order="F") / scale_vec,
            "lbx": lower.ravel(order="F") / scale_vec, "ubx": upper.ravel(order="F") / scale_vec}
    if ng:
        args.update(lbg=0.0, ubg=np.inf)
    with interrupts_noted() as interrupted, casadi_interrupt_warning_dropped():
        sol = solver(**args)
    if interrupted[0]:
        raise KeyboardInterrupt
    stats = solver.stats()
    status = stats.get("return_status", "unknown")
    converged = bool(stats.get("success", False)) or stall[0]
    # The cheapest iterate that meets the hard constraints comes first, then the other
    # feasible ones by cost, then the infeasible ones, least infeasible first; IPOPT's
    # own answer leads when it converged.
    feasible = np.array(violations) <= FEASIBLE_VIOLATION
    order = sorted(range(len(iterates)), key=lambda k: (not feasible[k], history[k]["total"]
                                                        if feasible[k] else violations[k]))
    candidates = [(k + 1, history[k]["total"], iterates[k]) for k in order]
    if (converged and not stall[0]) or not candidates:
        x_sol = (np.array(sol["x"]).ravel() * scale_vec).reshape(shape, order="F")
        candidates.insert(0, (int(stats.get("iter_count", len(history))), float(sol["f"]), x_sol))
    reason = f"IPOPT: {stall_reason(cost_rtol, window) if stall[0] else status}"
    return finish_solution(graph, "ipopt", candidates, history, converged, reason,
                   int(stats.get("iter_count", len(history))), time.perf_counter() - t0,
                   {"return_status": status}, hand_history, evaluations, iterates)
