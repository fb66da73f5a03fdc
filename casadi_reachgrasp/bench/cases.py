"""The benchmark's problems: seeded, random, and feasible or infeasible by construction.

A case is drawn from ``numpy.random.default_rng([seed, index])`` alone, so the same seed
gives the same problems in any process, on any executor. Its category comes first
(robot and hand, object, goal, stance, obstacle, feasible), then its placement:

- **feasible**: a standing posture is reached by the whole-body controller itself, from
  the start posture along a straight line of attractors, in the robot's graph without a
  scene (the feet and the centre of mass held as in every motion). For a grasp, the
  hand's target orientation is that of a usable map grasp on an upright object turned by
  a random yaw; the object is then placed so that the grasp lies at the reached hand,
  with its support and an obstacle around it. The problem is kept only if that known
  motion passes the solve's own verdict in the problem's graph (reached, no penetration,
  limits and feet kept) and, for a grasp, holds in the Bullet replay that ``check``
  runs. So a solution is known to exist: that motion, from the same start.
- **infeasible**: the object (or the point) is placed 1.6–2.0 m in front of the robot,
  beyond the arm's reach even after the largest step a free stance allows (0.5 m). The
  correct answer is an honest refusal.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import pinocchio as pin

from ..exceptions import ProblemError
from ..reach.costs import ExactTarget, PoseTarget
from ..reach.parameters import MapSettings, MotionWeights, StanceSettings
from ..reach.problem import ReachProblem
from ..scene.arrangements import arrangement, map_arrangement
from ..scene.objects import Block, Bottle, Table
from ..scene.poses import rotation_z
from ..solvers.grasp_check import as_written
from ..solvers.solution import grasp_report
from ..solvers.verdict import acceptance
from ..taskmaps.task_map import load_map, maps_dir

# (robot, hand): share of the draws, and the objects it reaches for. Talos has no grasp
# evaluator, so it reaches points only; the left hand has maps of the stick and the basket.
ROBOT_HANDS = {("g1_with_hands", "right"): 0.5, ("g1_with_hands", "left"): 0.3, ("talos", "right"): 0.2}
OBJECTS = {("g1_with_hands", "right"): ("stick", "basket", "mug", "duck", "torus", "point"),
           ("g1_with_hands", "left"): ("stick", "basket", "point"),
           ("talos", "right"): ("point",)}
MAP_OF = {"stick": "cylinder", "basket": "basket", "mug": "mug", "duck": "duck", "torus": "torus"}
# The arrangements' tables stay as in their problem files, their near edge toward the robot,
# whatever the object's yaw: the stick's as in cylinder_table, the basket's as in basket.
SUPPORT_YAW = {"stick": 0.0, "basket": float(np.pi / 2)}
EXACT_OBJECTS = ("stick", "point")  # a point, or the stick's grasp at a known pose; the rest by map
FREE_STANCE_SHARE = 0.3
OBSTACLE_SHARE = 1 / 3
INFEASIBLE_SHARE = 0.1

# Where the grasp centre of a known posture is sought (the right hand; the left mirrors y) [m].
HAND_BOX = {"g1_with_hands": ((0.22, 0.42), (-0.40, 0.05), (0.45, 0.80)),
            "talos": ((0.30, 0.55), (-0.55, -0.05), (0.75, 1.15))}
FAR_X = (1.6, 2.0)  # an infeasible placement's distance in front of the robot [m]
SUPPORT_Z = (0.30, 0.95)  # table tops a feasible placement may have [m]
TILT_DEG = 1.5  # the reached hand may tilt the placed object this far from upright
PLACEMENT_TRIES = 40  # draws of a known posture and its placement before the case gives up


@dataclass
class Case:
    """One benchmark problem: its category, its placement and, when feasible, the known motion."""

    id: int
    seed: int
    robot: str
    hand: str
    object: str
    goal: str  # exact or map
    stance: str  # fixed or free
    obstacle: str  # none, bottle or box
    feasible: bool
    object_position: list[float] = field(default_factory=list)
    object_yaw: float = 0.0
    support_height: float | None = None
    target: list[float] | None = None  # an exact target's position
    construction_grasp: int | None = None  # the map grasp the known posture holds
    attempts: int = 0
    obstacle_pose: dict | None = None

    @property
    def name(self) -> str:
        return f"bench_s{self.seed}_{self.id:04d}"

    def row(self) -> dict:
        """The case's columns of ``results.csv``."""
        keep = ("id", "robot", "hand", "object", "goal", "stance", "obstacle", "feasible",
                "object_yaw", "support_height", "construction_grasp", "attempts")
        data = asdict(self)
        out = {k: data[k] for k in keep}
        p = [round(v, 4) for v in self.object_position] or [None] * 3  # none before the placement
        out["object_x"], out["object_y"], out["object_z"] = p
        return out


def draw_category(seed: int, index: int) -> Case:
    """The case's category, from its own generator (fixed draws: the placement's later
    rejections never change it)."""
    rng = np.random.default_rng([seed, index])
    pairs = list(ROBOT_HANDS)
    robot, hand = pairs[rng.choice(len(pairs), p=list(ROBOT_HANDS.values()))]
    obj = str(rng.choice(OBJECTS[robot, hand]))
    goal_draw, stance_draw, obstacle_draw, kind_draw, feasible_draw = rng.random(5)
    goal = "exact" if obj == "point" else ("map" if obj not in EXACT_OBJECTS or goal_draw < 0.5 else "exact")
    obstacle = "none" if obstacle_draw >= OBSTACLE_SHARE else ("bottle" if kind_draw < 0.5 else "box")
    return Case(index, seed, robot, hand, obj, goal, "free" if stance_draw < FREE_STANCE_SHARE else "fixed",
                obstacle, bool(feasible_draw >= INFEASIBLE_SHARE))


class Placer:
    """Builds a case's problem and graph. It keeps, per robot and hand, the graph of the
    robot alone in which known postures are reached (built once per process)."""

    def __init__(self, *, compile: bool = False, replay=None) -> None:
        self.compile = compile
        self.replay = replay  # learn.replay.replay_final_pose: a known grasp must hold
        self._robot_graphs: dict = {}

    def robot_graph(self, robot: str, hand: str):
        key = (robot, hand)
        if key not in self._robot_graphs:
            problem = ReachProblem(robot, hand=hand, name=f"bench_{robot}_{hand}_alone")
            MotionWeights().add_motion_costs(problem)
            problem.add_cost(ExactTarget(position=(0.3, 0.0, 0.6)))  # a placeholder goal: never solved
            self._robot_graphs[key] = problem.build(compile=self.compile, scored_start=False)
        return self._robot_graphs[key]

    def place(self, case: Case):
        """(problem, graph, known decision or None) of ``case``, its placement filled in."""
        for attempt in range(PLACEMENT_TRIES):
            rng = np.random.default_rng([case.seed, case.id, attempt + 1])
            case.attempts = attempt + 1
            placed = self._far(case, rng) if not case.feasible else self._near(case, rng)
            if placed is None:
                continue
            problem, x_known = placed
            try:
                graph = problem.build(compile=self.compile)
            except ProblemError:  # the scene cuts the start posture: place it again
                continue
            if x_known is None or self._known_motion_holds(graph, x_known):
                return problem, graph, None if x_known is None else graph.decision(x_known)
        raise ProblemError(f"case {case.id}: no placement in {PLACEMENT_TRIES} tries passed the checks")

    # -- the known posture ------------------------------------------------------------

    def _near(self, case: Case, rng: np.random.Generator):
        g0 = self.robot_graph(case.robot, case.hand)
        robot = g0.problem.robot
        (x_lo, x_hi), (y_lo, y_hi), (z_lo, z_hi) = HAND_BOX[case.robot]
        y_lo, y_hi = (y_lo, y_hi) if case.hand == "right" else (-y_hi, -y_lo)
        p_target = rng.uniform([x_lo, y_lo, z_lo], [x_hi, y_hi, z_hi])
        q0 = g0.problem.q0
        x_start = np.array(g0.controller.hand_task(q0)).ravel()
        task_map = grasp = None
        if case.object == "point":
            goal = np.concatenate([p_target, x_start[3:]])
        else:
            task_map = self._map(case)
            usable = np.flatnonzero(task_map.robustness >= MapSettings().min_robustness)
            grasp = int(rng.choice(usable))
            R_grasp = task_map.rotations()[grasp]
            # The yaw that turns the palm's approach away from the robot, as a reach from the
            # start would come, give or take 60°; then the table's height within its range.
            approach = R_grasp @ robot.approach_axis
            heading = np.arctan2(p_target[1] - x_start[1], p_target[0] - x_start[0])
            yaw = heading - np.arctan2(approach[1], approach[0]) + rng.uniform(-np.pi / 3, np.pi / 3)
            R_target = rotation_z(yaw) @ R_grasp
            rise = (rotation_z(yaw) @ task_map.positions[grasp])[2] + (0.0 if case.object in ("mug", "duck", "torus")
                                                                       else self._support_drop(case))
            lo, hi = max(z_lo, SUPPORT_Z[0] + rise), min(z_hi, SUPPORT_Z[1] + rise)
            if lo >= hi:
                return None
            p_target[2] = rng.uniform(lo, hi)
            goal = g0.task_point(p_target, R_target @ robot.grasp_axis, R_target @ robot.approach_axis)
        attractors = g0.rollout.initial_attractors(q0, goal, x_start)
        Q = g0.outcome(g0.decision(attractors))[0]
        p_hand, R_hand = self._hand_pose(robot, Q[:, -1])
        if case.object == "point":
            case.target = [float(v) for v in p_hand]
            case.object_position, case.object_yaw = list(case.target), 0.0
            axis = R_hand @ robot.grasp_axis
            return self._with(self._problem(case, rng, target_axis=axis), attractors)
        R_obj = R_hand @ task_map.rotations()[grasp].T
        tilt = np.degrees(np.arccos(np.clip(R_obj[2, 2], -1.0, 1.0)))
        if tilt > TILT_DEG:
            return None  # the controller did not turn the hand as the grasp needs
        yaw = float(np.arctan2(R_obj[1, 0], R_obj[0, 0]))
        p_obj = p_hand - rotation_z(yaw) @ task_map.positions[grasp]
        case.object_position, case.object_yaw, case.construction_grasp = [float(v) for v in p_obj], yaw, grasp
        if case.goal == "exact":  # the stick's grasp at the known pose, its roll included
            case.target = [float(v) for v in p_hand]
            return self._with(self._problem(case, rng, target_axis=R_hand @ robot.grasp_axis,
                                            target_approach=R_hand @ robot.approach_axis), attractors)
        return self._with(self._problem(case, rng), attractors)

    def _far(self, case: Case, rng: np.random.Generator):
        x, y = rng.uniform(*FAR_X), rng.uniform(-0.3, 0.3)
        if case.object == "point":
            z = rng.uniform(*HAND_BOX[case.robot][2])
            case.target = [float(x), float(y), float(z)]
            case.object_position = list(case.target)
            return self._with(self._problem(case, rng, target_axis=np.array([0.0, 0.0, 1.0])), None)
        case.object_position = [float(x), float(y), float(rng.uniform(0.4, 0.7))]
        case.object_yaw = float(rng.uniform(-np.pi, np.pi))
        if case.goal == "exact":
            case.target = list(case.object_position)
            R = rotation_z(case.object_yaw)
            return self._with(self._problem(case, rng, target_axis=R[:, 1], target_approach=R[:, 0]), None)
        return self._with(self._problem(case, rng), None)

    # -- the problem --------------------------------------------------------------------

    @staticmethod
    def _support_drop(case: Case) -> float:
        """How far the object's frame stands above its arrangement's table top [m]."""
        _, fixtures = arrangement(MAP_OF[case.object]).placed((0.0, 0.0, 0.0), 0.0,
                                                              support_yaw=SUPPORT_YAW[case.object])
        tops = [f.position[2] for f in fixtures if isinstance(f, Table)]
        return -max(tops) if tops else 0.0

    @staticmethod
    def _with(problem: ReachProblem | None, attractors):
        return None if problem is None else (problem, attractors)

    def _map(self, case: Case):
        return load_map(maps_dir() / f"{MAP_OF[case.object]}_{case.robot}_{case.hand}.npz")

    @staticmethod
    def _hand_pose(robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(q))
        M = data.oMf[robot.model.getFrameId(robot.hand_frame)]
        return M.translation.copy(), M.rotation.copy()

    def _problem(self, case: Case, rng: np.random.Generator, target_axis: np.ndarray | None = None,
                 target_approach: np.ndarray | None = None) -> ReachProblem | None:
        problem = ReachProblem(case.robot, hand=case.hand, name=case.name)
        p, yaw = np.array(case.object_position), case.object_yaw
        support = None
        if case.object in ("stick", "basket"):
            obj = problem.add_arrangement(MAP_OF[case.object], tuple(p), yaw, support_yaw=SUPPORT_YAW[case.object])
            tables = [o for o in problem.scene.objects.values() if isinstance(o, Table)]
            support = max(t.position[2] for t in tables) if tables else None
        elif case.object != "point":
            arrangement = map_arrangement(self._map(case).meta)
            obj, _ = arrangement.placed(tuple(p), yaw)
            # Square to the robot, its front edge 14 cm in front of the object (as mug_table's).
            problem.add_object(Table("table", position=(p[0] + 0.16, p[1], p[2]), size_x=0.6, size_y=0.8))
            problem.add_object(obj, grasp=True)
            support = p[2]
        case.support_height = None if support is None else round(float(support), 4)
        if case.feasible and support is not None and not SUPPORT_Z[0] <= support <= SUPPORT_Z[1]:
            return None  # a table no robot of this size works at
        obstacle = self._obstacle(case, rng, support)
        if obstacle is not None:
            problem.add_object(obstacle)
        MotionWeights().add_motion_costs(problem)
        StanceSettings(stance=case.stance).add_stance(problem)
        if case.goal == "exact" and target_approach is not None:  # a grasp: its whole pose
            problem.add_cost(PoseTarget(position=tuple(case.target), axis=tuple(target_axis),
                                        approach=tuple(target_approach), weight=1e5))
        elif case.goal == "exact":
            problem.add_cost(ExactTarget(position=tuple(case.target), axis=tuple(target_axis), weight=1e5))
        else:
            MapSettings().add_map_target(problem, MAP_OF[case.object], obj.name,
                                         clear_of=(obstacle.name,) if obstacle is not None else ())
        return problem

    @staticmethod
    def _obstacle(case: Case, rng: np.random.Generator, support: float | None):
        """A bottle or a box 10–18 cm from the object (standing on its support; beside a
        bare point, at the point's height)."""
        if case.obstacle == "none":
            return None
        angle, distance = rng.uniform(0.0, 2 * np.pi), rng.uniform(0.10, 0.18)
        p = np.array(case.object_position)
        x, y = p[0] + distance * np.cos(angle), p[1] + distance * np.sin(angle)
        if case.obstacle == "bottle":
            radius, height = rng.uniform(0.025, 0.045), rng.uniform(0.12, 0.30)
            z = support if support is not None else p[2] - 0.5 * height
            shape = Bottle("obstacle", position=(x, y, z), radius=radius, height=height)
            case.obstacle_pose = {"position": [x, y, z], "radius": radius, "height": height}
        else:
            sx, sy, height = rng.uniform(0.04, 0.10), rng.uniform(0.04, 0.10), rng.uniform(0.08, 0.25)
            z = support if support is not None else p[2] - 0.5 * height
            yaw = rng.uniform(-np.pi, np.pi)
            shape = Block("obstacle", position=(x, y, z), yaw=yaw, size_x=sx, size_y=sy, height=height)
            case.obstacle_pose = {"position": [x, y, z], "yaw": yaw, "size": [sx, sy, height]}
        return shape

    def _known_motion_holds(self, graph, attractors: np.ndarray) -> bool:
        """Does the known motion pass the solve's verdict in the problem's graph, and its
        grasp the Bullet replay that ``check`` runs?"""
        Q, _, _, D, _, held = graph.outcome(graph.decision(attractors))
        grasp = grasp_report(graph, Q[:, -1]) if graph.placed_map is not None else {}
        if acceptance(graph, Q, grasp, D, held):
            return False
        if self.replay is None:
            return True
        result = self.replay(graph, as_written(Q[:, -1]))  # a string: no grasp to replay (a point, no evaluator)
        return isinstance(result, str) or result.passes
