"""A problem's CasADi graph: C(x*) and dC/dx* bound to the problem's numbers.

``ReachProblem.build()`` returns a :class:`ReachGraph`. It binds the scene, the
start posture and the weights to the compiled :class:`~reach.motion_model.MotionModel`
and offers the NLP view the solvers consume: the start x0, the bounds, the cost and
its exact gradient.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..exceptions import ProblemError, require
from ..model.collision import CollisionModel
from ..model.kinematics import KinematicTree
from .codegen import NumericFunction
from .costs import STANCE_ROWS, StanceStep, parameter_values
from .map_cost import MapTarget, NearestGrasp
from .map_placement import MapPlacement
from .motion_model import VERDICT_EXACT_WITHIN_M, MotionModel, cached_model, collision_layout, keep_model, model_key
from .seeding import Seeding
from .start_guard import check_start_posture
from .task_points import TaskPoints


@dataclass
class TermValues:
    """Unweighted values of every cost term, and the weighted total."""

    values: dict[str, float]
    total: float


@dataclass(frozen=True)
class NLP:
    """The graph as a generic NLP, the view every solver consumes (as KOMO's ``NLP_Solver``
    takes ``komo.nlp()``):

        min_x f(x)   subject to   lower ≤ x ≤ upper,   g(x) ≥ 0

    x is the decision (attractors, and a free stance's column); f and ∇f are exact.
    """

    x0: np.ndarray  # the initial decision
    bounds: tuple[np.ndarray, np.ndarray] | None  # (lower, upper), or None: unbounded
    f: ca.Function  # x -> C, symbolic
    f_grad: Callable[[np.ndarray], tuple]  # x -> (C, dC/dx, c, hand_T), on numbers
    term_names: list[str]  # the names of c, the unweighted terms
    g: ca.Function | None = None  # x -> constraints, each ≥ 0; None: no constraint


class Evaluation:
    """The cost of one decision x from one rollout (:meth:`ReachGraph.evaluate`): C, the
    unweighted terms c and the final hand pose; the gradient and the solver's verdict
    (:meth:`outcome`) are computed from the stored rollout when first asked for."""

    def __init__(self, graph: ReachGraph, x: np.ndarray, out: list[np.ndarray]) -> None:
        self.graph, self.x = graph, x
        self.C = out[0].item()
        self.c, self.hand_T = out[1].ravel(), out[2].ravel()
        self._rolled, self._looked_up = out[3:7], out[7:]
        self._gradient: np.ndarray | None = None

    @property
    def swept(self) -> bool:
        """Whether the gradient's backward sweep has run."""
        return self._gradient is not None

    def gradient(self) -> np.ndarray:
        """dC/dx, by the backward sweep along the stored rollout."""
        if self._gradient is None:
            self._gradient = self.graph.gradient_along(self.x, *self._rolled, *self._looked_up)[0]
        return self._gradient

    def outcome(self) -> tuple[np.ndarray, ...]:
        """(Q, X, hand, D, c, held) for a solver's verdict, without another rollout (held:
        the feet's and the centre of mass's held values along the motion)."""
        Q, X = self._rolled[:2]
        hand, D, held = self.graph.verdict(Q)
        return Q, X, hand, D, self.c, held


class ReachGraph(MapPlacement, Seeding, TaskPoints):
    """The transcribed problem: C(x*), dC/dx* and the motion, as CasADi Functions.

    One problem's numbers (the start posture, the scene, the weights, the terms'
    parameters, the placed task map) bound to a :class:`~.motion_model.MotionModel`
    of its structure. The model is built, or compiled, once per structure and
    reused in-process: a new placement or new weights only bind new numbers.

    Attributes:
        model: the structural model (shared by every graph of the same structure).
        rollout: the attractor rollout (one mapaccum).
        terms: ``attractors -> c`` (unweighted term values, in ``term_names`` order).
        cost: ``attractors -> C`` (weighted sum).
        cost_grad: ``attractors -> (C, dC/dx*, c, hand_T)``, by reverse-mode AD
            (one forward rollout, then the explicit adjoint sweep of
            :meth:`Rollout.adjoint`); hand_T is the final hand position, grasp
            axis and approach direction (world, 9 values). ``numeric_cost_grad``
            is the same on numpy arrays (:class:`~.codegen.NumericFunction`).
        placed_map: the task map at the object's pose, for a MapTarget term.
        motion: ``attractors -> (Q, X, H)``: joint and task trajectories and the
            actual hand task values φ(q_t).
        distances: ``attractors -> D`` (pairs × (T+1)) signed SSV distances [m].
        trajectory, gradient_along, verdict_along: cost_grad and the verdict's
            (Q, X, H, D, c, held) in halves, one rollout shared (:meth:`evaluate`;
            verdict_along's D is gated, see :meth:`verdict`);
            :class:`~.codegen.NumericFunction` objects, called on numpy arrays (their
            ``function`` is the CasADi Function).
        x0: the initial decision (:meth:`initial_guess`): the attractors, and with a
            free stance (a StanceStep term) one more column, the stance's move
            (:meth:`split`). Every function above takes the decision.
        stance_term: the StanceStep term, or None (the stance is q0's).
        build_s, compile_s: seconds to build (compiles and the initial guess
            included) and to compile (0 when the model was reused).
    """

    def __init__(self, problem: "ReachProblem", *, compile: bool = False, verbose: int = 0,  # noqa: F821
                 scored_start: bool = True) -> None:
        t_start = time.perf_counter()
        self.problem = problem
        self._verbose = verbose
        robot = problem.robot
        if not problem.costs.terms:
            raise ProblemError("the problem has no cost terms; add some with add_cost(...)")
        layout = collision_layout(problem)
        key = model_key(problem, layout)
        model = cached_model(key, compile)
        if model is None:
            tree = KinematicTree(robot)
            self.collision = CollisionModel(tree, list(layout.capsules), layout.scene,
                                            list(layout.pairs)) if layout else None
        else:
            self.collision = model.collision
        self.env_values = layout.env_values() if layout and layout.pairs else np.zeros(0)
        self.start_allowance_m = check_start_posture(self)  # before any compile
        self.compile_s = 0.0
        if model is None:
            model = MotionModel(problem, layout, self.collision, tree, compile=compile, verbose=verbose)
            keep_model(model, compile)
            self.compile_s = model.compile_s
        self.model = model
        self.tree, self.controller, self.rollout = model.tree, model.controller, model.rollout
        self.context, self.compiled, self.term_names = model.context, model.compiled, model.term_names
        self.weights = np.array([t.weight for t in problem.costs.terms])
        values = parameter_values(problem.costs.terms)
        if list(values) != model.parameter_names:
            raise ProblemError(f"the cost terms' parameters {list(values)} are not the graph's "
                               f"inputs {model.parameter_names}: check the terms' parameter_fields")
        self.parameter_values = list(values.values())
        self.placed_map = self.map_term = self.task_map = self._map_family = None
        map_terms = [t for t in problem.costs.terms if isinstance(t, MapTarget)]
        if map_terms:
            self.map_term = map_terms[0]
            self.task_map = self.map_term.load(f"{robot.name}_{robot.active_hand}")
            obj = problem.scene[self.map_term.scene_object]
            self.placed_map = self.place_map(obj.p, obj.R)
            if self.placed_map.dim != model.map_dim:
                raise ProblemError(f"the map's grasps have {self.placed_map.dim} coordinates, but "
                                   f"the hand's embedding has {model.map_dim}")
        stance_terms = [t for t in problem.costs.terms if isinstance(t, StanceStep)]
        if len(stance_terms) > 1:
            raise ProblemError("a problem takes one StanceStep term")
        self.stance_term = stance_terms[0] if stance_terms else None
        self._wrap()
        self.seed_costs: dict[int, float] = {}
        if scored_start:  # scoring the map's seeds (or the rolls) is part of the build
            self.x0 = self.initial_guess()
        else:
            self.x0 = self.decision(self.rollout.initial_attractors(problem.q0, self.goal_task_point()))
        self.build_s = time.perf_counter() - t_start - self.compile_s

    def structure_key(self) -> str:
        """The key of the compiled step (:func:`motion_model.structure_key`)."""
        return self.model.structure_key()

    def _wrap(self) -> None:
        """cost, terms, cost_grad, motion, ... of the decision alone: this problem's
        numbers bound to the structural functions; one forward rollout, then the map
        target, if any (the nearest map grasp to the final hand pose, looked up by the
        NearestGrasp Callback), then the cost and the backward sweep."""
        model = self.model
        dim, K = model.forward.sparsity_in(1).shape
        x = ca.MX.sym("attractors", dim, K + (self.stance_term is not None))
        A, q0 = self.split(x)
        env = ca.DM(self.env_values)
        fixed = [ca.DM(self.weights), *(ca.DM(v) for v in self.parameter_values)]
        P = [ca.MX.sym(p.name(), p.sparsity()) for p in
             ([self.context.map_target] if self.placed_map is not None else [])]
        nearest = []
        if self.placed_map is not None:
            self.nearest = NearestGrasp(self.placed_map)
            nearest = [self.nearest]
        # What no gradient follows rolls out without the tape.
        Q, X, S, _ = model.forward_untaped.call([q0, A, env], True, False)
        # With the map target as an input: the initial guess scores seeds with it.
        self._cost_p = ca.Function("cost_p", [x, *P],
                                   [model.trajectory_cost(Q, X, S, env, *fixed, *P)[0]])
        params = [f(self.context.hand_embedding(Q[:, -1])) for f in nearest]
        priced = model.trajectory_cost(Q, X, S, env, *fixed, *params)  # (C, c, hand_T)
        self.cost = ca.Function("cost", [x], [priced[0]], ["attractors"], ["C"])
        self.terms = ca.Function("cost_terms", [x], [priced[1]], ["attractors"], ["c"])
        self.final_embedding = None
        if self.placed_map is not None:
            self.final_embedding = ca.Function("final_embedding", [x],
                                               [self.context.hand_embedding(Q[:, -1])])
        self.final_hand = ca.Function("final_hand", [x], [model.hand_pose(Q[:, -1])],
                                      ["attractors"], ["hand_T"])
        hand, D, _ = model.trajectory_verdict(Q, env)
        self.motion = ca.Function("motion", [x], [Q, X, hand], ["attractors"], ["Q", "X", "hand"])
        self.distances = ca.Function("ssv_distances_traj", [x], [D], ["attractors"], ["D"])

        # Inlined (as below): each level of MX functions copies its outputs, the tape
        # among them, once more; the same operations, 2-5 % of a gradient.
        Q, X, S, Z = model.forward.call([q0, A, env], True, False)
        params = [f(self.context.hand_embedding(Q[:, -1])) for f in nearest]
        priced = model.trajectory_cost(Q, X, S, env, *fixed, *params)
        C, g, c, hand_T, g_q0 = model.adjoint.call([A, Q, X, S, Z, q0, env, *fixed, *params], True, False)
        if self.stance_term is not None:  # the stance moves q0's base rows
            g = ca.horzcat(g, ca.vertcat(g_q0[list(STANCE_ROWS)], ca.MX.zeros(dim - 3)))
        self.cost_grad = ca.Function("cost_grad", [x], [C, g, c, hand_T],
                                     ["attractors"], ["C", "dC_dx", "c", "hand_T"])
        self.numeric_cost_grad = NumericFunction(self.cost_grad)  # what RPROP calls

        # cost_grad and outcome in halves, so that a solver pays for the backward sweep
        # only where it wants the gradient, and for no second rollout for its verdict:
        # ``trajectory`` rolls the motion out and prices it (the map target looked up on
        # the way), ``gradient_along`` and ``verdict_along`` start from that rollout.
        rolled = [ca.MX.sym(name, e.sparsity()) for name, e in zip(("Q", "X", "S", "tape"), (Q, X, S, Z))]
        looked_up = [ca.MX.sym(P_k.name(), P_k.sparsity()) for P_k in P]
        # These three are called on numbers only, by every solver's every iteration:
        # NumericFunction skips the DM conversions (see there).
        self.trajectory = NumericFunction(ca.Function(
            "trajectory", [x], [*priced, Q, X, S, Z, *params], ["attractors"],
            ["C", "c", "hand_T", "Q", "X", "S", "tape"] + [P_k.name() for P_k in P]))
        _, g, *_, g_q0 = model.adjoint.call([A, *rolled, q0, env, *fixed, *looked_up], True, False)
        if self.stance_term is not None:
            g = ca.horzcat(g, ca.vertcat(g_q0[list(STANCE_ROWS)], ca.MX.zeros(dim - 3)))
        self.gradient_along = NumericFunction(ca.Function("gradient_along", [x, *rolled, *looked_up], [g]))
        self.verdict_along = NumericFunction(ca.Function(
            "verdict_along", rolled[:1], model.trajectory_verdict_gated(rolled[0], env),
            ["Q"], ["hand", "D", "held", "exact"]))
        self._distances_along = NumericFunction(ca.Function(
            "distances_along", rolled[:1], [model.trajectory_verdict(rolled[0], env)[1]]))

    def nlp(self, *, hard_collisions: bool = False, hard_map: bool = False) -> NLP:
        """The NLP view of the graph, with the hard constraints asked for: every SSV
        distance at every step ≥ 0 (``hard_collisions``), and the final hand within the
        map term's tolerance of its nearest grasp (``hard_map``), the latter scaled by
        tol² so that a solver's absolute constraint tolerances mean something."""
        x = ca.MX.sym("x", *self.x0.shape)
        g = []
        if hard_collisions:
            g.append(ca.vec(self.distances(x)))
        if hard_map:
            require(self.placed_map is not None,
                    "hard_map (--hard-map) needs a problem with a task map (a MapTarget cost)")
            e = self.context.hand_embedding(self.motion(x)[0][:, -1])  # e_map from the NearestGrasp Callback
            tol2 = self.map_term.tolerance_m ** 2
            g.append(-(ca.sumsqr(e - self.nearest(e)) - tol2) / tol2)
        constraints = ca.Function("constraints", [x], [ca.vertcat(*g)], ["x"], ["g"]) if g else None
        return NLP(self.x0, self.bounds(), self.cost, self.numeric_cost_grad, self.term_names, constraints)

    def verdict(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(hand, D, held) along the motion Q (T + 1 columns) for a solver's verdict: the
        hand task, the SSV distances (pairs × steps) and the held targets. D is exact
        below :data:`~.motion_model.VERDICT_EXACT_WITHIN_M`, so at every penetration and
        at its smallest entry; elsewhere it is a lower bound of at least that."""
        hand, D, held, _ = self.verdict_along(Q)
        if D.size and D.min() >= VERDICT_EXACT_WITHIN_M:  # the closest pair is among bounds
            D = self._distances_along(Q)[0]
        return hand, D, held

    def evaluate(self, x: np.ndarray) -> Evaluation:
        """One rollout of decision ``x``, priced; its gradient and verdict on demand."""
        return Evaluation(self, np.array(x, dtype=float), self.trajectory(x))

    def outcome(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """(Q, X, hand, D, c, held) of decision ``x`` from one rollout, for a solver's verdict."""
        return self.evaluate(x).outcome()

    # A free stance (a StanceStep term) adds one column to the decision: the stance's
    # move (Δx, Δy, Δψ) from q0's, then zeros. Every function of the graph takes the
    # decision; without a free stance it is the attractors alone.

    def split(self, x):
        """(attractors, start posture) of a decision ``x`` (symbolic or numeric)."""
        K = self.problem.attractor_config.attractors
        if self.stance_term is None:
            return x, ca.DM(self.problem.q0)
        move = np.zeros((self.problem.robot.nq, 3))
        move[list(STANCE_ROWS), [0, 1, 2]] = 1.0
        return x[:, :K], ca.DM(self.problem.q0) + ca.DM(move) @ x[:3, K]

    def decision(self, attractors: np.ndarray, stance: np.ndarray | None = None) -> np.ndarray:
        """The decision of ``attractors`` and, with a free stance, its move (Δx, Δy, Δψ)."""
        attractors = np.asarray(attractors, dtype=float)
        if self.stance_term is None:
            return attractors
        column = np.zeros((attractors.shape[0], 1))
        column[:3, 0] = np.zeros(3) if stance is None else stance
        return np.hstack([attractors, column])

    def attractors_of(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x)[:, :self.problem.attractor_config.attractors]

    def start_posture(self, move: np.ndarray | None = None) -> np.ndarray:
        """q0 with the base moved by the stance's ``move`` (Δx, Δy, Δψ)."""
        q = np.array(self.problem.q0, dtype=float)
        if move is not None:
            q[list(STANCE_ROWS)] += move
        return q

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Lower and upper bounds of the decision (the free stance's box), or None."""
        term = self.stance_term
        if term is None:
            return None
        dim, K = self.x0.shape[0], self.problem.attractor_config.attractors
        upper = np.full((dim, K + 1), np.inf)
        upper[:, K] = 0.0
        upper[:3, K] = [term.max_move_m, term.max_move_m, term.max_turn_rad]
        return -upper, upper

    def stance_report(self, x: np.ndarray) -> dict | None:
        """Where the decision ``x`` has the robot stand, and how far that is from q0's stance."""
        if self.stance_term is None:
            return None
        move = np.asarray(x)[:3, -1]
        base = self.start_posture(move)[list(STANCE_ROWS)]
        return {"base_x": float(base[0]), "base_y": float(base[1]), "base_yaw": float(base[2]),
                "origin": [float(v) for v in self.stance_term.origin],
                "moved_m": float(np.hypot(*move[:2])), "turned_rad": float(move[2])}

    def term_values(self, attractors: np.ndarray) -> TermValues:
        return self.values_of_terms(np.array(self.terms(attractors)).ravel())

    def values_of_terms(self, c: np.ndarray) -> TermValues:
        """The TermValues of the unweighted terms ``c`` (in ``term_names`` order)."""
        return TermValues(dict(zip(self.term_names, c.tolist())), float(self.weights @ c))
