"""Exact distances between the robot's URDF collision meshes and the scene (coal).

The capsules of the optimiser enclose the meshes; these distances are the reference:
the start-posture guard of :class:`reach.graph.ReachGraph` and the collision check of
``reachgrasp check`` both use them.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ProblemError
from ..model.robot import full_configuration
from .objects import MeshObject


def _primitive_shape(prim):
    import coal

    if prim.kind == "box":
        return coal.Box(*prim.size)
    if prim.kind == "cylinder":
        return coal.Cylinder(prim.size[0], prim.size[1])
    if prim.kind == "capsule":
        return coal.Capsule(prim.size[0], prim.size[1])
    raise ProblemError(f"primitive kind {prim.kind} has no coal shape")


def _mesh_shape(body):
    """A mesh object's triangles as a coal BVH (object frame)."""
    import coal

    prepared = body.prepared
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(prepared.faces), len(prepared.vertices))
    model.addVertices(np.asarray(prepared.vertices, dtype=float))
    model.addTriangles(np.asarray(prepared.faces, dtype=np.int64))
    model.endModel()
    return model


class MeshScene:
    """The robot's URDF collision meshes (Pinocchio/coal, locked fingers at their
    preshape) against scene objects' primitives: exact distances, no capsules.

    The hand's links skip the object ``target`` (touching it is the goal).
    """

    def __init__(self, robot, objects, target: str | None = None) -> None:
        self.robot = robot
        full = robot.full_model
        self.geom = geom = pin.buildGeomFromUrdf(full, str(robot.urdf_path), pin.COLLISION,
                                                 package_dirs=robot.package_dirs)
        n_robot = len(geom.geometryObjects)
        hand_links = robot.hand_links()
        scene_ids = []
        for body in objects:
            if isinstance(body, MeshObject):  # the mesh itself, not its convex pieces
                parts = [(_mesh_shape(body), np.eye(3), np.zeros(3))]
            else:
                parts = [(_primitive_shape(prim), prim.rotation, prim.position)
                         for prim in body.primitives()]
            for k, (shape, R, p) in enumerate(parts):
                M = pin.SE3(body.R @ R, body.p + body.R @ p)
                gid = geom.addGeometryObject(pin.GeometryObject(f"{body.name}_{k}", 0, 0, M, shape))
                scene_ids.append((gid, body.name == target))
        for i in range(n_robot):
            link = full.frames[geom.geometryObjects[i].parentFrame].name
            for gid, is_target in scene_ids:
                if is_target and link in hand_links:
                    continue
                geom.addCollisionPair(pin.CollisionPair(i, gid))
        self.data, self.gdata = full.createData(), geom.createData()

    def distances(self, q: np.ndarray) -> list[tuple[float, str, str]]:
        """(distance [m], robot geometry, scene primitive) of every pair at ``q``."""
        pin.computeDistances(self.robot.full_model, self.data, self.geom, self.gdata,
                             full_configuration(self.robot, q))
        names = [g.name for g in self.geom.geometryObjects]
        return [(res.min_distance, names[pair.first], names[pair.second])
                for res, pair in zip(self.gdata.distanceResults, self.geom.collisionPairs)]
