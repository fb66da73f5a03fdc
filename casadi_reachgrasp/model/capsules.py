"""Capsules fitted to the robot's URDF collision meshes (docs/design.md §5).

Each robot segment is a capsule fitted to the collision geometry of a few links:
the links' meshes (locked fingers included, at their preshape) are expressed in the
first link's frame; the capsule axis is their principal axis and the radius the
largest distance of a vertex from it, so the capsule encloses every vertex. The fit
runs once per robot and is cached.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import ProblemError, ReachGraspError
from ..files import atomic_write, cache_dir
from .robot import Robot


@dataclass(frozen=True)
class LinkCapsule:
    """A capsule rigidly attached to a frame: a, b in the frame [m], radius [m]."""

    name: str
    frame: str
    a: np.ndarray
    b: np.ndarray
    radius: float


def loaded_mesh(geometry: pin.GeometryObject) -> tuple[np.ndarray, np.ndarray]:
    """The vertices (scaled, in the geometry's own frame) and triangles of a mesh geometry
    as coal, through assimp, loaded it when Pinocchio built the geometry model. Assimp
    reads Collada (``.dae``) as well as STL and OBJ, where trimesh would need pycollada.
    Vertices repeated across faces are merged (to 10 nm), the first of each kept."""
    bvh = geometry.geometry
    v = np.asarray(bvh.vertices(), dtype=float)
    _, first, inverse = np.unique(np.round(v, 8), axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    faces = np.array([[bvh.tri_indices(i)[k] for k in range(3)] for i in range(bvh.num_tris)], dtype=int)
    return v[first[order]], rank[inverse.ravel()][faces].reshape(-1, 3)


def _mesh_vertices(geometry: pin.GeometryObject) -> np.ndarray:
    """Vertices of a collision geometry in its parent joint's frame."""
    import trimesh

    g = geometry.geometry
    kind = type(g).__name__
    if kind.startswith("BVHModel"):
        v = loaded_mesh(geometry)[0]
    elif kind == "Sphere":
        v = trimesh.creation.icosphere(subdivisions=1, radius=g.radius).vertices
    elif kind == "Cylinder":
        v = trimesh.creation.cylinder(radius=g.radius, height=2 * g.halfLength, sections=12).vertices
    elif kind == "Box":
        v = trimesh.creation.box(extents=2 * np.asarray(g.halfSide)).vertices
    else:
        raise ProblemError(f"collision geometry {geometry.name} of type {kind} "
                           "cannot be fitted with a capsule")
    M = geometry.placement
    return v @ M.rotation.T + M.translation


def fit_capsule(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Capsule that encloses every one of ``points``: along the principal axis that
    gives the least volume, radius the largest distance from that axis.

    Each end is placed where its hemispherical cap still covers every point: a
    point at distance ρ from the axis and t along it is inside when
    a_t − √(r² − ρ²) ≤ t ≤ b_t + √(r² − ρ²).
    """
    mean = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mean, full_matrices=False)
    best = None
    for axis in vt:
        t = (points - mean) @ axis
        rho = np.linalg.norm((points - mean) - np.outer(t, axis), axis=1)
        radius = float(rho.max())
        reach = np.sqrt(np.maximum(radius ** 2 - rho ** 2, 0.0))
        lo, hi = float((t + reach).min()), float((t - reach).max())
        if hi < lo:  # short and thick: a sphere about the middle of the points' span
            lo = hi = 0.5 * (t.min() + t.max())
            radius = float(np.sqrt(rho ** 2 + (t - lo) ** 2).max())
        volume = np.pi * radius ** 2 * (hi - lo) + 4.0 / 3.0 * np.pi * radius ** 3
        if best is None or volume < best[0]:
            best = (volume, mean + lo * axis, mean + hi * axis, radius)
    return best[1], best[2], best[3]


def segment_points(robot: Robot) -> dict[str, tuple[str, np.ndarray]]:
    """Per capsule segment (:meth:`Robot.capsule_segments`: the spec's and their
    mirror images), its frame and the vertices of its links' URDF collision meshes in
    that frame, at the standing posture with the locked fingers at their preshape."""
    full = robot.full_model
    geom = pin.buildGeomFromUrdf(full, str(robot.urdf_path), pin.COLLISION,
                                 package_dirs=robot.package_dirs)
    data = full.createData()
    q_full = pin.neutral(full)
    for j in range(2, full.njoints):  # locked joints at their preshape, the rest at the posture
        name = full.names[j]
        idx = full.joints[j].idx_q
        if name in robot.joint_names:
            q_full[idx] = robot.q_default[robot.joint_index(name)]
        elif name in robot.spec.preshape:
            q_full[idx] = robot.spec.preshape[name]
    pin.forwardKinematics(full, data, q_full)
    pin.updateFramePlacements(full, data)

    by_link: dict[str, list[pin.GeometryObject]] = {}
    for g in geom.geometryObjects:
        link = full.frames[g.parentFrame].name if g.parentFrame < len(full.frames) else None
        by_link.setdefault(link, []).append(g)

    segments = {}
    for name, links in robot.capsule_segments().items():
        frame = robot.check_frame(links[0])
        oMf = data.oMf[full.getFrameId(frame)]
        points = []
        for link in links:
            if not full.existFrame(link):
                raise ProblemError(f'capsule "{name}": link "{link}" is not in the URDF')
            for g in by_link.get(link, []):
                oMj = data.oMi[g.parentJoint]
                v_world = _mesh_vertices(g) @ oMj.rotation.T + oMj.translation
                points.append((v_world - oMf.translation) @ oMf.rotation)
        if not points:
            raise ProblemError(f'capsule "{name}": links {links} have no collision geometry')
        segments[name] = (frame, np.vstack(points))
    return segments


def fit_capsules(points: np.ndarray, pieces: int) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """``pieces`` capsules that together enclose every one of ``points``: one per
    k-means cluster of the points (seeded, so the same points give the same capsules)."""
    if pieces <= 1:
        return [fit_capsule(points)]
    from scipy.cluster.vq import kmeans2

    _, label = kmeans2(points, pieces, seed=0, minit="++")
    return [fit_capsule(points[label == i]) for i in range(pieces) if np.any(label == i)]


CAPSULE_FIT_VERSION = 2  # bump when the fit changes: cached capsules are then refitted


def capsule_cache_key(robot: Robot) -> str:
    """What the fitted capsules depend on: the URDF and its collision meshes (by
    content), the segments, the preshape and the standing posture."""
    h = hashlib.sha256(robot.content_hash().encode())
    pieces = {name: robot.capsule_pieces(name) for name in robot.capsule_segments()}
    h.update(json.dumps([CAPSULE_FIT_VERSION, robot.capsule_segments(), pieces, robot.spec.preshape,
                         np.round(robot.q_default, 12).tolist()], sort_keys=True).encode())
    return h.hexdigest()[:20]


def fit_robot_capsules(robot: Robot, *, cache: bool = True) -> list[LinkCapsule]:
    """One capsule per segment (or :meth:`Robot.capsule_pieces` of them, named
    ``<segment>_<i>``), enclosing every vertex of its links' meshes.

    Reading the meshes takes most of a second or two, so the capsules are kept in the
    cache folder (:func:`codegen.cache_dir`), keyed by :func:`capsule_cache_key`: a
    changed URDF or mesh is refitted.
    """
    path = cache_dir() / f"capsules_{robot.name}_{capsule_cache_key(robot)}.json"
    if cache and path.is_file():
        try:
            return [LinkCapsule(c["name"], c["frame"], np.array(c["a"], float), np.array(c["b"], float),
                                float(c["radius"])) for c in json.loads(path.read_text())]
        except (OSError, ValueError, KeyError, TypeError):
            pass  # unreadable: fit again and overwrite it
    capsules = []
    for name, (frame, points) in segment_points(robot).items():
        fits = fit_capsules(points, robot.capsule_pieces(name))
        for i, (a, b, r) in enumerate(fits):
            capsules.append(LinkCapsule(name if len(fits) == 1 else f"{name}_{i}", frame, a, b, r))
    if cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(path, json.dumps([{"name": c.name, "frame": c.frame, "a": c.a.tolist(),
                                            "b": c.b.tolist(), "radius": c.radius} for c in capsules]))
        except (OSError, ReachGraspError):
            pass  # a read-only cache only costs the next build the fit again
    return capsules
