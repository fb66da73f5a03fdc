"""The paper's second scenario: grasping a basket by its handle at three placements.

The basket (the ``basket`` arrangement the grasp evaluator simulates) stands
on a table in front of the G1, its handle spanning left to right. The task
map of the handle lets the optimiser choose where to grasp it; the three
``placement``s move the basket from the robot's right to its left (paper
Figs. 8–9). With ``bottle`` > 0 a bottle of that height stands in the basket
just in front of the handle's middle, so that the middle is blocked and the
hand must grasp the handle off-centre (the scene of ``benchmarks/map_travel.py
--bottle``).
"""

import numpy as np

from casadi_reachgrasp import ReachProblem, SweptCollision
from casadi_reachgrasp.reach.problem import add_map_target, add_motion_costs, add_stance, with_overrides
from casadi_reachgrasp.scene.objects import Bottle

PLACEMENTS = {0: (0.42, -0.45), 1: (0.42, -0.22), 2: (0.42, 0.12)}  # basket floor centre (x, y) [m]

DEFAULTS = dict(
    robot="g1_with_hands",  # an example-robot-data robot with a RobotSpec: g1_with_hands or talos
    hand="right",  # the reaching hand; for the left one the placements are mirrored (y -> -y)
    placement=0,  # 0, 1 or 2: the paper's three basket placements (Fig. 9)
    basket_x=None,  # basket floor centre x [m]; default: the placement's
    basket_y=None,  # basket floor centre y [m]; default: the placement's (mirrored for the left hand)
    steps=100,  # T, controller steps of the 2 s motion
    attractors=12,  # K, attractor points of the hand task
    table_height=0.40,  # [m]
    yaw=float(np.pi / 2),  # the handle's arc spans the robot's y direction
    map="",  # default maps/basket_<hand>.npz
    w_joint_limits=1.0,  # weight of the joint-limit cost ∫H dt
    w_joint_range=1e4,  # weight of the penalty near each joint's range ends
    w_collision=1e4,  # weight of the swept-sphere collision penalty
    w_path=1e-3,  # weight of the hand's path length
    w_velocity=1e-3,  # weight of the hand's final velocity
    w_map=1e3,  # weight of the pull toward the nearest map grasp
    map_seeds=40,  # map grasps whose straight reaches are scored, then 16 around each of the best three (1: the central one)
    map_seed="centroid",  # with map_seeds=1: centroid (nearest the map's centroid) or turned (a central grasp turned like the hand)
    map_surface=0.0,  # 0: pull to the nearest map grasp; > 0: to the map as a continuum (0.04: ε/2)
    bottle=0.0,  # height [m] of a bottle in the basket, in front of the handle's middle (0: none)
    bottle_radius=0.035,  # the bottle's radius [m]
    bottle_offset=0.05,  # how far the bottle's axis stands from the handle's plane, toward the robot [m]
    w_swept=1e3,  # weight of the arm's and hand's swept paths inside the bottle (0: pose by pose only)
    margin_m=0.03,  # collision margin d_B [m]: pairs closer than this are penalised
    stance="fixed",  # fixed: stand where q0 stands; free: choose the base's x, y, yaw too
    w_stance=0.5,  # weight per metre walked to a free stance
)


def make_problem(**overrides) -> ReachProblem:
    o = with_overrides(DEFAULTS, overrides)
    if o["placement"] not in PLACEMENTS:
        raise ValueError(f"placement must be one of {sorted(PLACEMENTS)}; got {o['placement']}")
    problem = ReachProblem(o["robot"], hand=o["hand"], steps=o["steps"],
                           attractors=o["attractors"], name=f"basket_placement{o['placement']}")
    x, y = PLACEMENTS[o["placement"]]
    if o["hand"] == "left":  # the mirror image of the right hand's scene
        y = -y
    for key in ("basket_x", "basket_y"):
        if o[key] is not None and (isinstance(o[key], bool) or not isinstance(o[key], (int, float))):
            raise ValueError(f"{key} must be a number [m]; got {o[key]!r}")
    if isinstance(o["bottle"], bool) or not isinstance(o["bottle"], (int, float)) or o["bottle"] < 0:
        raise ValueError(f"bottle must be a height ≥ 0 [m] (0: no bottle); got {o['bottle']!r}")
    x = x if o["basket_x"] is None else float(o["basket_x"])
    y = y if o["basket_y"] is None else float(o["basket_y"])
    basket = problem.add_arrangement("basket", (x, y, o["table_height"]), o["yaw"])
    if o["bottle"]:
        # On the basket's floor, between the handle's middle and the robot (+y in the basket).
        problem.add_object(Bottle("bottle", position=tuple(basket.to_world([0.0, float(o["bottle_offset"]), 0.005])),
                                  yaw=o["yaw"], radius=float(o["bottle_radius"]), height=float(o["bottle"])))
    add_motion_costs(problem, o)
    if o["bottle"] and o["w_swept"]:  # a thin obstacle: price crossing it, not just the poses in it
        problem.add_cost(SweptCollision(obstacles=("bottle",), weight=float(o["w_swept"])))
    add_stance(problem, o)
    # The map was learned without the bottle: the pull to a learned grasp skips those
    # at which the hand would cut it.
    add_map_target(problem, o, "basket", basket.name, clear_of=("bottle",) if o["bottle"] else ())
    return problem
