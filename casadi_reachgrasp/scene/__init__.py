"""The scene: objects built from primitives (tables, sticks, baskets, bottles, meshes), the
arrangements the evaluator learns maps on, and exact robot-scene mesh distances.
"""

from .arrangements import (
    Arrangement,
    arrangement,
    arrangement_around,
    basket_arrangement,
    cylinder_arrangement,
    map_arrangement,
    mesh_arrangement,
    mesh_meta,
    mesh_spec,
    stands_inside,
)
from .descriptions import ExportedScene, scene_from_meta
from .objects import (
    Basket,
    Block,
    Bottle,
    Cylinder,
    MeshObject,
    Primitive,
    Scene,
    SceneObject,
    Table,
    describe,
    from_description,
)
from .poses import matrix_quaternion, quaternion_matrices, rotation_z
from .robot_contacts import MeshScene

__all__ = [
    "Arrangement",
    "Basket",
    "Block",
    "Bottle",
    "Cylinder",
    "ExportedScene",
    "MeshObject",
    "MeshScene",
    "Primitive",
    "Scene",
    "SceneObject",
    "Table",
    "arrangement",
    "arrangement_around",
    "basket_arrangement",
    "cylinder_arrangement",
    "describe",
    "from_description",
    "map_arrangement",
    "matrix_quaternion",
    "mesh_arrangement",
    "mesh_meta",
    "mesh_spec",
    "quaternion_matrices",
    "rotation_z",
    "scene_from_meta",
    "stands_inside",
]
