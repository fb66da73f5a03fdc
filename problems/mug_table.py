"""A mug on a table, grasped through the task map learned for its mesh (issue 15).

The mug is pybullet's ``objects/mug.obj`` (8.2 cm across, 10 cm tall), a
``MeshObject``: its SSVs, its Bullet body and its check mesh all come from the
mesh file. It stands on a table in front of the G1's right hand; ``mug_yaw``
turns its handle: 0 points it at the robot, π/2 to the robot's right, π away.
The map (``maps/mug_<hand>.npz``, learned by ``reachgrasp learn-map --mesh``)
holds grasps of the handle and of the body, so the optimiser chooses between
them as the handle turns.
"""

import numpy as np

from casadi_reachgrasp import ReachProblem, Table
from casadi_reachgrasp.reach.problem import add_map_target, add_motion_costs, add_stance, with_overrides
from casadi_reachgrasp.scene.objects import MeshObject

MUG = "pybullet_data:objects/mug.obj"

DEFAULTS = dict(
    robot="g1_with_hands",  # an example-robot-data robot with a RobotSpec
    hand="right",  # the reaching hand (the map is learned per hand)
    mug_x=0.38,  # the mug's base centre [m]
    mug_y=-0.22,  # [m]; to the right of the robot
    mug_yaw=0.0,  # the handle's direction [rad]: 0 at the robot, π/2 to its right, π away
    table_height=0.45,  # [m]
    steps=100,  # T, controller steps of the 2 s motion
    attractors=12,  # K, attractor points of the hand task
    map="",  # default maps/mug_<robot>_<hand>.npz
    w_joint_limits=1.0,  # weight of the joint-limit cost ∫H dt
    w_joint_range=1e4,  # weight of the penalty near each joint's range ends
    w_collision=1e4,  # weight of the swept-sphere collision penalty
    w_path=1e-3,  # weight of the hand's path length
    w_velocity=1e-3,  # weight of the hand's final velocity
    w_map=1e3,  # weight of the pull toward the nearest map grasp
    map_seeds=40,  # map grasps whose straight reaches are scored, then 16 around each of the best three (1: the central one)
    map_seed="centroid",  # with map_seeds=1: centroid (nearest the map's centroid) or turned (a central grasp turned like the hand)
    map_surface=0.0,  # 0: pull to the nearest map grasp; > 0: to the map as a continuum (0.04: ε/2)
    min_robustness=0.75,  # the share of its 8 perturbed replays a map grasp must hold in
    margin_m=0.03,  # collision margin d_B [m]
    stance="fixed",  # fixed, or free: choose the base's x, y, yaw too
    w_stance=0.5,  # weight per metre walked to a free stance
)


def make_problem(**overrides) -> ReachProblem:
    o = with_overrides(DEFAULTS, overrides)
    for key in ("mug_x", "mug_y", "mug_yaw", "table_height"):
        if isinstance(o[key], bool) or not isinstance(o[key], (int, float)) or not np.isfinite(o[key]):
            raise ValueError(f"{key} must be a finite number; got {o[key]!r}")
    problem = ReachProblem(o["robot"], hand=o["hand"], steps=o["steps"],
                           attractors=o["attractors"], name="mug_table")
    h = o["table_height"]
    # The table's front edge runs 14 cm in front of the mug, square to the robot.
    problem.add_object(Table("table", position=(o["mug_x"] + 0.16, o["mug_y"], h), size_x=0.6,
                             size_y=0.8))
    # The mesh's handle points along its +y: turned by π/2 it points at the robot (−x).
    mug = problem.add_object(MeshObject("mug", (o["mug_x"], o["mug_y"], h),
                                        yaw=float(o["mug_yaw"]) + np.pi / 2, mesh_path=MUG),
                             grasp=True)
    add_motion_costs(problem, o)
    add_stance(problem, o)
    add_map_target(problem, o, "mug", mug.name)
    return problem
