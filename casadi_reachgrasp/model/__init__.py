"""The robot model: specs, the kinematic tree (CasADi), swept-sphere volumes, capsules fitted
to the URDF meshes, the collision model and mesh loading.
"""

from .capsules import LinkCapsule, fit_capsule, fit_robot_capsules
from .collision import CollisionModel, CollisionPair
from .kinematics import KinematicTree
from .meshes import MeshError, PreparedMesh, prepare_mesh
from .robot import Robot, full_configuration, load_robot
from .specs import RobotSpec
from .ssv import Capsule, Rss, Sphere

__all__ = [
    "Capsule",
    "CollisionModel",
    "CollisionPair",
    "KinematicTree",
    "LinkCapsule",
    "MeshError",
    "PreparedMesh",
    "Robot",
    "RobotSpec",
    "Rss",
    "Sphere",
    "fit_capsule",
    "fit_robot_capsules",
    "full_configuration",
    "load_robot",
    "prepare_mesh",
]
