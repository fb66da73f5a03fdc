"""Mesh objects: loading, checking and convex decomposition (for ``scene.MeshObject``).

A mesh file (OBJ, STL, GLB or PLY, through trimesh; or the mesh a URDF names,
:func:`urdf_mesh`) is read once, checked, turned
into the object's frame (scaled, its roll and pitch applied, the centre of its
bounding box's bottom at the origin, so that the object rests on z = 0), and
split into convex pieces by Bullet's V-HACD. The pieces feed the optimiser's SSVs
(one capsule or sphere enclosing each), the grasp evaluator's Bullet body (one
convex hull each); ``check`` uses the mesh itself. The decomposition is cached on
disk, keyed by the file's content, the scale and the orientation.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..exceptions import ReachGraspError
from ..files import cache_dir

MESH_SUFFIXES = (".obj", ".stl", ".glb", ".gltf", ".ply")


DECOMPOSITION_VERSION = 1  # bump when the decomposition changes: cached pieces are then redone


class MeshError(ReachGraspError):
    """A mesh file that cannot describe an object: missing, not a mesh, empty, flat."""


@dataclass(frozen=True)
class PreparedMesh:
    """A mesh in its object's frame and its convex decomposition.

    Attributes:
        vertices, faces: the mesh (object frame, metres).
        pieces: the convex pieces' vertices, each an (n, 3) array (object frame).
        piece_files: each piece as an OBJ file, for Bullet.
        volume: of the pieces' convex hulls [m³] (the mesh need not be closed).
        centre_of_mass, inertia: of the pieces at unit density (object frame).
    """

    vertices: np.ndarray
    faces: np.ndarray
    pieces: tuple[np.ndarray, ...]
    piece_files: tuple[str, ...]
    volume: float
    centre_of_mass: np.ndarray
    inertia: np.ndarray


def _rotation(roll: float, pitch: float) -> np.ndarray:
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return Ry @ Rx


PYBULLET_DATA = "pybullet_data:"  # a path prefix: the meshes that ship with pybullet


def resolve_mesh_path(path: str | os.PathLike) -> Path:
    """``path``, with a leading ``pybullet_data:`` meaning pybullet's data folder."""
    text = str(path)
    if text.startswith(PYBULLET_DATA):
        import pybullet_data

        return Path(pybullet_data.getDataPath()) / text[len(PYBULLET_DATA):]
    return Path(text)


def portable_mesh_path(path: str | os.PathLike) -> str:
    """``path`` as a mesh path that holds on another machine: under pybullet's data
    folder, ``pybullet_data:<relative path>``; otherwise as it is."""
    import pybullet_data

    resolved, data = Path(path).resolve(), Path(pybullet_data.getDataPath()).resolve()
    if resolved.is_relative_to(data):
        return PYBULLET_DATA + resolved.relative_to(data).as_posix()
    return str(path)


def urdf_mesh(path: str | os.PathLike) -> dict:
    """What a one-link object URDF says of its mesh: ``mesh_path`` and ``scale`` (its
    first collision mesh, else its first visual one) and, when it gives them,
    ``friction`` (lateral) and ``mass_kg``; e.g. pybullet's ``teddy_vhacd.urdf``."""
    import xml.etree.ElementTree as ET

    path = resolve_mesh_path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as err:
        raise MeshError(f"{path} is not a readable URDF ({type(err).__name__}: {err})") from err
    out: dict = {}
    for kind in ("collision", "visual"):
        mesh = root.find(f".//{kind}/geometry/mesh")
        if mesh is not None and mesh.get("filename"):
            scale = [float(v) for v in (mesh.get("scale") or "1 1 1").split()]
            if len(set(scale)) != 1:
                raise MeshError(f"{path}: the mesh's scale {scale} is not uniform; only uniform "
                                "scales are supported")
            filename = mesh.get("filename").removeprefix("package://")
            out = {"mesh_path": str((path.parent / filename).resolve()), "scale": scale[0]}
            break
    if not out:
        raise MeshError(f"{path} has no <mesh> in a collision or visual element")
    for key, tag in (("friction", ".//contact/lateral_friction"), ("mass_kg", ".//inertial/mass")):
        element = root.find(tag)
        if element is not None and element.get("value") is not None:
            out[key] = float(element.get("value"))
    return out


def load_mesh(path: str | os.PathLike):
    """The mesh of ``path`` as one ``trimesh.Trimesh``, or a MeshError that says what is wrong."""
    import trimesh

    path = resolve_mesh_path(path)
    redo = f"give a mesh file ({', '.join(MESH_SUFFIXES)}) with triangles"
    if not path.is_file():
        raise MeshError(f"mesh file {path} does not exist; {redo}")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"{path}: {path.suffix or 'no suffix'} is not a mesh format read here; {redo}")
    if path.stat().st_size == 0:
        raise MeshError(f"{path} is empty; {redo}")
    try:
        mesh = trimesh.load(str(path), force="mesh", process=True)
    except Exception as err:  # trimesh raises many kinds on garbage
        raise MeshError(f"{path} could not be read as a mesh ({type(err).__name__}: {err}); "
                        f"{redo}") from err
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or len(mesh.vertices) < 4:
        raise MeshError(f"{path} holds no triangles; {redo}")
    if not np.isfinite(mesh.vertices).all():
        raise MeshError(f"{path} has vertices that are not finite numbers; fix or re-export the mesh")
    extent = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    if np.sort(extent)[0] < 1e-6 * max(extent.max(), 1e-12):
        raise MeshError(f"{path} is flat (extent {extent.round(6).tolist()}): it encloses no volume "
                        "that a hand could grasp or collide with")
    return mesh


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


@contextlib.contextmanager
def _quiet_stdout():
    """V-HACD writes its progress to the C stdout: hold it back."""
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


def _read_obj_objects(path: Path) -> list[np.ndarray]:
    """The vertices of each object (``o`` block) of V-HACD's OBJ output."""
    pieces, current, vertices = [], [], []
    for line in path.read_text().splitlines():
        if line.startswith("o "):
            if current:
                pieces.append(np.array(current))
            current = []
        elif line.startswith("v "):
            v = [float(x) for x in line.split()[1:4]]
            vertices.append(v)
            current.append(v)
    if current:
        pieces.append(np.array(current))
    return pieces


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    tmp = path.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)


@lru_cache(maxsize=32)
def prepare_mesh(path: str, scale: float = 1.0, roll: float = 0.0, pitch: float = 0.0) -> PreparedMesh:
    """``path``'s mesh in its object frame, and its convex decomposition (cached on disk)."""
    import pybullet as pb
    import trimesh

    if not (np.isfinite(scale) and scale > 0):
        raise MeshError(f"scale must be a positive number; got {scale!r}")
    mesh = load_mesh(path)
    V = (mesh.vertices * scale) @ _rotation(roll, pitch).T
    lo, hi = V.min(axis=0), V.max(axis=0)
    V = V - np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
    faces = np.asarray(mesh.faces)
    key = hashlib.sha256(repr((_file_hash(resolve_mesh_path(path)), float(scale), float(roll), float(pitch),
                               DECOMPOSITION_VERSION)).encode()).hexdigest()[:20]
    folder = cache_dir() / "meshes" / key
    if not (folder / "done").is_file():
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            source, out = Path(tmp) / "in.obj", Path(tmp) / "out.obj"
            _write_obj(source, V, faces)
            client = pb.connect(pb.DIRECT)
            try:
                with _quiet_stdout():
                    pb.vhacd(str(source), str(out), str(Path(tmp) / "log.txt"), resolution=200000,
                             physicsClientId=client)
            finally:
                pb.disconnect(client)
            pieces = [p for p in _read_obj_objects(out) if len(p) >= 4] if out.is_file() else []
            if not pieces:  # V-HACD found nothing: the convex hull of the whole mesh
                pieces = [V]
            for k, p in enumerate(pieces):
                hull = trimesh.Trimesh(p, process=True).convex_hull
                _write_obj(folder / f"piece{k}.obj", hull.vertices, hull.faces)
        (folder / "done").write_text(str(len(pieces)))
    count = int((folder / "done").read_text())
    files = tuple(str(folder / f"piece{k}.obj") for k in range(count))
    hulls = [trimesh.load(f, force="mesh", process=False).convex_hull for f in files]
    volume = float(sum(h.volume for h in hulls))
    com = sum(h.volume * h.center_mass for h in hulls) / volume
    inertia = np.zeros((3, 3))
    for h in hulls:  # each hull's inertia at unit density, moved to the common centre (parallel axes)
        d = h.center_mass - com
        inertia += h.moment_inertia + h.volume * (d @ d * np.eye(3) - np.outer(d, d))
    return PreparedMesh(V, faces, tuple(np.asarray(h.vertices) for h in hulls), files, volume, com, inertia)
