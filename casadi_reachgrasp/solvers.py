"""Solvers of min_x* C(x*): RPROP (the paper's) and IPOPT (DESIGN §7).

Both take a :class:`ReachGraph`, minimise the same cost and return a
:class:`Solution` that says whether it converged and why it stopped, holds
the per-term cost at every iteration, the attractors, the motion and timings.
A failed run still returns its best iterate.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .costs import ExactTarget
from .exceptions import UnknownNameError, is_integer, is_number, require
from .problem import Evaluation, ReachGraph
from .scene import matrix_quaternion

IterationCallback = Callable[[int, float, dict[str, float]], None]


@dataclass
class Solution:
    """The outcome of one optimisation.

    Attributes:
        solver: "rprop" or "ipopt".
        converged: True when the solver met its criterion *and* the problem's
            acceptance checks (e.g. the exact target within tolerance).
        reason: why it stopped, in words.
        iterations: iterations run.
        history: per iteration, the unweighted term values and "total".
        attractors: the best attractors found (task dim × K).
        x: the best decision (the attractors, and a free stance's column).
        stance: with a free stance, where the robot stands
            (:meth:`ReachGraph.stance_report`); None otherwise.
        Q: joint trajectory (nq × (T+1)); X: task trajectory (task dim × (T+1));
        hand: the actual hand task values φ(q_t) (task dim × (T+1)).
        terms: unweighted term values at the solution; cost: weighted total.
        timings: build, compile and solve times [s].
        solver_stats: what the solve took: ``rollouts`` (forward evaluations of the
            motion, the verdict's included) and ``gradients`` (backward sweeps), and
            IPOPT's ``return_status``; a tracked reach's ticks (:class:`~.tracking.Tracker`).
        min_distance_m: the smallest SSV distance over the motion (None
            without collision pairs); closest_pair: its pair and step.
        hand_history: per iteration, the final hand position, grasp axis and
            approach direction (world, 9 values), so a plot can show the
            pregrasp travelling along a map.
        grasp: with a task map: the object pose, the final hand pose in the
            object frame, the nearest map grasp's index and the distance to it.
        iteration: the iteration (from 1) whose attractors these are: the
            cheapest, or the cheapest safe one when that is unsafe.
        step_sizes: RPROP's per-coordinate steps Δ when it stopped (x's shape; None
            from IPOPT): the local scale a replan from this solution starts with
            (:func:`solve_warm`).
        x_history: the decision at every iteration, as ``hand_history`` (so that a
            plot can show the posture at any iteration: paper Fig. 8).
    """

    solver: str
    converged: bool
    reason: str
    iterations: int
    history: list[dict[str, float]]
    attractors: np.ndarray
    Q: np.ndarray
    X: np.ndarray
    hand: np.ndarray
    terms: dict[str, float]
    cost: float
    timings: dict[str, float]
    solver_stats: dict = field(default_factory=dict)
    min_distance_m: float | None = None
    closest_pair: str | None = None
    hand_history: list[list[float]] = field(default_factory=list)
    grasp: dict = field(default_factory=dict)
    iteration: int = 0  # the iteration whose attractors these are
    x: np.ndarray | None = None
    stance: dict | None = None
    step_sizes: np.ndarray | None = None
    x_history: list[np.ndarray] = field(default_factory=list)


@contextlib.contextmanager
def _interrupts_noted() -> Iterator[list[bool]]:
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
def _casadi_interrupt_warning_dropped() -> Iterator[None]:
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


def grasp_report(graph: ReachGraph, q_T: np.ndarray) -> dict:
    """Where the final hand is relative to the mapped object, and its nearest map grasp."""
    term, pm = graph.map_term, graph.placed_map
    obj = graph.problem.scene[term.scene_object]
    p, R = (np.array(v) for v in graph.tree.frame_pose(graph.problem.robot.hand_frame)(q_T))
    e = np.array(graph.context.hand_embedding(q_T)).ravel()
    distance, index = pm.nearest(e)
    report = {"object": term.scene_object, "map": str(term.map_path),
              "object_position": obj.p.tolist(), "object_yaw": obj.yaw,
              "hand_position_in_object": (obj.R.T @ (p.ravel() - obj.p)).tolist(),
              "hand_quaternion_in_object": matrix_quaternion(obj.R.T @ R).tolist(),
              "map_index": index, "map_distance_m": distance,
              "map_grasp_position_in_object": pm.task_map.positions[index].tolist()}
    if pm.surface is not None:  # a continuous map: "on the map" is on its continuum
        distance, _, theta, index = pm.surface.project(e)
        report.update(map_distance_m=distance, map_index=index,
                      map_grasp_position_in_object=pm.task_map.positions[index].tolist(),
                      grasp_distance_m=report["map_distance_m"], map_parameters=theta.tolist())
    return report


FEET_TOL_M = 1e-3  # the largest drift of either foot over the motion that still counts as held
COM_TOL_M = 1e-3  # the same for the held centre-of-mass axes
JOINT_TOL_RAD = 1e-6  # how far past a limit counts as breaking it [rad or m]


def goal_failures(graph: ReachGraph, Q: np.ndarray, grasp: dict) -> list[str]:
    """The goal conditions of "converged" that the motion Q misses, in words with their
    figures: the exact target's or the map's tolerance."""
    failures = []
    if grasp and grasp["map_distance_m"] > graph.map_term.tolerance_m:
        failures.append(f"the object is out of reach: the final hand is "
                        f"{100 * grasp['map_distance_m']:.1f} cm from the nearest map grasp "
                        f"(tolerance {100 * graph.map_term.tolerance_m:.1f} cm); move it closer"
                        + ("" if graph.stance_term else " or let the robot step (stance=free)"))
    for term in graph.problem.costs.terms:
        if isinstance(term, ExactTarget):
            dp, _ = term.offsets(graph.context, Q[:, -1])
            err = float(np.linalg.norm(np.array(ca.evalf(dp)).ravel()))
            if err > term.tolerance_m:
                failures.append(f"the target is out of reach by {100 * err:.1f} cm: the hand ends "
                                f"that far from it (tolerance {100 * term.tolerance_m:.1f} cm); move "
                                "it closer, clear the way, raise the target weight"
                                + ("" if graph.stance_term else " or let the robot step (stance=free)"))
    return failures


def safety_failures(graph: ReachGraph, Q: np.ndarray, D: np.ndarray,
                    held: np.ndarray | None = None) -> list[str]:
    """The conditions that make the motion Q unsafe to run, in words with their figures:
    joints past their limits, feet or centre of mass that drift, SSV penetration
    (D: the SSV distances, pairs × steps; held: the held targets along Q, if known)."""
    failures = []
    robot = graph.problem.robot
    dt = graph.problem.dt
    over = np.maximum(Q[6:] - robot.upper[6:, None], robot.lower[6:, None] - Q[6:])
    if over.max() > JOINT_TOL_RAD:
        j, t = np.unravel_index(int(np.argmax(over)), over.shape)
        count = int(np.sum(over.max(axis=1) > JOINT_TOL_RAD))
        failures.append(f"{count} joint(s) leave their limits, most {robot.joint_names[j]} by "
                        f"{over[j, t]:.4f} rad at t = {t * dt:.2f} s")
    if held is None:  # [p_lf, R_lf, p_rf, R_rf, com] at every step
        held = np.array(graph.controller.held_targets.map(Q.shape[1])(Q))
    feet = max(float(np.linalg.norm(held[k:k + 3] - held[k:k + 3, :1], axis=0).max()) for k in (0, 12))
    com = float(np.linalg.norm(held[24:] - held[24:, :1], axis=0).max())
    if feet > FEET_TOL_M:
        failures.append(f"the feet drift {1000 * feet:.1f} mm (tolerance {1000 * FEET_TOL_M:g} mm)")
    if com > COM_TOL_M:
        failures.append(f"the centre of mass drifts {1000 * com:.1f} mm "
                        f"(tolerance {1000 * COM_TOL_M:g} mm)")
    # A pair whose capsules already overlap at the start while its meshes do not
    # (ReachGraph.start_allowance_m) penetrates only when it goes deeper than that.
    depth = -(D - graph.start_allowance_m[:, None]) if D.size else D
    if D.size and depth.max() > 1e-6:
        pair, step = np.unravel_index(int(np.argmax(depth)), D.shape)
        failures.append(f"swept-sphere volumes penetrate by {1000 * depth[pair, step]:.1f} mm "
                        f"({graph.collision.pair_names()[pair]} at step {step}): raise the "
                        "collision weight or move the obstacle")
    return failures


def acceptance(graph: ReachGraph, Q: np.ndarray, grasp: dict,
               D: np.ndarray, held: np.ndarray | None = None) -> list[str]:
    """Every condition of "converged" beyond the solver's own criterion that the motion
    Q breaks: :func:`goal_failures` and :func:`safety_failures`."""
    return goal_failures(graph, Q, grasp) + safety_failures(graph, Q, D, held)


# The terms that only price closeness to a limit or an obstacle: on a good motion they are
# a small part of the cost, since the descent moves away from what they price.
PENALTY_TERMS = {"joint_range": "the penalty near the joints' range ends: a joint ends pressed against its range",
                 "collision": "the collision penalty: swept-sphere volumes stay within the collision margin",
                 "swept_collision": "the swept-path penalty: the arm's path crosses an obstacle"}
PENALTY_SHARE = 0.5


def penalty_note(terms: dict[str, float], weights: dict[str, float], cost: float) -> str | None:
    """A warning when most of ``cost`` is one of :data:`PENALTY_TERMS` (``terms`` unweighted,
    ``weights`` by term name): the descent then stalled pressed against a limit or an
    obstacle, which the verdict allows (the motion is within its limits and clear), though
    a motion from another start is likely far cheaper. None otherwise."""
    if not np.isfinite(cost) or cost <= 0:
        return None
    shares = {name: weights[name] * terms[name] / cost for name in PENALTY_TERMS
              if name in terms and name in weights}
    name = max(shares, key=shares.get, default=None)
    if name is None or shares[name] < PENALTY_SHARE:
        return None
    return (f"{100 * shares[name]:.0f} % of the final cost is {name}, {PENALTY_TERMS[name]}; "
            "the descent stalled there, and another start may find a far cheaper motion")


SAFE_FALLBACK_TRIES = 20  # iterates, cheapest first, tried for a safe one when the best is not


def _finish(graph: ReachGraph, solver: str, iterates: list[tuple[int, float, np.ndarray]],
            history: list[dict[str, float]], converged: bool, reason: str, iterations: int,
            solve_s: float, stats: dict | None = None, hand_history: list | None = None,
            evaluations: _Evaluations | None = None, x_history: list | None = None) -> Solution:
    """The Solution of the best iterate: converged only if the solver met its criterion
    and :func:`acceptance` finds nothing wrong with the motion.

    ``iterates``: (iteration, cost, attractors), the best first. When the best motion is
    unsafe (:func:`safety_failures`), the cheapest of the next ones that is safe is
    exported instead, so that a failed run never hands on a motion that breaks a
    limit, moves the feet or penetrates; the verdict still names what the best broke.
    """
    t_verdict = time.perf_counter()
    evaluations = evaluations or _Evaluations(graph)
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


def _start(graph: ReachGraph, x0: np.ndarray | None) -> np.ndarray:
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


STEP_TOL = 1e-4  # RPROP stops when every step Δ is below this [task units]


def rprop(cost_grad: Callable[[np.ndarray], tuple], x: np.ndarray, term_names: list[str], *,
          max_iter: int = 100, initial_step: float | np.ndarray = 0.02, step_tol: float = STEP_TOL,
          cost_rtol: float = 1e-2, window: int = 10, eta_plus: float = 1.2, eta_minus: float = 0.5,
          max_step: float = 0.1, bounds: tuple[np.ndarray, np.ndarray] | None = None,
          callback: IterationCallback | None = None,
          cost_first: Callable[[np.ndarray], tuple] | None = None) -> RpropRun:
    """iRprop+ (Igel & Hüsken 2000) on ``x``, given ``cost_grad: x -> (C, dC/dx, c, *extras)``
    (c: the unweighted terms, in ``term_names`` order). ``cost_first``, if given, is
    used instead where an iterate may be the last: the same, with dC/dx a callable that
    is called only if the iteration goes on. The loop of :func:`solve_rprop`,
    also run by the tracker (:mod:`.tracking`) on its own functions."""
    require(is_integer(max_iter) and max_iter >= 1, f"max_iter must be an integer ≥ 1; got {max_iter!r}")
    numbers = [("step_tol", step_tol), ("max_step", max_step), ("cost_rtol", cost_rtol)]
    if isinstance(initial_step, np.ndarray):  # per coordinate (a warm start's carried Δ)
        require(initial_step.shape == np.shape(x) and np.isfinite(initial_step).all()
                and (initial_step > 0).all(),
                f"initial_step must be a positive number or a positive array of x's shape "
                f"{np.shape(x)}; got an array of shape {initial_step.shape}")
    else:
        numbers.append(("initial_step", initial_step))
    for name, value in numbers:
        require(is_number(value) and value > 0, f"{name} must be a positive number; got {value!r}")
    require(is_number(eta_plus) and eta_plus > 1, f"eta_plus must be > 1; got {eta_plus!r}")
    require(is_number(eta_minus) and 0 < eta_minus < 1, f"eta_minus must lie in (0, 1); got {eta_minus!r}")
    require(is_integer(window) and window >= 1, f"window must be an integer ≥ 1; got {window!r}")
    if bounds is not None:
        x = np.clip(x, *bounds)
    state = RpropState.start(x, initial_step, eta_plus=eta_plus, eta_minus=eta_minus,
                             max_step=max_step, bounds=bounds)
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
            reason, converged = _stall_reason(cost_rtol, window), True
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


def solve_rprop(graph: ReachGraph, *, callback: IterationCallback | None = None,
                x0: np.ndarray | None = None, **options) -> Solution:
    """iRprop+ on the attractors (and a free stance), from ``x0`` or the graph's own start.

    Per coordinate: the step Δ grows by η⁺ while the gradient keeps its sign
    and shrinks by η⁻ when it flips; on a flip that raised the cost the last
    step is taken back. Stops when every Δ < ``step_tol`` [task units], when
    the best cost improved by less than ``cost_rtol`` (relative) over
    ``window`` iterations, or at ``max_iter``. ``options``: those of :func:`rprop`
    (``max_iter=100, initial_step=0.02, step_tol=1e-4, cost_rtol=1e-2, window=10,
    eta_plus=1.2, eta_minus=0.5, max_step=0.1``).
    """
    t0 = time.perf_counter()
    start = _start(graph, x0)
    evaluations = _Evaluations(graph)

    def cost_grad(x: np.ndarray) -> tuple:  # the fused rollout and sweep, counted
        evaluations.rollouts += 1
        evaluations.gradients += 1
        return graph.numeric_cost_grad(x)

    run = rprop(cost_grad, start, graph.term_names, bounds=graph.bounds(),
                callback=callback, cost_first=evaluations.cost_first, **options)
    iterates = [(it, C, x) for it, C, x, _ in run.iterates]
    if not iterates:  # the first cost was not finite
        iterates = [(1, np.inf, start)]
    # The final hand at every iteration, in iteration order (cost_grad's fourth output).
    by_iteration = sorted(run.iterates, key=lambda item: item[0])
    hand_history = [np.array(extras[0]).ravel().tolist() for *_, extras in by_iteration]
    solution = _finish(graph, "rprop", iterates, run.history, run.converged, run.reason,
                       run.iterations, time.perf_counter() - t0, hand_history=hand_history,
                       evaluations=evaluations, x_history=[x for _, _, x, _ in by_iteration])
    solution.step_sizes = run.step_sizes
    return solution


def _stall_reason(rtol: float, window: int) -> str:
    return f"cost improved less than {rtol:g} (relative) in {window} iterations"


FEASIBLE_VIOLATION = 1e-4  # IPOPT's default constr_viol_tol
# The final attractor sets the final pose, on which the stiff terms act (the exact
# target's weight 1e5, the map's pull): the cost's curvature along it is 10³–10⁵ times
# that along the others. IPOPT's L-BFGS starts from a multiple of the identity and then
# backtracks 10–15 times per early iteration; with the final attractor seen in units of
# this scale, six of seven reference runs took 31–67 % fewer evaluations, the seventh 15 %
# more (basket placement 2, which ends at 0.448 against 0.486); the costs end within 1.1 %.
FINAL_ATTRACTOR_SCALE = 0.003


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


class _Evaluations:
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


class _CostCallback(ca.Callback):
    """C(x*) for nlpsol, with the graph's adjoint-sweep gradient as its Jacobian.

    nlpsol would otherwise differentiate the cost graph itself (the slower
    whole-graph reverse mode, and never the compiled code).
    """

    def __init__(self, evaluations: _Evaluations) -> None:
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
    """(x*, C) -> dC/dx* (a row), from :class:`_Evaluations`."""

    def __init__(self, name: str, evaluations: _Evaluations, inames, onames) -> None:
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


def solve_ipopt(graph: ReachGraph, *, max_iter: int = 200, tol: float = 1e-4,
                obj_change_rtol: float = 1e-3, cost_rtol: float = 1e-3, window: int = 10,
                hard_collisions: bool = False, callback: IterationCallback | None = None,
                x0: np.ndarray | None = None, print_level: int = 0,
                trust_box: tuple[float, float] = (0.5, 1.5), hard_map: bool = False,
                final_attractor_scale: float = FINAL_ATTRACTOR_SCALE,
                options: dict | None = None) -> Solution:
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
    ``final_attractor_scale`` (see :data:`FINAL_ATTRACTOR_SCALE`). ``options`` are
    passed to nlpsol as they are.
    """
    require(is_integer(max_iter) and max_iter >= 1, f"max_iter must be an integer ≥ 1; got {max_iter!r}")
    require(is_number(cost_rtol) and cost_rtol > 0, f"cost_rtol must be a positive number; got {cost_rtol!r}")
    require(is_integer(window) and window >= 1, f"window must be an integer ≥ 1; got {window!r}")
    require(is_number(final_attractor_scale) and final_attractor_scale > 0,
            f"final_attractor_scale must be a positive number; got {final_attractor_scale!r}")
    # IPOPT differentiates a hard constraint through CasADi's graph of the motion; the
    # compiled step and verdict are external code without those derivatives.
    require(not ((hard_collisions or hard_map) and graph.compiled),
            "hard constraints (hard_collisions, hard_map; --hard-collisions, --hard-map) need the "
            "uncompiled graph: build it with compile=False (--no-compile)")
    t0 = time.perf_counter()
    shape = graph.x0.shape
    scale = np.ones(shape)
    scale[:, graph.problem.attractor_config.attractors - 1] = final_attractor_scale
    scale_vec = scale.ravel(order="F")
    z_sym = ca.MX.sym("z", int(np.prod(shape)))  # IPOPT's variable: x = scale ⊙ z
    x_sym = z_sym * ca.DM(scale_vec)
    A = ca.reshape(x_sym, *shape)
    evaluations = _Evaluations(graph)
    cost = _CostCallback(evaluations)
    nlp = {"x": z_sym, "f": cost(x_sym)}
    if hard_collisions:
        nlp["g"] = ca.vec(graph.distances(A))
    if hard_map and graph.placed_map is not None:
        # ‖e − e_map‖² ≤ tol², scaled by tol² so that IPOPT's absolute constraint
        # tolerances mean something; e_map comes from the NearestGrasp Callback.
        e = graph.context.hand_embedding(graph.motion(A)[0][:, -1])
        tol2 = graph.map_term.tolerance_m ** 2
        gap = (ca.sumsqr(e - graph.nearest(e)) - tol2) / tol2
        nlp["g"] = ca.vertcat(nlp["g"], -gap) if "g" in nlp else -gap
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
            "ipopt.print_level": print_level, "print_time": False, "ipopt.sb": "yes",
            "iteration_callback": recorder}
    if not ng:
        # IPOPT tries a second-order correction after a rejected trial step whose
        # infeasibility did not fall; with bounds alone it is always 0, so each one is a
        # wasted rollout (13–17 of the 58–82 per reference solve; the same iterates).
        opts["ipopt.max_soc"] = 0
    opts.update(options or {})
    solver = ca.nlpsol("reach_ipopt", "ipopt", nlp, opts)
    start = _start(graph, x0)
    box = np.repeat(np.array([trust_box[0]] * 3 + [trust_box[1]] * (shape[0] - 3))[:, None],
                    shape[1], axis=1)
    lower, upper = graph.x0 - box, graph.x0 + box
    if graph.bounds() is not None:
        lower, upper = np.maximum(lower, graph.bounds()[0]), np.minimum(upper, graph.bounds()[1])
    args = {"x0": np.clip(start, lower, upper).ravel(order="F") / scale_vec,
            "lbx": lower.ravel(order="F") / scale_vec, "ubx": upper.ravel(order="F") / scale_vec}
    if ng:
        args.update(lbg=0.0, ubg=np.inf)
    with _interrupts_noted() as interrupted, _casadi_interrupt_warning_dropped():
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
    reason = f"IPOPT: {_stall_reason(cost_rtol, window) if stall[0] else status}"
    return _finish(graph, "ipopt", candidates, history, converged, reason,
                   int(stats.get("iter_count", len(history))), time.perf_counter() - t0,
                   {"return_status": status}, hand_history, evaluations, iterates)


SOLVERS: dict[str, Callable[..., Solution]] = {"rprop": solve_rprop, "ipopt": solve_ipopt}


def solve(graph: ReachGraph, solver: str = "rprop", **options) -> Solution:
    """Minimise the graph's cost with the named solver (``rprop`` or ``ipopt``); with a
    continuous map, on the continuum first (:func:`solve_on_continuum`)."""
    if solver not in SOLVERS:
        raise UnknownNameError("solver", solver, SOLVERS)
    if graph.placed_map is not None and graph.placed_map.surface is not None:
        return solve_on_continuum(graph, SOLVERS[solver], **options)
    return SOLVERS[solver](graph, **options)


def solve_on_continuum(graph: ReachGraph, run: Callable[..., Solution], **options) -> Solution:
    """``run`` on the continuous map, where the hand may slide between grasps, then again
    from its best iterate with the pull to the nearest learned grasp, so that the
    motion ends at a grasp the Bullet evaluator has tried: a pose between two valid
    grasps need not hold (3 of the 6 basket runs of ``benchmarks/map_travel.py`` that
    ended between grasps fail ``reachgrasp check``). That second run, the snap
    (:func:`_snap`), heads for the nearest learned grasps in turn if the pull alone does
    not converge. The Solution is the snap's, with both stages' iterations, history and
    hand history, and both reasons. The snap pulls only to grasps clear of the map
    term's ``clear_of`` obstacles.

    When the second run does not converge but the first did (the learned grasps nearest
    the continuum's end are blocked, as beside an obstacle), the first run's final pose is
    replayed in the Bullet evaluator with its perturbed copies; if it holds in at least
    the map's ``min_robustness`` share of them, the first run is the Solution, converged,
    and its reason says so."""
    pm = graph.placed_map
    first = run(graph, **options)
    surface, pm.surface = pm.surface, None
    try:
        with pm.clear_grasps_only():
            second = _snap(graph, run, first, options)
    finally:
        pm.surface = surface
    if first.converged and not second.converged:
        t = time.perf_counter()
        replay = _replay_final_pose(graph, first.Q[:, -1])
        replay_s = time.perf_counter() - t
        if not isinstance(replay, str) and replay.quality > 0 \
                and replay.robustness >= graph.map_term.min_robustness:
            first.timings["solve_s"] += second.timings["solve_s"] + replay_s
            first.reason = (f"on the continuous map: {first.reason}; its final pose, between learned "
                            f"grasps, holds in the Bullet replay (quality {replay.quality:.2f}, "
                            f"{replay.held} of {replay.samples} perturbed replays); the pull to the "
                            f"nearest learned grasp did not converge ({second.reason})")
            first.grasp.update(bullet_quality=replay.quality, bullet_robustness=replay.robustness)
            for key in ("rollouts", "gradients"):
                first.solver_stats[key] += second.solver_stats[key]
            return first
        second.timings["solve_s"] += replay_s
        held = (replay if isinstance(replay, str) else
                f"quality {replay.quality:.2f}, {replay.held} of {replay.samples} perturbed replays hold")
        first.reason += f"; its final pose, between learned grasps, fails the Bullet replay ({held})"
    second.reason = f"on the continuous map: {first.reason}; then on its grasps: {second.reason}"
    second.history = first.history + second.history
    second.hand_history = first.hand_history + second.hand_history
    second.x_history = first.x_history + second.x_history
    second.iteration += first.iterations
    second.iterations += first.iterations
    second.timings["solve_s"] += first.timings["solve_s"]
    for key in ("rollouts", "gradients"):
        second.solver_stats[key] += first.solver_stats[key]
    return second


# Learned grasps nearest the continuum's end that the snap heads for, one by one, when the
# pull from that end does not converge. On 11 basket scenes with a bottle (placements 0-2,
# the bottle moved or resized) where it did not, one of the 3 converged in 9.
SNAP_TRIES = 3
ORDINALS = ("nearest", "2nd nearest", "3rd nearest")


def _snap(graph: ReachGraph, run: Callable[..., Solution], first: Solution, options: dict) -> Solution:
    """The second run of :func:`solve_on_continuum`: the pull to the nearest learned grasp
    from the continuum's end; if that does not converge, from the attractors moved toward
    each of the :data:`SNAP_TRIES` learned grasps nearest that end in turn
    (:meth:`ReachGraph.attractors_toward`), until one converges. The pull alone creeps:
    past an obstacle it spends its 100 iterations 1–5 cm short of the grasp. The run
    that converges is the Solution (if none does, the cheapest), with every run's time."""
    plain = run(graph, **{**options, "x0": first.x})
    if plain.converged:
        return plain
    e = np.array(graph.final_embedding(first.x)).ravel()
    _, near = graph.placed_map.nearest_k(e, SNAP_TRIES)
    tries = [plain]
    for rank, index in enumerate(near.tolist()):
        x0 = graph.attractors_toward(first.x, graph.map_task_point(index), first.hand[:, -1])
        attempt = run(graph, **{**options, "x0": x0})
        attempt.reason = (f"from the attractors moved toward grasp #{index} ({ORDINALS[rank]} "
                          f"the continuum's end): {attempt.reason}")
        tries.append(attempt)
        if attempt.converged:
            break
    best = min(tries, key=lambda s: (not s.converged, s.cost))
    for other in (t for t in tries if t is not best):
        best.timings["solve_s"] += other.timings["solve_s"]
        for key in ("rollouts", "gradients"):
            best.solver_stats[key] += other.solver_stats[key]
    if best is not plain:
        best.reason += f" (from the continuum's end itself: {plain.reason})"
    return best


def _replay_final_pose(graph: ReachGraph, q_T: np.ndarray):
    """:func:`check.replay_grasp` of the final posture ``q_T`` in the graph's scene."""
    from .check import replay_grasp
    from .scene import describe

    problem = graph.problem
    meta = {"robot": problem.robot.name, "target_object": problem.target_object,
            "objects": [describe(o) for o in problem.scene.objects.values()],
            "hull_tolerance_m": 0.0 if graph.placed_map is None else graph.placed_map.task_map.hull_tolerance_m}
    return replay_grasp(problem.robot, q_T, meta)


# RPROP from a warm start: small first steps (the shifted attractors are close) and a
# short stall window, so that a replan near the previous optimum ends in 3 evaluations.
WARM_START_OPTIONS = {"initial_step": 1e-3, "window": 2}
# From an RPROP solution: its own last steps Δ, whose first step lands well enough that
# a window of one iteration suffices. A gradient and a rollout, where uniform first
# steps took two gradients and a rollout: on 20 replans after a 5 cm move the costs
# came out within 0.1 % of those (lower on the stick's exact target: 0.431–0.439
# against 0.437–0.444).
WARM_START_CARRIED = {"window": 1}


def solve_warm(graph: ReachGraph, previous: Solution, previous_graph: ReachGraph,
               **options) -> Solution:
    """Replan after the goal moved: RPROP from ``previous``'s attractors, shifted with
    the goal (:meth:`ReachGraph.shifted_attractors`), starting with ``previous``'s last
    RPROP steps (:data:`WARM_START_CARRIED`; from an IPOPT solution with
    :data:`WARM_START_OPTIONS`) unless ``options`` say otherwise. The verdict is
    checked as for any solve."""
    x0 = graph.shifted_attractors(previous.x, previous_graph)
    steps = previous.step_sizes
    if steps is not None and np.shape(steps) == x0.shape:
        # Floored at the step tolerance: a solve that stopped on it would otherwise
        # hand on steps that stop the replan before it moves.
        floor = options["step_tol"] if is_number(options.get("step_tol")) else STEP_TOL
        defaults = {**WARM_START_CARRIED, "initial_step": np.maximum(np.array(steps, dtype=float), floor)}
    else:
        defaults = WARM_START_OPTIONS
    return solve_rprop(graph, **{**defaults, **options, "x0": x0})
