"""A mesh object: pybullet's mug on a table, grasped through the task map learned for its mesh.

The mug is pybullet's ``objects/mug.obj`` (8.2 cm across, 10 cm tall), a ``MeshObject``:
its SSVs, its Bullet body and its check mesh all come from the mesh file. ``mug_yaw``
turns its handle: 0 points it at the robot, π/2 to the robot's right, π away. The map
(``reachgrasp learn-map --mesh``) holds grasps of the handle and of the body, so the
optimiser chooses between them as the handle turns.
"""

from dataclasses import dataclass

import numpy as np

from casadi_reachgrasp import ReachProblem, Table
from casadi_reachgrasp.reach.parameters import MapSettings, MotionWeights, RobotParameters, StanceSettings, parameter
from casadi_reachgrasp.scene import MeshObject

MUG = "pybullet_data:objects/mug.obj"


@dataclass(frozen=True)
class Parameters(StanceSettings, MapSettings, MotionWeights, RobotParameters):
    mug_x: float = parameter(0.38, "the mug's base centre x [m]")
    mug_y: float = parameter(-0.22, "the mug's base centre y [m]; to the right of the robot")
    mug_yaw: float = parameter(0.0, "the handle's direction [rad]: 0 at the robot, π/2 to its right, π away")
    table_height: float = parameter(0.45, "[m]")


def make_problem(**overrides) -> ReachProblem:
    p = Parameters.with_overrides(overrides)
    problem = p.reach_problem("mug_table")
    # The table's front edge runs 14 cm in front of the mug, square to the robot.
    problem.add_object(Table("table", position=(p.mug_x + 0.16, p.mug_y, p.table_height), size_x=0.6, size_y=0.8))
    # The mesh's handle points along its +y: turned by π/2 it points at the robot (−x).
    mug = problem.add_object(MeshObject("mug", (p.mug_x, p.mug_y, p.table_height), yaw=float(p.mug_yaw) + np.pi / 2,
                                        mesh_path=MUG), grasp=True)
    p.add_motion_costs(problem)
    p.add_stance(problem)
    p.add_map_target(problem, "mug", mug.name)
    return problem
