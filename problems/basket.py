"""The paper's second scenario: a basket on a table, grasped by its handle at three placements.

The handle's task map lets the optimiser choose where to grasp it; the ``placement``s move
the basket from the robot's right to its left (paper Figs. 8–9). With ``bottle`` > 0 a
bottle stands in the basket before the handle's middle, and the hand must grasp around it.
"""

from dataclasses import dataclass

import numpy as np

from casadi_reachgrasp import ReachProblem, SweptCollision
from casadi_reachgrasp.reach.parameters import MapSettings, MotionWeights, RobotParameters, StanceSettings, parameter
from casadi_reachgrasp.scene import Bottle

PLACEMENTS = {0: (0.42, -0.45), 1: (0.42, -0.22), 2: (0.42, 0.12)}  # basket floor centre (x, y) [m]


@dataclass(frozen=True)
class Parameters(StanceSettings, MapSettings, MotionWeights, RobotParameters):
    placement: int = parameter(0, "the paper's three basket placements (Fig. 9); mirrored for the left hand",
                               choices=tuple(PLACEMENTS))
    basket_x: float | None = parameter(None, "basket floor centre x [m]; default: the placement's")
    basket_y: float | None = parameter(None, "basket floor centre y [m]; default: the placement's")
    table_height: float = parameter(0.40, "[m]")
    yaw: float = parameter(float(np.pi / 2), "the basket's yaw [rad]: the handle's arc spans the robot's y")
    bottle: float = parameter(0.0, "height [m] of a bottle in the basket, before the handle's middle (0: none)",
                              minimum=0.0)
    bottle_radius: float = parameter(0.035, "the bottle's radius [m]")
    bottle_offset: float = parameter(0.05, "the bottle's axis from the handle's plane, toward the robot [m]")
    w_swept: float = parameter(1e3, "weight of the arm's and hand's swept paths inside the bottle (0: poses only)")


def make_problem(**overrides) -> ReachProblem:
    p = Parameters.with_overrides(overrides)
    problem = p.reach_problem(f"basket_placement{p.placement}")
    x, y = PLACEMENTS[p.placement][0], PLACEMENTS[p.placement][1] * (-1 if p.hand == "left" else 1)  # mirrored
    x, y = (x if p.basket_x is None else p.basket_x), (y if p.basket_y is None else p.basket_y)
    basket = problem.add_arrangement("basket", (x, y, p.table_height), p.yaw)
    if p.bottle:  # on the basket's floor, between the handle's middle and the robot (+y in the basket)
        problem.add_object(Bottle("bottle", position=tuple(basket.to_world([0.0, p.bottle_offset, 0.005])),
                                  yaw=p.yaw, radius=p.bottle_radius, height=p.bottle))
    p.add_motion_costs(problem)
    if p.bottle and p.w_swept:  # a thin obstacle: price crossing it, not just the poses in it
        problem.add_cost(SweptCollision(obstacles=("bottle",), weight=p.w_swept))
    p.add_stance(problem)
    # The map was learned without the bottle: the pull skips grasps at which the hand would cut it.
    p.add_map_target(problem, "basket", basket.name, clear_of=("bottle",) if p.bottle else ())
    return problem
