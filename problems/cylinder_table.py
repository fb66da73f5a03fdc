"""The paper's first scenario: a stick lying on a table, grasped around the table's edge.

The G1 stands in front of a table; a long cylinder lies across it on two blocks, centred
in front of the robot (the ``cylinder`` arrangement the grasp evaluator simulates). The
hand reaches over the table's edge to grasp it, the grasp axis along the stick.
``goal="exact"`` targets the stick's centre; ``goal="map"`` lets the optimiser choose
among the stick's learned grasps (paper Fig. 7).
"""

from dataclasses import dataclass

from casadi_reachgrasp import ExactTarget, ReachProblem
from casadi_reachgrasp.reach.parameters import MapSettings, MotionWeights, RobotParameters, StanceSettings, parameter


@dataclass(frozen=True)
class Parameters(StanceSettings, MapSettings, MotionWeights, RobotParameters):
    goal: str = parameter("exact", "exact: the stick's centre; map: the stick's learned task map",
                          choices=("exact", "map"))
    stick_x: float = parameter(0.38, "stick centre x [m]; the table's front edge is 8 cm closer to the robot")
    stick_y: float = parameter(0.0, "stick centre y [m]")
    stick_z: float = parameter(0.52, "stick centre z [m]: 10 cm above the table top")
    stick_yaw: float = parameter(0.0, "[rad] about z; 0: the stick runs along y. Its blocks turn with it")
    table_yaw: float = parameter(0.0, "[rad] the table's own yaw: it stays square to the robot as the stick turns")
    target_dx: float = parameter(0.0, "exact target offset from the stick's centre along x [m]")
    w_target: float = parameter(1e5, "weight of the exact target")


def make_problem(**overrides) -> ReachProblem:
    p = Parameters.with_overrides(overrides)
    problem = p.reach_problem("cylinder_table")
    stick = problem.add_arrangement("cylinder", (p.stick_x, p.stick_y, p.stick_z), p.stick_yaw,
                                    support_yaw=p.table_yaw)
    p.add_motion_costs(problem)
    p.add_stance(problem)
    if p.goal == "exact":
        target = stick.p + stick.R @ [p.target_dx, 0.0, 0.0]
        problem.add_cost(ExactTarget(position=tuple(target), axis=tuple(stick.axis), weight=p.w_target))
    else:
        p.add_map_target(problem, "cylinder", stick.name)
    return problem
