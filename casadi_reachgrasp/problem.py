"""The reaching problem: definition (``ReachProblem``) and its CasADi graph (``ReachGraph``).

Building is separate from solving: ``ReachProblem.build()`` returns the graph
C(x*) and dC/dx* as named ``casadi.Function`` objects, which can be
inspected, tested and code-generated before any solver runs.

Example::

    problem = ReachProblem("g1_with_hands", steps=100, attractors=12)
    stick, fixtures = arrangement("cylinder").placed(position=(0.38, -0.15, 0.52))
    for fixture in fixtures:
        problem.add_object(fixture)
    problem.add_object(stick, grasp=True)
    problem.add_cost(JointLimits(weight=1.0))
    problem.add_cost(Collision(weight=1e4, margin_m=0.03))
    problem.add_cost(ExactTarget(position=stick.position, axis=stick.axis))
    graph = problem.build()
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .collision import CollisionModel, fit_robot_capsules
from .controller import ControllerConfig, WholeBodyController
from .costs import (
    BuildContext,
    Collision,
    CostStack,
    CostTerm,
    ExactTarget,
    default_collision_pairs,
)
from .exceptions import ProblemError, ReachGraspError, is_integer, is_number, require
from .kinematics import KinematicTree
from .map_cost import MapTarget, NearestGrasp, PlacedMap
from .robot import Robot, load_robot
from .rollout import AttractorConfig, Rollout
from .scene import Scene, SceneObject
from .ssv import segment_segment_distance


def with_overrides(defaults: dict, overrides: dict) -> dict:
    """``defaults`` updated by ``overrides``; an unknown key raises, listing the valid ones."""
    unknown = set(overrides) - set(defaults)
    if unknown:
        raise ValueError(f"unknown overrides {sorted(unknown)}; valid keys are: {sorted(defaults)}")
    return {**defaults, **overrides}


def add_motion_costs(problem: "ReachProblem", o: dict) -> None:
    """The reference problems' motion terms, weighted by ``o``'s ``w_*`` and ``margin_m`` keys."""
    from .costs import FinalHandVelocity, JointLimits, JointRange, PathLength

    problem.add_cost(JointLimits(weight=o["w_joint_limits"]))
    problem.add_cost(JointRange(weight=o["w_joint_range"]))
    problem.add_cost(Collision(weight=o["w_collision"], margin_m=o["margin_m"]))
    problem.add_cost(PathLength(weight=o["w_path"]))
    problem.add_cost(FinalHandVelocity(weight=o["w_velocity"]))


class ReachProblem:
    """A reaching motion to define: robot, scene, cost terms, discretisation.

    Args:
        robot: example-robot-data name, URDF path or a loaded :class:`Robot`.
        hand: the hand that reaches, ``"right"`` or ``"left"`` (for a loaded
            Robot, its ``active_hand`` must match).
        steps: T, controller steps.
        attractors: K, attractor points (hand task coordinates each).
        duration_s: duration of the motion [s]; Δt = duration_s / T.
        controller: gains of the whole-body controller.
        stiffness: attractor gain a per step.
        q0: initial configuration (default: the robot's standing posture).
        name: problem name, reported in results.
    """

    def __init__(self, robot: str | Robot = "g1_with_hands", *, hand: str = "right", steps: int = 100,
                 attractors: int = 12, duration_s: float = 2.0,
                 controller: ControllerConfig | None = None, stiffness: float = 0.1,
                 q0: np.ndarray | None = None, name: str = "reach") -> None:
        require(is_integer(steps) and steps >= 2,
                f"steps (T) must be an integer ≥ 2; got {steps!r}")
        require(is_integer(attractors) and 1 <= attractors <= steps,
                f"attractors (K) must be an integer from 1 to steps ({steps}); got {attractors!r}")
        require(is_number(duration_s) and duration_s > 0,
                f"duration_s must be a positive number of seconds; got {duration_s!r}")
        require(is_number(stiffness) and 0 < stiffness <= 1,
                f"stiffness (the attractor gain a per step) must lie in (0, 1]; got {stiffness!r}")
        require(isinstance(name, str) and bool(name), f"name must be a non-empty string; got {name!r}")
        if isinstance(robot, Robot):
            require(robot.active_hand == hand, f"the robot was loaded with active_hand="
                    f"{robot.active_hand!r} but the problem asks for hand={hand!r}")
            self.robot = robot
        else:
            self.robot = load_robot(robot, active_hand=hand)
        self.attractor_config = AttractorConfig(steps=steps, attractors=attractors, stiffness=stiffness)
        self.controller_config = controller or ControllerConfig()
        self.duration_s = duration_s
        self.name = name
        self.scene = Scene()
        self.costs = CostStack()
        self.target_object: str | None = None
        self.arrangement: dict | None = None  # which reference arrangement, placed where
        self.q0 = self.robot.q_default.copy() if q0 is None else np.asarray(q0, dtype=float)
        if self.q0.shape != (self.robot.nq,) or not np.isfinite(self.q0).all():
            raise ProblemError(f"q0 must hold {self.robot.nq} finite entries: {self.robot.names}")

    @property
    def dt(self) -> float:
        return self.duration_s / self.attractor_config.steps

    def add_object(self, obj: SceneObject, *, grasp: bool = False) -> SceneObject:
        """Add a scene object; ``grasp=True`` marks the object the hand reaches for."""
        self.scene.add(obj)
        if grasp:
            self.target_object = obj.name
        return obj

    def add_arrangement(self, name: str, position: tuple[float, float, float],
                        yaw: float = 0.0, support_yaw: float | None = None) -> SceneObject:
        """Place a reference object arrangement (``cylinder``, ``basket``): its
        fixtures, and the object as the one to grasp. Returns the object.

        ``yaw`` turns the object and its fixtures; with ``support_yaw`` the tables
        keep that yaw instead (:meth:`Arrangement.placed`)."""
        from .scene import arrangement

        obj, fixtures = arrangement(name).placed(tuple(position), yaw, support_yaw=support_yaw)
        for fixture in fixtures:
            self.add_object(fixture)
        self.add_object(obj, grasp=True)
        self.arrangement = {"arrangement": name, "position": [float(v) for v in position],
                            "yaw": float(yaw), "support_yaw": support_yaw}
        return obj

    def add_cost(self, term: CostTerm) -> CostTerm:
        """Add a named, weighted cost term."""
        return self.costs.add(term)

    def build(self, *, compile: bool = False, verbose: bool = False) -> "ReachGraph":
        """Turn the problem into its CasADi graph (no solver runs)."""
        return ReachGraph(self, compile=compile, verbose=verbose)


@dataclass
class TermValues:
    """Unweighted values of every cost term, and the weighted total."""

    values: dict[str, float]
    total: float


def _capsules_at(robot: Robot, capsules, q: np.ndarray) -> dict[str, tuple]:
    """Each capsule's world endpoints and radius at configuration q (Pinocchio)."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(q))
    out = {}
    for c in capsules:
        M = data.oMf[robot.model.getFrameId(c.frame)]
        out[c.name] = (ca.DM(M.act(c.a)), ca.DM(M.act(c.b)), c.radius)
    return out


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


class ReachGraph:
    """The transcribed problem: C(x*), dC/dx* and the motion, as CasADi Functions.

    Attributes:
        rollout: the attractor rollout (one mapaccum).
        terms: ``attractors -> c`` (unweighted term values, in ``term_names`` order).
        cost: ``attractors -> C`` (weighted sum).
        cost_grad: ``attractors -> (C, dC/dx*, c, hand_T)``, by reverse-mode AD
            (one forward rollout, then the explicit adjoint sweep of
            :meth:`Rollout.adjoint`); hand_T is the final hand position, grasp
            axis and approach direction (world, 9 values).
        placed_map: the task map at the object's pose, for a MapTarget term.
        motion: ``attractors -> (Q, X, H)``: joint and task trajectories and the
            actual hand task values φ(q_t).
        distances: ``attractors -> D`` (pairs × (T+1)) signed SSV distances [m].
        x0: initial attractors (:meth:`initial_guess`).
    """

    def __init__(self, problem: ReachProblem, *, compile: bool = False, verbose: bool = False) -> None:
        t_start = time.perf_counter()
        self.problem = problem
        robot = problem.robot
        if not problem.costs.terms:
            raise ProblemError("the problem has no cost terms; add some with add_cost(...)")
        self.tree = tree = KinematicTree(robot)
        q = tree.q
        axis = tree.frame_pose_expr(robot.hand_frame)[1] @ ca.DM(robot.grasp_axis)
        hand_axis = ca.Function("hand_axis", [q], [axis], ["q"], ["a"])

        self.collision = None
        collision_terms = [t for t in problem.costs.terms if isinstance(t, Collision)]
        if collision_terms or problem.scene.objects:
            term = collision_terms[0] if collision_terms else Collision()
            self.collision = self._collision_model(term.margin_m, term.hand_margin_m)
        self.start_allowance_m = self._check_start_posture()
        has_pairs = self.collision is not None and bool(self.collision.pairs)
        avoidance = self.collision.penalty if has_pairs else None
        self.controller = controller = WholeBodyController(tree, problem.controller_config, avoidance)
        # The scene enters the graph as one input vector (empty without pairs). Stage
        # terms are MX expressions of q, so the collision pairs stay small functions.
        self.env_values = self.collision.env_values if has_pairs else np.zeros(0)
        env = ca.MX.sym("env", self.env_values.size)
        ctx = BuildContext(tree, controller, self.collision, problem.dt, hand_axis, env=env)
        self.context = ctx
        self.placed_map = self.map_term = None
        map_terms = [t for t in problem.costs.terms if isinstance(t, MapTarget)]
        if len(map_terms) > 1:
            raise ProblemError("a problem takes one MapTarget term")
        if map_terms:
            term = self.map_term = map_terms[0]
            task_map = term.load(f"{robot.name}_{robot.active_hand}")
            obj = problem.scene[term.scene_object]
            roll = problem.controller_config.hand_roll
            self.placed_map = PlacedMap(task_map, obj.p, obj.R, robot.grasp_axis, term.axis_weight,
                                        robot.approach_axis if roll else None)
            R_hand = tree.frame_pose_expr(robot.hand_frame)[1]
            parts = [tree.position_task(robot.hand_frame)(q), np.sqrt(term.axis_weight) * hand_axis(q)]
            if roll:
                parts.append(np.sqrt(term.axis_weight) * R_hand @ ca.DM(robot.approach_axis))
            ctx.hand_embedding = ca.Function("hand_embedding", [q], [ca.vertcat(*parts)], ["q"], ["e"])
            ctx.map_target = ca.MX.sym("map_target", self.placed_map.dim)

        terms = problem.costs.terms
        q_m = ca.MX.sym("q", robot.nq)
        stage_exprs = [(i, t.stage(ctx, q_m)) for i, t in enumerate(terms)]
        stage_exprs = [(i, e) for i, e in stage_exprs if e is not None]
        self._stage_terms = [terms[i] for i, _ in stage_exprs]
        stage = ca.Function("stage_terms", [q_m, env], [ca.vertcat(*[e for _, e in stage_exprs])
                                                        if stage_exprs else ca.MX.zeros(0, 1)],
                            ["q", "env"], ["terms"])
        self.build_s = 0.0
        self.compile_s = 0.0
        self.compiled = False
        compile_with, compile_steps = self._compiler(verbose) if compile else (None, None)
        self.rollout = Rollout(controller, problem.attractor_config, stage=stage,
                               compile_with=compile_steps)

        # Every term is a function of the rolled-out trajectories (Q, X, S).
        T, K = problem.attractor_config.steps, problem.attractor_config.attractors
        Q_s = ca.MX.sym("Q", robot.nq, T + 1)
        X_s = ca.MX.sym("X", controller.TASK_DIM, T + 1)
        S_s = ca.MX.sym("S", len(stage_exprs), T + 1)
        values: list[ca.MX | None] = [None] * len(terms)
        for row, (i, _) in enumerate(stage_exprs):
            values[i] = problem.dt * ca.sum2(S_s[row, :])
        for i, t in enumerate(terms):
            if values[i] is None:
                values[i] = t.trajectory(ctx, Q_s, X_s)
                if values[i] is None:
                    raise ProblemError(f'cost term "{t.name}" defines neither stage() nor trajectory()')
        self.term_names = [t.name for t in terms]
        self.weights = np.array([t.weight for t in terms])
        W_s = ca.MX.sym("weights", len(terms))
        c_traj = ca.vertcat(*values)
        # The final hand pose: position, grasp axis and approach direction (world).
        R_hand = tree.frame_pose_expr(robot.hand_frame)[1]
        hand_pose = ca.Function("hand_pose", [q], [ca.vertcat(
            tree.position_task(robot.hand_frame)(q), hand_axis(q), R_hand @ ca.DM(robot.approach_axis))])
        hand_T = hand_pose(Q_s[:, -1])
        # Inputs, not constants: the weights, the terms' parameters (a target pose) and
        # the map target, looked up between the forward and the backward pass.
        self.parameter_values = [v for _, v in ctx.parameters.values()]
        params = [W_s, *(sym for sym, _ in ctx.parameters.values())]
        if ctx.map_target is not None:
            params.append(ctx.map_target)
        trajectory_cost = ca.Function(
            "trajectory_cost", [Q_s, X_s, S_s, *params], [ca.dot(W_s, c_traj), c_traj, hand_T],
            ["Q", "X", "S"] + [p.name() for p in params], ["C", "c", "hand_T"])

        # The forward rollout, the trajectory's cost and the backward sweep depend on the
        # problem's structure alone; its numbers (q0, the scene, the weights, the
        # targets) are bound to them in _wrap.
        self._forward = self.rollout.function
        self._trajectory_cost = compile_with([trajectory_cost])[0] if compile_with else trajectory_cost
        self._adjoint = self.rollout.adjoint(trajectory_cost, "adjoint")
        A = ca.MX.sym("attractors", controller.TASK_DIM, K)
        Q, X, _ = self._forward(ca.DM(problem.q0), A, ca.DM(self.env_values))
        self.final_hand = ca.Function("final_hand", [A], [hand_pose(Q[:, -1])],
                                      ["attractors"], ["hand_T"])
        self._wrap()
        hand = controller.hand_task.map(Q.size2())(Q)
        self.motion = ca.Function("motion", [A], [Q, X, hand], ["attractors"], ["Q", "X", "hand"])
        if has_pairs:
            D = self.collision.distances.map(Q.size2())(Q, ca.repmat(ca.DM(self.env_values), 1, Q.size2()))
        else:
            D = ca.MX.zeros(0, Q.size2())
        self.distances = ca.Function("ssv_distances_traj", [A], [D], ["attractors"], ["D"])
        self.build_s = time.perf_counter() - t_start - self.compile_s
        t_seed = time.perf_counter()
        self.seed_costs: dict[int, float] = {}
        self.x0 = self.initial_guess()
        self.build_s += time.perf_counter() - t_seed  # scoring the map's seeds is part of the build

    def _collision_model(self, margin_m: float, hand_margin_m: float) -> CollisionModel:
        problem, robot = self.problem, self.problem.robot
        capsules = fit_robot_capsules(robot)
        names = [c.name for c in capsules]
        if not capsules:
            raise ProblemError(f"robot {robot.name} has no collision capsules, so nothing keeps "
                               "it off the scene: give RobotSpec.capsules, or drop the scene "
                               "objects and the Collision term")
        scene = problem.scene.ssvs()
        # Roles from the kinematic tree: the reaching arm and hand against the body.
        roles = robot.segment_roles({c.name: c.frame for c in capsules})
        hand = tuple(n for n in names if roles[n] == "hand")
        arm = tuple(n for n in names if roles[n] == "arm")
        body = tuple(n for n in names if roles[n] == "body")
        if not hand:
            raise ProblemError(f"no collision capsule covers the {robot.active_hand} hand of "
                               f"{robot.name}: a reach with it would not see obstacles; give "
                               "RobotSpec.capsules a segment of the hand's links")
        target = problem.target_object
        target_ssvs = set(problem.scene[target].ssvs()) if target else set()
        pairs = default_collision_pairs(names, list(scene), hand_capsules=hand, arm_capsules=arm,
                                        body_capsules=body, target_ssvs=target_ssvs,
                                        margin_m=margin_m, hand_margin_m=hand_margin_m)
        # Self pairs already within their margin in the start posture are neighbours (the
        # upper arm at the torso's shoulder): always that close, never a collision, and
        # their penalty would only push the arm away from its own shoulder.
        start = _capsules_at(robot, capsules, problem.q0)
        pairs = [p for p in pairs if p.other not in start or
                 segment_segment_distance(*start[p.robot_capsule][:2], *start[p.other][:2])
                 - start[p.robot_capsule][2] - start[p.other][2] > p.margin_m]
        return CollisionModel(self.tree, capsules, scene, pairs)

    def _check_start_posture(self) -> np.ndarray:
        """Refuse a scene that cuts the robot's start posture; return, per SSV pair, how
        far the capsule model overlaps at the start where the real meshes do not.

        The capsules enclose the meshes, so at q0 a pair can overlap by a few
        millimetres while the meshes are clear. Only then are the URDF meshes
        consulted (coal, exact): a real contact is a ProblemError naming the links,
        the objects and the depth; otherwise that start overlap is each pair's
        allowance in the verdict (it counts as a penetration only deeper than that).
        """
        from .check import MeshScene

        if self.collision is None or not self.collision.pairs:
            return np.zeros(0)
        problem = self.problem
        d0 = np.array(self.collision.distances(problem.q0, self.collision.env_values)).ravel()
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
        """cost, terms, cost_grad of the attractors alone: this problem's numbers bound
        to the structural functions; one forward rollout, then the map target, if any
        (the nearest map grasp to the final hand pose, looked up by the NearestGrasp
        Callback), then the cost and the backward sweep."""
        A = ca.MX.sym("attractors", *self._forward.sparsity_in(1).shape)
        q0, env = ca.DM(self.problem.q0), ca.DM(self.env_values)
        fixed = [ca.DM(self.weights), *(ca.DM(v) for v in self.parameter_values)]
        Q, X, S = self._forward(q0, A, env)
        P = [ca.MX.sym(p.name(), p.sparsity()) for p in
             ([self.context.map_target] if self.placed_map is not None else [])]
        # With the map target as an input: the initial guess scores seeds with it.
        self._cost_p = ca.Function("cost_p", [A, *P], [self._trajectory_cost(Q, X, S, *fixed, *P)[0]])
        params = []
        if self.placed_map is not None:
            self.nearest = NearestGrasp(self.placed_map)
            params = [self.nearest(self.context.hand_embedding(Q[:, -1]))]
        C, c, _ = self._trajectory_cost(Q, X, S, *fixed, *params)
        self.cost = ca.Function("cost", [A], [C], ["attractors"], ["C"])
        self.terms = ca.Function("cost_terms", [A], [c], ["attractors"], ["c"])
        self.final_embedding = None
        if self.placed_map is not None:
            self.final_embedding = ca.Function("final_embedding", [A],
                                               [self.context.hand_embedding(Q[:, -1])])
        self.cost_grad = ca.Function("cost_grad", [A],
                                     self._adjoint.call([A, Q, X, S, q0, env, *fixed, *params]),
                                     ["attractors"], ["C", "dC_dx", "c", "hand_T"])

    def structure_key(self) -> str:
        """Everything the controller step and its adjoint depend on: the package's code,
        the robot's files and spec, the hand, the controller and attractor settings,
        the stage terms (weights aside: they apply outside the step), the capsules,
        the collision pairs with their margins and the kinds of the scene's SSVs.
        Not the placement, the start posture, targets or weights: those are inputs."""
        from .codegen import code_fingerprint

        problem, robot = self.problem, self.problem.robot

        def described(term: CostTerm) -> str:
            try:
                return repr(dataclasses.replace(term, weight=0.0))
            except TypeError:  # not a dataclass: its repr may hold its id, a safe miss
                return repr(term)

        collision = None
        if self.collision is not None:
            collision = ([(c.name, c.frame, c.a.tolist(), c.b.tolist(), c.radius)
                          for c in self.collision.capsules.values()],
                         [(p.robot_capsule, p.other, p.margin_m) for p in self.collision.pairs],
                         [(name, type(ssv).__name__) for name, ssv in self.collision.scene_ssvs.items()])
        parts = [code_fingerprint(), robot.content_hash(), robot.name, robot.active_hand,
                 repr(robot.spec), repr(problem.controller_config), problem.attractor_config.stiffness,
                 problem.dt, [described(t) for t in self._stage_terms], collision]
        return hashlib.sha256(json.dumps(parts, default=repr).encode()).hexdigest()

    def _compiler(self, verbose: bool):
        """Two compilers, timed in ``compile_s``: functions -> the same compiled to C
        (cached by their serialisation), and a builder of the step functions -> them
        compiled (cached by :meth:`structure_key`, so that a known structure skips
        building them). Without a C compiler both are None; if a compile fails the
        functions run uncompiled, and ``compiled`` is False."""
        from .codegen import compile_functions, compiled_by_structure, compiler

        if compiler() is None:
            if verbose:
                print("no C compiler found: running uncompiled (set $CC to compile)")
            return None, None
        self.compiled = True

        def timed(compile_, fallback):
            t = time.perf_counter()
            try:
                return compile_()
            except ReachGraspError as err:
                if verbose:
                    print(f"running uncompiled: {err}")
                self.compiled = False
                return fallback()
            finally:
                self.compile_s += time.perf_counter() - t

        def compile_all(fns: list[ca.Function]) -> list[ca.Function]:
            return timed(lambda: compile_functions(fns, verbose=verbose), lambda: fns)

        def compile_steps(build):
            return timed(lambda: compiled_by_structure(self.structure_key(), build, verbose=verbose),
                         lambda: (build(), False))

        return compile_all, compile_steps

    def initial_guess(self) -> np.ndarray:
        """The initial attractors: a straight line to the goal point.

        The goal's roll about the grasp axis is a choice: :data:`ROLL_SEEDS` rolls
        are scored with the full cost and the cheapest starts the descent.
        With a task map the goal is itself a choice: straight-line reaches to
        ``map_term.seeds`` map grasps spread over the map (farthest-point
        sampling in the embedding) are scored with the full cost, and the
        cheapest one starts the descent. The NN pull is sticky between
        neighbouring grasps, so this coarse pass is what lets distant parts of
        the map compete; ``seed_costs`` keeps every score.
        """
        q0 = self.problem.q0
        if self.placed_map is None:
            goal = self.goal_task_point()
            if self.controller.TASK_DIM < 6:
                return self.rollout.initial_attractors(q0, goal)
            # The target fixes the grasp axis but not the roll about it: the hand may close
            # around the object from above or below, so straight-line reaches with rolls all
            # around the axis are scored, the initial posture's roll first.
            X = []
            for roll in goal[5] + np.linspace(0.0, 2 * np.pi, ROLL_SEEDS, endpoint=False):
                X.append(self.rollout.initial_attractors(q0, [*goal[:5], np.arctan2(np.sin(roll), np.cos(roll))]))
            costs = np.array(self._cost_p.map(len(X), "thread", 2)(np.hstack(X))).ravel()
            return X[int(np.argmin(costs))]
        pm = self.placed_map
        seeds = farthest_points(pm.points, self.map_term.seeds)
        X = [self.rollout.initial_attractors(q0, self.map_task_point(i)) for i in seeds]
        batch = self._cost_p.map(len(seeds), "thread", 2)
        costs = np.array(batch(np.hstack(X), pm.points[seeds].T)).ravel()
        self.seed_costs = dict(zip(seeds.tolist(), costs.tolist()))
        return X[int(np.argmin(costs))]

    def goal_task_point(self) -> np.ndarray:
        """Where the initial attractors lead: the exact target, else the grasped object."""
        targets = [t for t in self.problem.costs.terms if isinstance(t, ExactTarget)]
        if targets:
            return self.task_point(np.asarray(targets[0].position), np.asarray(targets[0].axis))
        if self.placed_map is not None:  # the map grasp nearest to the map's centroid
            pm = self.placed_map
            i = int(np.argmin(np.linalg.norm(pm.positions - pm.positions.mean(axis=0), axis=1)))
            return self.map_task_point(i)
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
                point.append(np.arctan2(n @ e2, n @ np.cross(e2, a)))
        return np.array(point)

    def map_task_point(self, index: int) -> np.ndarray:
        """The hand task point of the placed map's grasp ``index``."""
        pm = self.placed_map
        approach = pm.approaches[index] if pm.approaches is not None else None
        return self.task_point(pm.positions[index], pm.axes[index], approach)

    def term_values(self, attractors: np.ndarray) -> TermValues:
        c = np.array(self.terms(attractors)).ravel()
        return TermValues(dict(zip(self.term_names, c.tolist())), float(self.weights @ c))
