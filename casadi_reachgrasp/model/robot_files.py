"""The robot's files: example-robot-data's URDF and SRDF, its meshes, and their hash.

The hash keys every cache built from a robot (fitted capsules, compiled steps), so
an edited URDF or mesh is never served a stale result.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

from ..exceptions import ProblemError, ReachGraspError, UnknownNameError
from ..files import atomic_write, cache_dir


def find_mesh(ref: str, search) -> Path | None:
    """The file a URDF mesh reference names, or None: ``package://pkg/...`` and relative
    paths are looked up below each folder of ``search``; ``file://`` paths as they are."""
    for prefix in ("package://", "file://"):
        if ref.startswith(prefix):
            ref = ref[len(prefix):]
            if prefix == "file://":
                return Path(ref) if Path(ref).is_file() else None
    if Path(ref).is_absolute():
        return Path(ref) if Path(ref).is_file() else None
    return next((Path(root) / ref for root in search if (Path(root) / ref).is_file()), None)


HASH_MEMO_ENTRIES = 32  # URDFs whose files_hash is remembered in the cache folder


def files_hash(urdf: bytes, search) -> str:
    """SHA-256 of a URDF's text and of every mesh file it names that :func:`find_mesh`
    finds below ``search``.

    Reading and hashing a robot's meshes takes 40–60 ms, so the digest is remembered in
    the cache folder (``file_hashes.json``) with each mesh's path, size and
    modification time, as make and git do: a mesh that was rewritten is read again. A
    URDF with a mesh that cannot be found is not remembered (the mesh may appear)."""
    memo_path = cache_dir() / "file_hashes.json"
    key = hashlib.sha256(urdf + repr([str(p) for p in search]).encode()).hexdigest()
    memo: dict = {}
    try:
        loaded = json.loads(memo_path.read_text())
        memo = loaded if isinstance(loaded, dict) else {}
        entry = memo.get(key)
        if entry is not None and all(_stamp(Path(path)) == [size, mtime]
                                     for path, size, mtime in entry["files"]):
            return entry["hash"]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass  # no memo yet, a mesh gone, or an unreadable memo: hash the files
    h, files, complete = hashlib.sha256(urdf), [], True
    for ref in sorted(set(re.findall(rb'filename="([^"]+)"', urdf))):
        mesh = find_mesh(ref.decode(errors="replace"), search)
        if mesh is None:
            complete = False
            continue
        stamp = _stamp(mesh)
        h.update(ref + mesh.read_bytes())
        files.append([str(mesh), *stamp])
    digest = h.hexdigest()
    if complete:
        memo.pop(key, None)
        memo[key] = {"hash": digest, "files": files}  # the newest last
        try:
            memo_path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(memo_path, json.dumps(dict(list(memo.items())[-HASH_MEMO_ENTRIES:])))
        except (OSError, ReachGraspError):
            pass  # a read-only cache: hash the files again next time
    return digest


def _stamp(path: Path) -> list[int]:
    st = path.stat()
    return [st.st_size, st.st_mtime_ns]


def example_robot_data_names() -> list[str]:
    """Names of the robots that example-robot-data can load."""
    from example_robot_data import robots_loader

    return sorted(robots_loader.ROBOTS)


def example_robot_files(name: str) -> tuple[Path, Path | None]:
    """URDF and SRDF paths of an example-robot-data robot (no meshes are loaded)."""
    from example_robot_data import robots_loader

    if name not in robots_loader.ROBOTS:
        raise UnknownNameError("robot", name, robots_loader.ROBOTS)
    loader = robots_loader.ROBOTS[name]
    if not loader.urdf_filename:
        raise ProblemError(f'robot "{name}" is described by SDF only; give a URDF path instead')
    subpath = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    model_dir = robots_loader.getModelPath(subpath)
    urdf = Path(model_dir, subpath)
    srdf = None
    if loader.srdf_filename:
        srdf = Path(model_dir, loader.path, loader.srdf_subpath, loader.srdf_filename)
    return urdf, srdf
