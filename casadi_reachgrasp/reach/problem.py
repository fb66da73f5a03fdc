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

import numpy as np

from ..exceptions import ProblemError, is_integer, is_number, require
from ..model.robot import Robot, load_robot
from ..model.specs import EVALUATED_ROBOTS
from ..scene.arrangements import arrangement
from ..scene.objects import Scene, SceneObject
from ..taskmaps.task_map import maps_dir
from .controller import ControllerConfig
from .costs import (
    STANCE_ROWS,
    Collision,
    CostStack,
    CostTerm,
    FinalHandVelocity,
    JointLimits,
    JointRange,
    PathLength,
    StanceStep,
)
from .graph import ReachGraph
from .map_cost import MapTarget
from .rollout import AttractorConfig


def with_overrides(defaults: dict, overrides: dict) -> dict:
    """``defaults`` updated by ``overrides``; an unknown key raises, listing the valid ones."""
    unknown = set(overrides) - set(defaults)
    if unknown:
        raise ValueError(f"unknown overrides {sorted(unknown)}; valid keys are: {sorted(defaults)}")
    return {**defaults, **overrides}


def add_motion_costs(problem: "ReachProblem", o: dict) -> None:
    """The reference problems' motion terms, weighted by ``o``'s ``w_*`` and ``margin_m`` keys."""
    problem.add_cost(JointLimits(weight=o["w_joint_limits"]))
    problem.add_cost(JointRange(weight=o["w_joint_range"]))
    problem.add_cost(Collision(weight=o["w_collision"], margin_m=o["margin_m"]))
    problem.add_cost(PathLength(weight=o["w_path"]))
    problem.add_cost(FinalHandVelocity(weight=o["w_velocity"]))


def add_map_target(problem: "ReachProblem", o: dict, map_object: str, scene_object: str,
                   clear_of: tuple[str, ...] = ()) -> None:
    """The reference problems' task-map term: the pull (``w_map``) to the map of
    ``map_object`` (``o["map"]``, or the committed ``maps/<map_object>_<robot>_<hand>.npz``)
    placed on the scene's ``scene_object``, with ``map_seeds`` scored starts (and the
    grasps' ``min_robustness`` and the continuous map's ``map_surface``, if ``o`` sets them)."""
    hand = f"{problem.robot.name}_{problem.robot.active_hand}"
    extra = {key: o[name] for key, name in (("min_robustness", "min_robustness"),
                                            ("surface_halfwidth", "map_surface"),
                                            ("seed_rule", "map_seed")) if name in o}
    default = maps_dir() / f"{map_object}_{hand}.npz"
    if not o["map"] and not default.is_file():
        learned = sorted(p.stem for p in maps_dir().glob(f"{map_object}_*.npz"))
        raise ProblemError(
            f"no task map of the {map_object} for {problem.robot.name}'s {problem.robot.active_hand} hand "
            f"({default} does not exist); maps of it: {learned or 'none'}. "
            + ("Learn one with `reachgrasp learn-map` (--hand to choose the hand)"
               if problem.robot.name in EVALUATED_ROBOTS else
               f"The grasp evaluator simulates the hand of {', '.join(EVALUATED_ROBOTS)} only, so "
               f"{problem.robot.name} has none: choose robot={EVALUATED_ROBOTS[0]}")
            + ", or give map=PATH")
    problem.add_cost(MapTarget(map_path=o["map"] or str(default),
                               map_object=map_object, scene_object=scene_object,
                               weight=o["w_map"], seeds=o["map_seeds"], clear_of=clear_of,
                               **extra))


def add_stance(problem: "ReachProblem", o: dict) -> None:
    """The reference problems' ``stance`` key: "fixed", or "free" (weighted by ``w_stance``)."""
    if o["stance"] == "free":
        problem.free_stance(weight=o["w_stance"])
    elif o["stance"] != "fixed":
        raise ValueError(f'stance must be "fixed" or "free"; got "{o["stance"]}"')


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

    def free_stance(self, *, weight: float = 0.5, max_move_m: float = 0.5,
                    max_turn_rad: float = float(np.pi / 4)) -> StanceStep:
        """Let the optimiser choose where the robot stands: the base's (x, y, yaw)
        joins the attractors as decision variables, within ±``max_move_m`` and
        ±``max_turn_rad`` of ``q0``'s, and a :class:`StanceStep` term of ``weight``
        per metre walked prices the move. The feet move rigidly with the stance."""
        origin = tuple(float(v) for v in self.q0[list(STANCE_ROWS)])
        return self.add_cost(StanceStep(weight=weight, origin=origin, max_move_m=max_move_m,
                                        max_turn_rad=max_turn_rad))

    def build(self, *, compile: bool = False, verbose: bool = False,
              scored_start: bool = True) -> "ReachGraph":
        """Turn the problem into its CasADi graph (no solver runs). Without
        ``scored_start`` the initial guess is the straight reach to the goal, unscored."""
        return ReachGraph(self, compile=compile, verbose=verbose, scored_start=scored_start)
