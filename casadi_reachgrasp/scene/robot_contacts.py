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


_GEOMETRIES: dict = {}  # the robot's collision meshes, loaded once per process (1–2 s each)


def _robot_geometry(robot) -> pin.GeometryModel:
    key = (str(robot.urdf_path), robot.content_hash())
    if key not in _GEOMETRIES:
        _GEOMETRIES[key] = pin.buildGeomFromUrdf(robot.full_model, str(robot.urdf_path), pin.COLLISION,
                                                 package_dirs=robot.package_dirs)
    return _GEOMETRIES[key]


class MeshScene:
    """The robot's URDF collision meshes (Pinocchio/coal, locked fingers at their
    preshape) against scene objects' primitives: exact distances, no capsules.

    The hand's links skip the object ``target`` (touching it is the goal).
    """

    def __init__(self, robot, objects, target: str | None = None) -> None:
        self.robot = robot
        full = robot.full_model
        self.geom = geom = pin.GeometryModel(_robot_geometry(robot))  # a copy: the scene is added to it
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
        # Each geometry's bounding sphere in its own frame (from coal's local AABB), for the
        # lower bounds of distances_within.
        centres, radii = [], []
        for g in geom.geometryObjects:
            g.geometry.computeLocalAABB()
            box = g.geometry.aabb_local
            lo, hi = np.asarray(box.min_, float), np.asarray(box.max_, float)
            centres.append(0.5 * (lo + hi))
            radii.append(0.5 * float(np.linalg.norm(hi - lo)))
        self._centres, self._radii = np.array(centres), np.array(radii)
        self._pairs = np.array([[p.first, p.second] for p in geom.collisionPairs], dtype=int).reshape(-1, 2)
        self._names = [g.name for g in geom.geometryObjects]

    def distances_within(self, q: np.ndarray, limit: float) -> list[tuple[float, str, str]]:
        """(distance [m], robot geometry, scene primitive) at ``q``, exact, of the pairs that
        may be closer than ``limit`` (≥ 0) or than the closest found before them: they are
        taken nearest bound first, and the limit shrinks to each distance found (never
        below 0). A pair left out has its bounding spheres farther apart than that: it is in
        no contact and no closer than a pair returned."""
        full = self.robot.full_model
        pin.framesForwardKinematics(full, self.data, full_configuration(self.robot, q))
        pin.updateGeometryPlacements(full, self.data, self.geom, self.gdata)
        world = np.array([M.rotation @ c + M.translation for M, c in zip(self.gdata.oMg, self._centres)])
        first, second = self._pairs[:, 0], self._pairs[:, 1]
        bound = np.linalg.norm(world[first] - world[second], axis=1) - self._radii[first] - self._radii[second]
        out = []
        for k in np.argsort(bound, kind="stable"):
            if bound[k] > limit:
                break
            d = pin.computeDistance(self.geom, self.gdata, int(k)).min_distance
            out.append((d, self._names[first[k]], self._names[second[k]]))
            limit = min(limit, max(d, 0.0))
        return out

    def distances(self, q: np.ndarray) -> list[tuple[float, str, str]]:
        """(distance [m], robot geometry, scene primitive) of every pair at ``q``."""
        pin.computeDistances(self.robot.full_model, self.data, self.geom, self.gdata,
                             full_configuration(self.robot, q))
        names = [g.name for g in self.geom.geometryObjects]
        return [(res.min_distance, names[pair.first], names[pair.second])
                for res, pair in zip(self.gdata.distanceResults, self.geom.collisionPairs)]
