"""The robot model: specs, the kinematic tree (CasADi), swept-sphere volumes, capsules fitted
to the URDF meshes, the collision model and mesh loading.
"""

from .capsules import (
    LinkCapsule,
    capsule_cache_key,
    fit_capsule,
    fit_capsules,
    fit_robot_capsules,
    segment_points,
)
from .collision import CollisionModel, CollisionPair, gated_penalty
from .kinematics import (
    KinematicTree,
    angular_jacobian,
    polar_angles,
    rot_axis,
    rot_x,
    rot_y,
    rot_z,
    rpy_matrix,
    vee,
)
from .meshes import (
    MeshError,
    PreparedMesh,
    load_mesh,
    portable_mesh_path,
    prepare_mesh,
    resolve_mesh_path,
    urdf_mesh,
)
from .robot import Robot, full_configuration, load_robot
from .robot_files import example_robot_data_names, example_robot_files, files_hash, find_mesh
from .specs import RobotSpec
from .ssv import (
    Capsule,
    Rss,
    Sphere,
    capsule_distance,
    point_rectangle_distance,
    point_segment_distance,
    proximity_penalty,
    segment_rectangle_distance,
    segment_segment_distance,
    ssv_values,
    symbolic_ssv,
)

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
    "angular_jacobian",
    "capsule_cache_key",
    "capsule_distance",
    "example_robot_data_names",
    "example_robot_files",
    "files_hash",
    "find_mesh",
    "fit_capsule",
    "fit_capsules",
    "fit_robot_capsules",
    "full_configuration",
    "gated_penalty",
    "load_mesh",
    "load_robot",
    "point_rectangle_distance",
    "point_segment_distance",
    "polar_angles",
    "portable_mesh_path",
    "prepare_mesh",
    "proximity_penalty",
    "resolve_mesh_path",
    "rot_axis",
    "rot_x",
    "rot_y",
    "rot_z",
    "rpy_matrix",
    "segment_points",
    "segment_rectangle_distance",
    "segment_segment_distance",
    "ssv_values",
    "symbolic_ssv",
    "urdf_mesh",
    "vee",
]
