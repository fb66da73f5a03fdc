"""The paper's first scenario: a stick lying on a table, grasped around the table's edge.

The G1 stands in front of a table; a long cylinder lies across it on two
blocks, centred in front of the robot (the ``cylinder`` arrangement that the
grasp evaluator also simulates). The right (or, with ``hand="left"``, the
left) hand reaches over the table's edge
to grasp it, with the grasp axis along the stick. ``goal="exact"`` targets the
stick's centre, across the body from the right shoulder; ``goal="map"`` lets
the optimiser choose among the stick's learned grasps (paper Fig. 7).
"""

from casadi_reachgrasp import ExactTarget, ReachProblem
from casadi_reachgrasp.reach.problem import add_map_target, add_motion_costs, add_stance, with_overrides

DEFAULTS = dict(
    robot="g1_with_hands",  # an example-robot-data robot with a RobotSpec: g1_with_hands or talos
    hand="right",  # the reaching hand: right or left (the scene is symmetric about y = 0)
    goal="exact",  # exact: the stick's centre; map: the stick's learned task map
    steps=100,  # T, controller steps of the 2 s motion
    attractors=12,  # K, attractor points of the hand task
    stick_x=0.38,  # stick centre [m]; the table's front edge is 8 cm closer to the robot
    stick_y=0.0,  # stick centre y [m]
    stick_z=0.52,  # 10 cm above the table top
    stick_yaw=0.0,  # [rad] about z; 0: the stick runs along y. Its blocks turn with it
    table_yaw=0.0,  # [rad] the table's own yaw: it stays square to the robot as the stick turns
    target_dx=0.0,  # exact target offset from the stick's centre along x [m]
    map="",  # task map file (goal=map); default maps/cylinder_<hand>.npz
    w_joint_limits=1.0,  # weight of the joint-limit cost ∫H dt
    w_joint_range=1e4,  # weight of the penalty near each joint's range ends
    w_collision=1e4,  # weight of the swept-sphere collision penalty
    w_path=1e-3,  # weight of the hand's path length
    w_velocity=1e-3,  # weight of the hand's final velocity
    w_target=1e5,  # exact target
    w_map=1e3,  # task map: the pull toward the nearest map grasp
    map_seeds=40,  # map grasps whose straight reaches are scored, then 16 around each of the best three (1: the central one)
    map_seed="centroid",  # with map_seeds=1: centroid (nearest the map's centroid) or turned (a central grasp turned like the hand)
    map_surface=0.0,  # 0: pull to the nearest map grasp; > 0: to the map as a continuum (0.04: ε/2)
    margin_m=0.03,  # collision margin d_B [m]: pairs closer than this are penalised
    stance="fixed",  # fixed: stand where q0 stands; free: choose the base's x, y, yaw too
    w_stance=0.5,  # weight per metre walked to a free stance
)


def make_problem(**overrides) -> ReachProblem:
    o = with_overrides(DEFAULTS, overrides)
    problem = ReachProblem(o["robot"], hand=o["hand"], steps=o["steps"],
                           attractors=o["attractors"], name="cylinder_table")
    stick = problem.add_arrangement("cylinder", (o["stick_x"], o["stick_y"], o["stick_z"]),
                                    o["stick_yaw"], support_yaw=o["table_yaw"])
    add_motion_costs(problem, o)
    add_stance(problem, o)
    if o["goal"] == "exact":
        target = stick.p + stick.R @ [o["target_dx"], 0.0, 0.0]
        problem.add_cost(ExactTarget(position=tuple(target), axis=tuple(stick.axis),
                                     weight=o["w_target"]))
    elif o["goal"] == "map":
        add_map_target(problem, o, "cylinder", stick.name)
    else:
        raise ValueError(f'goal must be "exact" or "map"; got "{o["goal"]}"')
    return problem
