"""Follow a moving object: replan the reach at a fixed rate from the executed state.

A :class:`Tracker` holds a problem's graph and, at each tick,

1. takes the object's observed position (the object and everything on the table
   with it move; tables stay) and predicts where it will be when the reach ends,
   from the velocity seen between the last two ticks (``predict``);
2. binds that pose to the model's inputs: the scene's SSV vector, the task map
   placed on the object (the NearestGrasp lookup's map is swapped, so no
   evaluation sees a stale pose) and an exact target's position;
3. re-solves from the state the robot is in, (q_t, x_t, x_{t−1}) of the attractor
   dynamics, with the attractors' schedule shifted by the steps done (the last
   attractor is held after the end), warm-started from the previous plan's
   attractors moved with the goal, by RPROP on :meth:`Rollout.adjoint_from`;
4. commits the next slice of that plan (``steps_per_tick`` controller steps).

Nothing is rebuilt or recompiled per tick: the model's functions take the state,
the schedule, the scene and the map target as inputs. The executed, stitched
trajectory is continuous by construction: every plan starts where the last slice
ended. :meth:`Tracker.finish` judges it as any solution, at the object's final pose.
"""
from __future__ import annotations

import copy
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..exceptions import ProblemError, is_integer, is_number, require
from ..model.ssv import ssv_values
from ..reach.codegen import NumericFunction
from ..reach.costs import ExactTarget
from ..reach.graph import ReachGraph
from ..reach.map_cost import NearestGrasp
from ..reach.problem import ReachProblem
from ..reach.seeding import farthest_points
from ..scene.objects import Scene, Table
from .rprop import RpropState, rprop
from .solution import Solution, grasp_report
from .verdict import acceptance
from .warm import WARM_START_OPTIONS


def moved_problem(problem: ReachProblem, displacement: np.ndarray) -> ReachProblem:
    """A copy of ``problem`` whose objects, tables aside, are moved by ``displacement``
    [m, world], and its exact targets with them."""
    d = np.asarray(displacement, dtype=float)
    moved = copy.copy(problem)
    moved.scene = Scene(*(obj if isinstance(obj, Table) else
                          replace(obj, position=tuple(obj.p + d)) for obj in problem.scene.objects.values()))
    moved.costs = copy.copy(problem.costs)
    moved.costs.terms = [replace(t, position=tuple(np.asarray(t.position) + d))
                         if isinstance(t, ExactTarget) else t for t in problem.costs.terms]
    if problem.arrangement is not None:
        moved.arrangement = {**problem.arrangement,
                             "position": [float(v) for v in np.asarray(problem.arrangement["position"]) + d]}
    return moved


def moved_attractors(attractors: np.ndarray, move: np.ndarray) -> np.ndarray:
    """Attractor k of K moved by (k+1)/K of ``move`` (a position, or a whole task
    point's difference), as :meth:`ReachGraph.shifted_attractors` does."""
    x = np.array(attractors, dtype=float)
    move = np.asarray(move, dtype=float)
    K = x.shape[1]
    x[:len(move)] += move[:, None] * (np.arange(1, K + 1) / K)[None, :]
    return x


@dataclass
class Tick:
    """One replan: when, what was observed and planned for, how long it took, the outcome."""

    index: int
    time_s: float  # the motion's time at the tick [s]
    observed: np.ndarray  # the object's observed position [m]
    goal: np.ndarray  # the object's position planned for (predicted at the reach's end)
    map_position: np.ndarray | None  # where the task map was placed in the solve
    latency_s: float  # from the observation to the committed slice [s]
    evaluations: int  # cost and gradient evaluations
    cost: float
    grasp: int | None  # the map grasp nearest to the plan's final hand
    start: np.ndarray  # the configuration the plan started from
    committed: int  # controller steps committed
    switched: bool = False  # the rescoring moved the plan to another map grasp


class Tracker:
    """Replans ``graph``'s reach at ``rate_hz`` while its object moves (see the module doc).

    Args:
        graph: the problem's graph at the object's initial pose (its compiled model
            is reused; a free stance is not supported here).
        rate_hz: replanning rate; a tick commits round(1 / (rate · Δt)) steps.
        predict: plan for the object's position at the reach's end, extrapolated
            from the last two observations; otherwise for the observed position.
        evaluations_per_tick: RPROP iterations (cost and gradient evaluations) per
            replan. RPROP's steps carry over from tick to tick (real-time iterations),
            so one per tick keeps optimising while the object moves; the first plan
            is an ordinary cold solve.
        rescore_per_tick, candidates, switch_margin: with a task map, at every tick
            after the first the plan is moved to the next ``rescore_per_tick`` (0:
            none) of ``candidates`` map grasps spread over the map, in turn (its
            attractors shifted toward the grasp, the later ones more), and the moved
            plans' costs are compared; one cheaper by more than ``switch_margin``
            (relative) replaces the plan. The nearest-grasp pull alone holds the
            hand at its grasp: this is what lets the choice change when the object
            has moved. A few per tick keep every tick within its period.
    """

    def __init__(self, graph: ReachGraph, *, rate_hz: float = 25.0, predict: bool = True,
                 evaluations_per_tick: int = 1, rescore_per_tick: int = 2, candidates: int = 8,
                 switch_margin: float = 0.02) -> None:
        require(is_number(rate_hz) and rate_hz > 0, f"rate_hz must be a positive number; got {rate_hz!r}")
        if graph.placed_map is not None and graph.placed_map.surface is not None:
            raise ProblemError("tracking pulls to the map's grasps: drop the continuous map "
                               "(--set map_surface=0)")
        if graph.stance_term is not None:
            raise ProblemError("tracking keeps the stance where it is: drop the free stance "
                               "(stance=fixed)")
        problem = graph.problem
        name = graph.map_term.scene_object if graph.map_term is not None else problem.grasped_object
        if name is None:
            raise ProblemError("tracking needs an object to follow: a MapTarget term or an object "
                               "added with add_object(..., grasp=True)")
        self.graph, self.problem, self.object_name = graph, problem, name
        self.origin = problem.scene[name].p.copy()
        self.R_object = problem.scene[name].R
        require(is_integer(evaluations_per_tick) and evaluations_per_tick >= 1,
                f"evaluations_per_tick must be an integer ≥ 1; got {evaluations_per_tick!r}")
        require(is_integer(rescore_per_tick) and rescore_per_tick >= 0,
                f"rescore_per_tick must be an integer ≥ 0; got {rescore_per_tick!r}")
        require(is_integer(candidates) and candidates >= 1,
                f"candidates must be an integer ≥ 1; got {candidates!r}")
        self.predict, self.evaluations_per_tick = predict, evaluations_per_tick
        self.rescore_per_tick, self.candidate_count = rescore_per_tick, candidates
        self.switch_margin = switch_margin
        self._next_candidate = 0  # the round robin over the candidates
        self.dt = problem.dt
        self.steps_per_tick = max(1, int(round(1.0 / (rate_hz * self.dt))))
        self.rate_hz = 1.0 / (self.steps_per_tick * self.dt)
        self.total_steps = problem.attractor_config.steps
        self.end_s = self.total_steps * self.dt
        self._build()
        self.ticks: list[Tick] = []
        self.Q = [np.array(problem.q0, dtype=float)]
        x0 = np.array(graph.controller.hand_task(problem.q0)).ravel()
        self.X = [x0, x0]  # x_{−1} = x_0: the reach starts at rest
        self.attractors: np.ndarray | None = None  # the next replan's first iterate
        self.plan: np.ndarray | None = None  # the attractors of the slice last committed
        self.last_goal: np.ndarray | None = None

    def _build(self) -> None:
        """The replan's function: (attractors, start state, schedule, scene, parameters)
        -> (C, dC/dx*, c, hand_T, Q, X), with the task map looked up on ``self.nearest``."""
        graph, model = self.graph, self.graph.model
        rollout = model.rollout
        dim, K = graph.attractors_of(graph.x0).shape
        T = self.total_steps
        A = ca.MX.sym("attractors", dim, K)
        q_s = ca.MX.sym("q_start", self.problem.robot.nq)
        x_s, xp_s = ca.MX.sym("x_start", dim), ca.MX.sym("x_prev_start", dim)
        schedule = ca.MX.sym("schedule", K, T)
        env = ca.MX.sym("env", model.env_dim)
        held = ca.MX(ca.DM(graph.controller.held_targets(self.problem.q0)))  # the feet stay where they began
        params = [ca.MX.sym(n, len(v)) for n, v in zip(model.parameter_names, graph.parameter_values)]
        Q, X, S, Z = rollout.function_from.call([q_s, x_s, xp_s, held, A, schedule, env], True, False)
        extra = []
        self.nearest = None
        if graph.placed_map is not None:
            self.nearest = NearestGrasp(graph.placed_map, "tracked_nearest_grasp")
            extra = [self.nearest(graph.context.hand_embedding(Q[:, -1]))]
        C, g, c, hand_T, *_ = model.adjoint_from.call(  # inlined: see ReachGraph._wrap
            [A, Q, X, S, Z, q_s, x_s, xp_s, held, schedule, env, ca.MX(ca.DM(graph.weights)), *params, *extra],
            True, False)
        self._replan = NumericFunction(ca.Function("replan", [A, q_s, x_s, xp_s, schedule, env, *params],
                                                   [C, g, c, hand_T, Q, X]))
        if graph.placed_map is not None:  # the forward cost of a plan pulled to a given grasp
            target = ca.MX.sym("map_target", model.map_dim)
            C_p = model.trajectory_cost(Q, X, S, env, ca.DM(graph.weights), *params, target)[0]
            self._candidate_cost = ca.Function("candidate_cost", [A, q_s, x_s, xp_s, schedule, env,
                                                                  *params, target], [C_p])
            pm = graph.placed_map
            self.candidates = pm.usable[farthest_points(pm.points[pm.usable], self.candidate_count)]

    def schedule(self, done: int) -> np.ndarray:
        """Wᵀ (K × T) for a plan that starts after ``done`` steps: the rest of the reach's
        schedule, then its last attractor held."""
        W = self.graph.rollout.weights
        rows = np.vstack([W[min(done, len(W)):], np.repeat(W[-1:], min(done, len(W)), axis=0)])
        return rows.T

    def _bind(self, displacement: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """The scene's SSV vector and the terms' parameters with the objects moved by
        ``displacement``; the task map is placed on the moved object."""
        graph = self.graph
        moved = moved_problem(self.problem, displacement)
        env = (np.concatenate([ssv_values(s) for s in moved.scene.ssvs().values()])
               if graph.model.env_dim else np.zeros(0))
        values = dict(zip(graph.model.parameter_names, graph.parameter_values))
        for term in self.problem.costs.terms:
            if isinstance(term, ExactTarget):
                values[f"{term.name}_position"] = np.asarray(term.position, float) + displacement
        if self.nearest is not None:
            self.nearest.placed = graph.place_map(self.origin + displacement, self.R_object)
        return env, list(values.values())

    @property
    def done(self) -> int:
        """Controller steps executed so far."""
        return len(self.Q) - 1

    @property
    def finished(self) -> bool:
        return self.done >= self.total_steps

    def step(self, observed: np.ndarray, velocity: np.ndarray | None = None) -> Tick:
        """One tick: replan for the object observed at ``observed`` [m] (and, if known,
        moving at ``velocity`` [m/s]; else estimated from the last tick) and commit the
        next slice. Returns the tick's record."""
        t_start = time.perf_counter()
        require(not self.finished, "the reach is complete: no tick is left to plan")
        observed = np.asarray(observed, dtype=float)
        require(observed.shape == (3,) and np.isfinite(observed).all(),
                f"the observed position must be 3 finite numbers; got {observed!r}")
        now = self.done * self.dt
        if velocity is None:
            velocity = (np.zeros(3) if not self.ticks else
                        (observed - self.ticks[-1].observed) / (now - self.ticks[-1].time_s))
        goal = observed + (velocity * max(self.end_s - now, 0.0) if self.predict else 0.0)
        env, params = self._bind(goal - self.origin)
        state = (self.Q[-1], self.X[-1], self.X[-2])
        schedule = self.schedule(self.done)

        def cost_grad(x):
            return self._replan(x, *state, schedule, env, *params)

        if self.attractors is None:  # the first plan: a cold solve from the graph's start
            run = rprop(cost_grad, moved_attractors(self.graph.x0, goal - self.origin),
                        self.graph.term_names)
            if not run.iterates:
                raise ProblemError(f"the first plan found no finite cost: {run.reason}")
            _, cost, x_best, (_, Q, X) = run.iterates[0]
            evaluations = len(run.history)
            self.attractors = x_best
            self._rprop = RpropState.start(x_best, WARM_START_OPTIONS["initial_step"])
        else:
            # Real-time iterations: RPROP's steps go on from tick to tick, on the problem
            # of each tick, so a replan costs ``evaluations_per_tick`` evaluations.
            x = moved_attractors(self.attractors, goal - self.last_goal)
            evaluated = []
            for _ in range(self.evaluations_per_tick):
                C, g, _, _, Q, X = cost_grad(x)
                C, g = C.item(), np.array(g)
                if not (np.isfinite(C) and np.isfinite(g).all()):
                    break
                evaluated.append((C, x, Q, X))
                x = self._rprop.update(x, C, g)
            if not evaluated:
                raise ProblemError(f"the replan at t = {now:.2f} s found no finite cost")
            cost, x_best, Q, X = min(evaluated, key=lambda item: item[0])
            evaluations = len(evaluated)
            self.attractors = x  # where RPROP goes next
        switched = False
        if self.nearest is not None and self.rescore_per_tick and self.ticks:
            better = self._rescore(x_best, cost, Q, state, schedule, env, params)
            if better is not None:
                # Its cost with the nearest-grasp lookup, as every plan's: kept only if lower.
                C, _, _, _, Q_b, X_b = cost_grad(better)
                evaluations += 1
                if C.item() < cost:
                    x_best, cost, Q, X, switched = better, C.item(), Q_b, X_b, True
                    self.attractors = x_best
                    self._rprop = RpropState.start(x_best, WARM_START_OPTIONS["initial_step"])
        Q, X = np.array(Q), np.array(X)
        n = min(self.steps_per_tick, self.total_steps - self.done)
        self.Q += list(Q[:, 1:n + 1].T)
        self.X += list(X[:, 1:n + 1].T)
        self.plan = x_best
        self.last_goal = goal
        grasp = None
        if self.nearest is not None:
            e = np.array(self.graph.context.hand_embedding(Q[:, -1])).ravel()
            grasp = self.nearest.placed.nearest(e)[1]
        tick = Tick(len(self.ticks), now, observed, goal,
                    None if self.nearest is None else self.nearest.placed.object_position.copy(),
                    time.perf_counter() - t_start, evaluations, cost, grasp, state[0].copy(), n,
                    switched)
        self.ticks.append(tick)
        return tick

    def _task_point(self, index: int) -> np.ndarray:
        """The hand task point of grasp ``index`` of the map where it is placed now."""
        pm = self.nearest.placed
        approach = pm.approaches[index] if pm.approaches is not None else None
        return self.graph.task_point(pm.positions[index], pm.axes[index], approach)

    def _rescore(self, x: np.ndarray, cost: float, Q, state, schedule, env, params) -> np.ndarray | None:
        """A plan moved to another map grasp that costs less than ``cost`` by the margin, or None."""
        pm = self.nearest.placed
        current = pm.nearest(np.array(self.graph.context.hand_embedding(np.array(Q)[:, -1])).ravel())[1]
        others = []
        for _ in range(len(self.candidates)):  # the next few in turn, the current grasp skipped
            c = int(self.candidates[self._next_candidate % len(self.candidates)])
            self._next_candidate += 1
            if c != current:
                others.append(c)
            if len(others) == self.rescore_per_tick:
                break
        if not others:
            return None
        here = self._task_point(current)
        plans = []
        for c in others:
            d = self._task_point(c) - here
            for i in self.graph.controller.angle_rows:
                d[i] = np.arctan2(np.sin(d[i]), np.cos(d[i]))
            plans.append(moved_attractors(x, d))
        batch = self._candidate_cost.map(len(plans), "thread", 2)
        costs = np.array(batch(np.hstack(plans), *state, schedule, env, *params,
                               pm.points[others].T)).ravel()
        k = int(np.argmin(costs))
        return plans[k] if costs[k] < (1.0 - self.switch_margin) * cost else None

    def run(self, observe: Callable[[float], np.ndarray],
            velocity: Callable[[float], np.ndarray] | None = None) -> Iterator[Tick]:
        """Tick until the reach is complete, observing the object's position at each
        tick's time with ``observe(t)`` (and its velocity with ``velocity(t)``, if given):
        a generator, so a caller's loop (a simulator, a robot) can act between ticks."""
        while not self.finished:
            t = self.done * self.dt
            yield self.step(observe(t), None if velocity is None else velocity(t))

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """The executed (Q nq × (steps + 1), X task × (steps + 1)) so far."""
        return np.array(self.Q).T, np.array(self.X[1:]).T

    def finish(self, final_position: np.ndarray, *, compile: bool = False) -> tuple[Solution, ReachGraph]:
        """The executed reach as a :class:`Solution`, judged like any solve at the object's
        ``final_position``, and the graph of the problem there (for export and check)."""
        require(self.finished, f"the reach is not complete: {self.done} of {self.total_steps} steps")
        final = moved_problem(self.problem, np.asarray(final_position, float) - self.origin)
        graph = final.build(compile=compile, scored_start=False)
        Q, X = self.trajectory()
        hand, D, held = graph.verdict(Q)  # Q: T + 1 columns, as planned
        grasp = grasp_report(graph, Q[:, -1]) if graph.placed_map is not None else {}
        failures = acceptance(graph, Q, grasp, D, held)
        # The executed motion's own cost, by the model's terms (not the last plan's).
        S = graph.rollout.stage.map(Q.shape[1])(Q, np.repeat(graph.env_values[:, None], Q.shape[1], axis=1)
                                                if graph.model.env_dim else np.zeros((0, Q.shape[1])))
        target = [graph.placed_map.points[grasp["map_index"]]] if grasp else []
        C, c, _ = graph.model.trajectory_cost(Q, X, S, graph.env_values, graph.weights,
                                              *graph.parameter_values, *target)
        values = dict(zip(graph.term_names, np.array(c).ravel().tolist()))
        latencies = np.array([t.latency_s for t in self.ticks[1:]]) if len(self.ticks) > 1 else np.zeros(1)
        reason = (f"tracked the {self.object_name} in {len(self.ticks)} ticks at {self.rate_hz:g} Hz "
                  f"(replan latency median {1000 * np.median(latencies):.1f} ms)")
        if failures:
            reason += "; but " + "; ".join(failures)
        d_min = closest = None
        if D.size:
            pair, step = np.unravel_index(int(np.argmin(D)), D.shape)
            d_min, closest = float(D[pair, step]), f"{graph.collision.pair_names()[pair]} at step {step}"
        stats = {"rate_hz": self.rate_hz, "steps_per_tick": self.steps_per_tick, "predict": self.predict,
                 "ticks": [{"t_s": t.time_s, "observed": t.observed.tolist(), "goal": t.goal.tolist(),
                            "latency_s": t.latency_s, "evaluations": t.evaluations, "cost": t.cost,
                            "grasp": t.grasp, "switched": t.switched} for t in self.ticks]}
        timings = {"build_s": graph.build_s, "compile_s": graph.compile_s,
                   "solve_s": float(sum(t.latency_s for t in self.ticks)),
                   "first_plan_s": self.ticks[0].latency_s,
                   "replan_median_s": float(np.median(latencies)),
                   "replan_p95_s": float(np.percentile(latencies, 95)),
                   "replan_max_s": float(latencies.max())}
        history = [{"total": t.cost} for t in self.ticks]
        solution = Solution("rprop", not failures, reason, sum(t.evaluations for t in self.ticks),
                            history, self.plan, Q, X, hand, values, float(C), timings,
                            stats, d_min, closest, [], grasp, len(self.ticks), self.plan, None)
        return solution, graph
