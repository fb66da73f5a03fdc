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
from ..progress import progress_bar
from ..scene.arrangements import map_arrangement
from ..scene.robot_contacts import MeshScene
from ..taskmaps.families import grasp_family
from .codegen import NumericFunction
from .costs import STANCE_ROWS, ExactTarget, StanceStep, parameter_values
from .map_cost import MapSurface, MapTarget, NearestGrasp, PlacedMap
from .motion_model import VERDICT_EXACT_WITHIN_M, MotionModel, cached_model, collision_layout, keep_model, model_key


@dataclass
class TermValues:
    """Unweighted values of every cost term, and the weighted total."""

    values: dict[str, float]
    total: float


def farthest_points(points: np.ndarray, n: int) -> np.ndarray:
    """Indices of n points spread over ``points`` (greedy farthest-point sampling,
    starting at the point nearest the centroid)."""
    n = min(n, len(points))
    chosen = [int(np.argmin(np.linalg.norm(points - points.mean(axis=0), axis=1)))]
    d = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < n:
        chosen.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return np.array(chosen)


ROLL_SEEDS = 8  # rolls about an exact target's grasp axis tried for the initial guess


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


class ReachGraph:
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

    def __init__(self, problem: "ReachProblem", *, compile: bool = False, verbose: bool = False,  # noqa: F821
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
        self.start_allowance_m = self._check_start_posture()  # before any compile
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

    def place_map(self, position: np.ndarray, R: np.ndarray) -> PlacedMap:
        """The problem's task map placed with its object at (position, R) in the world."""
        robot, term = self.problem.robot, self.map_term
        roll = self.problem.controller_config.hand_roll
        placed = PlacedMap(self.task_map, np.asarray(position, float), R, robot.grasp_axis,
                           term.axis_weight, robot.approach_axis if roll else None,
                           term.min_robustness)
        if term.clear_of:
            placed.blocked = self._grasps_blocked(placed, R, term.clear_of)
        if term.surface_halfwidth > 0:
            if self._map_family is None:  # the object's grasp family, as the map was learned
                self._map_family = grasp_family(map_arrangement(self.task_map.meta))
            placed.surface = MapSurface(placed, self._map_family, term.surface_halfwidth, R,
                                        robot.grasp_axis, robot.approach_axis)
        elif placed.blocked.size:  # no continuum: the pull is to the nearest clear grasp
            placed.drop_blocked()
        return placed

    def _grasps_blocked(self, placed: PlacedMap, R_obj: np.ndarray,
                        obstacles: tuple[str, ...]) -> np.ndarray:
        """Indices of the map's grasps at which one of the hand's capsules (rigid in the
        hand frame: the fingers are not in q) would cut one of the ``obstacles``' SSVs."""
        ctx, robot, capsules = self.context, self.problem.robot, self.collision.capsules
        unknown = [o for o in obstacles if o not in ctx.scene_ssvs]
        if unknown:
            raise ProblemError(f"{self.map_term.name}: clear_of names {unknown}, not in the scene; "
                               f"its objects are: {sorted(ctx.scene_ssvs)}")
        roles = robot.segment_roles({c.name: c.frame for c in capsules.values()})
        hand = [capsules[name] for name, role in roles.items() if role == "hand"]
        q0 = self.problem.q0
        p_h, R_h = (np.array(v) for v in self.tree.frame_pose(robot.hand_frame)(q0))
        ends = np.zeros((2, len(hand), 3))  # each capsule's two ends in the hand frame
        for k, c in enumerate(hand):
            p_l, R_l = (np.array(v) for v in self.tree.frame_pose(c.frame)(q0))
            for j, end in enumerate((c.a, c.b)):
                ends[j, k] = R_h.T @ (p_l.ravel() + R_l @ end - p_h.ravel())
        rotations = np.einsum("ij,njk->nik", R_obj, placed.task_map.rotations())
        n, m = len(rotations), len(hand)
        # Every hand capsule at every grasp, in the world: 3 × (n·m) ends.
        A, B = ((placed.positions[:, None, :] + np.einsum("nij,mj->nmi", rotations, e)).reshape(-1, 3).T
                for e in ends)
        radii = np.tile([c.radius for c in hand], n)
        blocked = np.zeros(n, bool)
        for ssv in (name for o in obstacles for name in ctx.scene_ssvs[o]):
            d = self.collision.capsule_distances(A, B, radii, ssv, self.env_values)
            blocked |= (d.reshape(n, m) < 0).any(axis=1)
        return np.flatnonzero(blocked)

    def structure_key(self) -> str:
        """The key of the compiled step (:func:`motion_model.structure_key`)."""
        return self.model.structure_key()

    def _check_start_posture(self) -> np.ndarray:
        """Refuse a scene that cuts the robot's start posture; return, per SSV pair, how
        far the capsule model overlaps at the start where the real meshes do not.

        The capsules enclose the meshes, so at q0 a pair can overlap by a few
        millimetres while the meshes are clear. Only then are the URDF meshes
        consulted (coal, exact): a real contact is a ProblemError naming the links,
        the objects and the depth; otherwise that start overlap is each pair's
        allowance in the verdict (it counts as a penetration only deeper than that).
        """
        if self.collision is None or not self.collision.pairs:
            return np.zeros(0)
        problem = self.problem
        d0 = np.array(self.collision.distances(problem.q0, self.env_values)).ravel()
        if d0.min() >= 0 or not problem.scene.objects:
            return np.minimum(d0, 0.0)
        meshes = MeshScene(problem.robot, list(problem.scene.objects.values()),
                           target=problem.target_object)
        contacts = sorted((d, a, b) for d, a, b in meshes.distances(problem.q0) if d <= 0)
        if contacts:
            where = "; ".join(f"{a} is {1000 * -d:.1f} mm inside {b}" for d, a, b in contacts[:5])
            raise ProblemError(f"the scene cuts the robot's start posture ({len(contacts)} mesh "
                               f"contact(s)): {where}; move those objects away from the robot")
        return np.minimum(d0, 0.0)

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

    def _central_grasp(self) -> int:
        """The usable map grasp nearest to the map's centroid."""
        pm = self.placed_map
        P = pm.positions[pm.usable]
        return int(pm.usable[np.argmin(np.linalg.norm(P - P.mean(axis=0), axis=1))])

    def _initial_stance(self, goal: np.ndarray, target: list) -> np.ndarray:
        """The free stance's move that the descent starts from: of six stances on the
        line from q0's toward ``goal`` (a task point; ``target``: its map target, if
        any), up to ``max_move_m``, the one whose straight reach to it costs least."""
        ahead = goal[:2] - self.problem.q0[:2]
        ahead /= max(float(np.linalg.norm(ahead)), 1e-9)
        moves = [np.array([*(t * ahead), 0.0]) for t in np.linspace(0.0, self.stance_term.max_move_m, 6)]
        X = [self.decision(self.rollout.initial_attractors(self.start_posture(m), goal), m) for m in moves]
        P = [np.repeat(np.asarray(t)[:, None], len(X), axis=1) for t in target]
        costs = np.array(self._cost_p.map(len(X), "thread", 2)(np.hstack(X), *P)).ravel()
        return moves[int(np.argmin(costs))]

    def initial_guess(self) -> np.ndarray:
        """The initial attractors: a straight line to the goal point.

        The goal's roll about the grasp axis is a choice: :data:`ROLL_SEEDS` rolls
        are scored with the full cost and the cheapest starts the descent.
        With a task map the goal is itself a choice: straight-line reaches to
        ``map_term.seeds`` map grasps spread over the map (farthest-point
        sampling in the embedding) are scored with the full cost, then the
        ``map_term.refine`` grasps nearest to each of the ``refine_best`` cheapest, and the
        cheapest of all starts the descent. The NN pull is sticky between
        neighbouring grasps, so this coarse pass is what lets distant parts of
        the map compete; ``seed_costs`` keeps every score. (40 seeds and 16
        neighbours of each of the 3 cheapest pick the same grasp as scoring every
        grasp on 21 of 21 map problems, with 55–77 reaches scored instead of
        119–215: ``benchmarks/seed_scoring.py``.)

        With a free stance the goals are scored from q0's stance first; then
        stances toward the best goal are scored with the reach to it
        (:meth:`_initial_stance`), and if one of them wins the goals are scored
        again from there.
        """
        x, goal, target = self._scored_start(None)
        if self.stance_term is None:
            return x
        move = self._initial_stance(goal, target)
        return self._scored_start(move)[0] if np.any(move) else x

    def _scored_start(self, move: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, list]:
        """The cheapest scored straight reach from the stance moved by ``move`` (see
        :meth:`initial_guess`): its decision, its goal task point and its map target
        (empty without a map)."""
        q0 = self.start_posture(move)
        x_start = np.array(self.controller.hand_task(q0)).ravel()  # once, for every reach

        def reach(goal: np.ndarray) -> np.ndarray:
            return self.decision(self.rollout.initial_attractors(q0, goal, x_start), move)

        if self.placed_map is None:
            goal = self.goal_task_point()
            if self.controller.TASK_DIM < 6:
                return reach(goal), goal, []
            # The target fixes the grasp axis but not the roll about it: the hand may close
            # around the object from above or below, so straight-line reaches with rolls all
            # around the axis are scored, the initial posture's roll first.
            goals = [np.array([*goal[:5], np.arctan2(np.sin(roll), np.cos(roll))])
                     for roll in goal[5] + np.linspace(0.0, 2 * np.pi, ROLL_SEEDS, endpoint=False)]
            X = [reach(g) for g in goals]
            costs = np.array(self._cost_p.map(len(X), "thread", 2)(np.hstack(X))).ravel()
            best = int(np.argmin(costs))
            return X[best], goals[best], []
        pm, term = self.placed_map, self.map_term
        if term.seeds == 1 and term.seed_rule == "turned":
            seeds = np.array([self._turned_seed(q0)])
        else:
            seeds = pm.usable[farthest_points(pm.points[pm.usable], term.seeds)]
        costs = self._score_reaches(seeds, reach, "scoring map seeds")
        if term.seeds > 1 and term.refine > 0:  # then around the cheapest few
            near = {int(j) for i in sorted(costs, key=costs.get)[:term.refine_best]
                    for j in pm.nearest_k(pm.points[i], term.refine)[1]}
            costs.update(self._score_reaches(np.array(sorted(near - set(costs)), dtype=int), reach,
                                             "scoring their neighbours"))
        self.seed_costs = costs
        best = min(costs, key=costs.get)
        return reach(self.map_task_point(best)), self.map_task_point(best), [pm.points[best]]

    TURNED_SEED_POOL = 16  # central grasps the "turned" seed rule chooses among

    def _turned_seed(self, q0: np.ndarray) -> int:
        """The one seed of ``seed_rule="turned"``: of the usable grasps nearest the centre of
        the map's positions, the one whose grasp axis and approach direction are nearest
        the hand's at ``q0``. The centroid rule's grasp may be turned far from the start
        (a 2.9 rad roll on the basket), and its straight reach then ends off the map."""
        pm = self.placed_map
        P = pm.positions[pm.usable]
        central = pm.usable[np.argsort(np.linalg.norm(P - P.mean(axis=0), axis=1))[:self.TURNED_SEED_POOL]]
        hand = np.array(self.model.hand_pose(q0)).ravel()
        turn = np.linalg.norm(pm.axes[central] - hand[3:6], axis=1) ** 2
        if pm.approaches is not None:
            turn += np.linalg.norm(pm.approaches[central] - hand[6:9], axis=1) ** 2
        return int(central[np.argmin(turn)])

    def _score_reaches(self, grasps: np.ndarray, reach: Callable[[np.ndarray], np.ndarray],
                       description: str) -> dict[int, float]:
        """The cost of the straight reach to each map grasp in ``grasps`` (batched, two
        threads), with a progress bar on a terminal."""
        pm = self.placed_map
        X = [reach(self.map_task_point(i)) for i in grasps]
        bar = progress_bar(len(grasps), description, quiet=not self._verbose, unit="reach")
        chunk = max(len(grasps), 1) if bar is None else 32  # one batched call, unless a bar shows progress
        costs: list[float] = []
        for start in range(0, len(grasps), chunk):
            part = grasps[start:start + chunk]
            batch = self._cost_p.map(len(part), "thread", 2)
            costs += np.array(batch(np.hstack(X[start:start + chunk]), pm.points[part].T)).ravel().tolist()
            if bar is not None:
                bar.update(len(part))
        if bar is not None:
            bar.close()
        return dict(zip(np.asarray(grasps).tolist(), costs))

    def goal_position(self) -> np.ndarray | None:
        """Where the reach goes [m, world]: the exact target, else the grasped object's
        (or the map's object's) origin; None without either."""
        targets = [t for t in self.problem.costs.terms if isinstance(t, ExactTarget)]
        if targets:
            return np.asarray(targets[0].position, float)
        name = self.map_term.scene_object if self.map_term is not None else self.problem.target_object
        return None if name is None else np.asarray(self.problem.scene[name].p, float)

    def shifted_attractors(self, attractors: np.ndarray, previous: "ReachGraph") -> np.ndarray:
        """A warm start: ``attractors`` solved for ``previous``, moved with the goal.

        Attractor k of K moves by (k+1)/K of the goal's displacement from
        ``previous`` to this graph, so the last one follows the object and the
        first barely moves off the start. After a 5 cm move this lands within
        3 % of a cold solve's cost (0.1 % with a map; ``benchmarks/solve.py``);
        unshifted, the old attractors miss an exact target by the whole move.
        """
        x = np.array(attractors, dtype=float)
        require(x.shape == self.x0.shape, f"attractors must be {self.x0.shape[0]} × "
                f"{self.x0.shape[1]}; got {x.shape}")
        new, old = self.goal_position(), previous.goal_position()
        if new is None or old is None:
            return x
        K = self.problem.attractor_config.attractors
        x[:3, :K] += (new - old)[:, None] * (np.arange(1, K + 1) / K)[None, :]
        return x

    def attractors_toward(self, x: np.ndarray, task_point: np.ndarray,
                          hand_end: np.ndarray) -> np.ndarray:
        """The decision ``x`` with its attractors moved by the hand's offset from
        ``hand_end`` (its final task value under ``x``) to ``task_point``: attractor k of
        K by (k+1)/K of it, as :meth:`shifted_attractors` moves them with a goal, the
        angles' offsets wrapped to (−π, π]."""
        x = np.array(x, dtype=float)
        d = np.asarray(task_point, float) - np.asarray(hand_end, float)
        d[3:] = np.arctan2(np.sin(d[3:]), np.cos(d[3:]))
        K = self.problem.attractor_config.attractors
        x[:len(d), :K] += d[:, None] * (np.arange(1, K + 1) / K)[None, :]
        return x

    def goal_task_point(self) -> np.ndarray:
        """Where the initial attractors lead: the exact target, else the grasped object."""
        targets = [t for t in self.problem.costs.terms if isinstance(t, ExactTarget)]
        if targets:
            return self.task_point(np.asarray(targets[0].position), np.asarray(targets[0].axis))
        if self.placed_map is not None:
            return self.map_task_point(self._central_grasp())
        if self.problem.target_object is not None:
            obj = self.problem.scene[self.problem.target_object]
            return self.task_point(obj.p, getattr(obj, "axis", obj.R[:, 1]))
        raise ProblemError("the problem has no target: add an ExactTarget cost or an object "
                           "with add_object(..., grasp=True)")

    def task_point(self, position: np.ndarray, axis: np.ndarray,
                   approach: np.ndarray | None = None) -> np.ndarray:
        """The hand task point [x, y, z, φ, θ(, ρ)] of a position, grasp axis and
        approach direction; without an approach the roll is the initial posture's."""
        R_ref = np.asarray(self.controller.config.polar_frame)
        a = R_ref.T @ (axis / np.linalg.norm(axis))
        point = [*position, np.arctan2(a[1], a[0]), np.arctan2(np.hypot(a[0], a[1]), a[2])]
        if self.controller.TASK_DIM == 6:
            if approach is None:
                point.append(float(self.controller.hand_task(self.problem.q0)[5]))
            else:
                n = R_ref.T @ np.asarray(approach, float)
                e2 = np.array([-a[1], a[0], 0.0])
                # e2 × a written out, as np.cross computes it (bit for bit), at a
                # twentieth of its time: the map's seeds take 93 of these a build.
                e2_x_a = np.array([a[0] * a[2], a[1] * a[2], -a[1] * a[1] - a[0] * a[0]])
                point.append(np.arctan2(n @ e2, n @ e2_x_a))
        return np.array(point)

    def map_task_point(self, index: int) -> np.ndarray:
        """The hand task point of the placed map's grasp ``index``."""
        pm = self.placed_map
        approach = pm.approaches[index] if pm.approaches is not None else None
        return self.task_point(pm.positions[index], pm.axes[index], approach)

    def term_values(self, attractors: np.ndarray) -> TermValues:
        return self.values_of_terms(np.array(self.terms(attractors)).ravel())

    def values_of_terms(self, c: np.ndarray) -> TermValues:
        """The TermValues of the unweighted terms ``c`` (in ``term_names`` order)."""
        return TermValues(dict(zip(self.term_names, c.tolist())), float(self.weights @ c))
