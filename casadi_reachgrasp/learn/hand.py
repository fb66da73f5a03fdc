"""The evaluator's hand: the subtree of the robot's URDF below the palm, as its own URDF.

For the G1 this is the Dex3 hand with its meshes; :func:`hand_with_simplified_hulls`
gives a copy with thinned convex hulls for faster contacts (docs/design.md §8).
"""
from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ProblemError, UnknownNameError, is_number, require
from ..files import cache_dir
from ..model.robot import load_robot
from ..model.robot_files import example_robot_files, find_mesh
from ..model.specs import EVALUATED_ROBOTS, ROBOT_SPECS


@dataclass(frozen=True)
class HandModel:
    """A hand extracted from a robot URDF: its own URDF and what C(g) needs."""

    robot: str
    side: str
    urdf_path: Path
    palm_link: str
    grasp_center: np.ndarray  # grasp-centre offset in the palm frame [m]
    approach_axis: np.ndarray  # palm-frame direction the hand moves to touch the object
    preshape: dict[str, float]  # open finger joint values [rad]
    closed: dict[str, float]  # closed finger joint targets [rad]
    thumb_links: tuple[str, ...]

    @property
    def name(self) -> str:
        return f"{self.robot}_{self.side}"


def _resolve_mesh(filename: str, search: list[Path]) -> str:
    if not filename.startswith("package://"):
        return filename
    found = find_mesh(filename, search)
    if found is None:
        raise ProblemError(f"mesh {filename} not found below {[str(s) for s in search]}")
    return str(found)


def extract_hand_urdf(robot_urdf: Path, palm_link: str, out_path: Path) -> Path:
    """Write the subtree of ``robot_urdf`` rooted at ``palm_link`` as its own URDF."""
    tree = ET.parse(robot_urdf)
    root = tree.getroot()
    links = {l.get("name"): l for l in root.findall("link")}
    if palm_link not in links:
        raise ProblemError(f'link "{palm_link}" not in {robot_urdf.name}; links are: {sorted(links)}')
    joints = root.findall("joint")
    keep, frontier = {palm_link}, [palm_link]
    kept_joints = []
    while frontier:
        parent = frontier.pop()
        for j in joints:
            if j.find("parent").get("link") == parent:
                child = j.find("child").get("link")
                keep.add(child)
                frontier.append(child)
                kept_joints.append(j)
    search = list(Path(robot_urdf).resolve().parents)
    hand = ET.Element("robot", {"name": f"hand_{palm_link}"})
    for name in [palm_link] + [j.find("child").get("link") for j in kept_joints]:
        link = links[name]
        for mesh in link.iter("mesh"):
            mesh.set("filename", _resolve_mesh(mesh.get("filename"), search))
        hand.append(link)
    for j in kept_joints:
        hand.append(j)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out_path.parent, suffix=".urdf")
    with os.fdopen(fd, "wb") as f:
        ET.ElementTree(hand).write(f)
    os.replace(tmp, out_path)
    return out_path


def _mesh_files(urdf: Path) -> list[str]:
    try:
        return [m.get("filename", "") for m in ET.parse(urdf).getroot().iter("mesh")]
    except (ET.ParseError, OSError):
        return [""]  # unreadable: extract it again


def load_hand(robot: str = "g1_with_hands", side: str = "right") -> HandModel:
    """The hand of an example-robot-data robot, extracted into a cached URDF."""
    if robot not in EVALUATED_ROBOTS:
        raise ProblemError(f"grasp evaluation knows the hand of {', '.join(EVALUATED_ROBOTS)} only; got \"{robot}\"")
    spec = ROBOT_SPECS[robot]
    if side not in spec.hand_frames:
        raise UnknownNameError("hand", side, spec.hand_frames)
    urdf, _ = example_robot_files(robot)
    palm = spec.hand_frames[side]
    # The grasp centre and approach axis of this side's palm frame (the left hand's are
    # the mirror image of the right's), exactly as the optimiser's hand task uses them.
    arm = load_robot(robot, active_hand=side)
    # Keyed by the robot's files: a changed URDF or mesh extracts the hand again.
    out = cache_dir() / f"hand_{robot}_{side}_{arm.content_hash()[:16]}.urdf"
    # The extracted URDF names its meshes by absolute path: extracted from another install of
    # the same files (another venv, since removed), its paths lead nowhere, and Bullet fails.
    if not out.is_file() or not all(Path(m).is_file() for m in _mesh_files(out)):
        extract_hand_urdf(urdf, palm, out)
    s = side
    # Dex3: index and middle close toward palm +y (positive angles), the thumb toward +x.
    closed = {f"{s}_hand_index_0_joint": 1.2, f"{s}_hand_index_1_joint": 1.5,
              f"{s}_hand_middle_0_joint": 1.2, f"{s}_hand_middle_1_joint": 1.5,
              f"{s}_hand_thumb_1_joint": -0.9, f"{s}_hand_thumb_2_joint": -1.5}
    if side == "left":
        closed = {k: -v for k, v in closed.items()}
    return HandModel(robot, side, out, palm, arm.grasp_center, arm.approach_axis,
                     {k: v for k, v in spec.preshape.items() if k.startswith(s)}, closed,
                     (f"{s}_hand_thumb_1_link", f"{s}_hand_thumb_2_link"))


def simplified_hull(vertices: np.ndarray, tolerance_m: float) -> np.ndarray:
    """The vertices of a convex polytope inside the convex hull of ``vertices`` whose
    facet planes every hull vertex lies within ``tolerance_m`` of: hull vertices are
    added farthest first. Bullet finds a convex shape's support point by scanning all
    its vertices, a third of an evaluation with the Dex3's hulls of up to 1125."""
    from scipy.spatial import ConvexHull

    require(is_number(tolerance_m) and tolerance_m > 0,
            f"the hull tolerance must be a length > 0 [m]; got {tolerance_m!r}")
    points = np.asarray(vertices, float)
    points = points[ConvexHull(points).vertices]
    directions = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, -1, 1], [1, 1, -1],
                           [-1, 1, 1]], float)
    chosen = sorted({int(i) for d in directions for i in (np.argmax(points @ d), np.argmin(points @ d))})
    while True:
        planes = ConvexHull(points[chosen]).equations
        outside = (points @ planes[:, :3].T + planes[:, 3]).max(axis=1)
        farthest = int(np.argmax(outside))
        if outside[farthest] <= tolerance_m or farthest in chosen:  # the second: round-off
            return points[chosen]
        chosen.append(farthest)


def hand_with_simplified_hulls(hand: HandModel, tolerance_m: float) -> Path:
    """A copy of the hand's URDF whose collision meshes are :func:`simplified_hull`
    STL files, in a folder of the cache beside it (written whole, then renamed, as
    several workers may ask for it at once). STL, as the URDF's own meshes: the same
    hull written as OBJ replays 222 of the basket map's 242 grasps, as STL 240."""
    import shutil

    import trimesh

    folder = hand.urdf_path.with_name(f"{hand.urdf_path.stem}_hull{tolerance_m * 1e6:g}um")
    if (folder / "hand.urdf").is_file():
        return folder / "hand.urdf"
    staging = Path(tempfile.mkdtemp(dir=folder.parent, prefix=folder.name + "."))
    tree = ET.parse(hand.urdf_path)
    for link in tree.getroot().findall("link"):
        for k, mesh in enumerate(m for c in link.findall("collision") for m in c.iter("mesh")):
            scale = np.array([float(v) for v in (mesh.get("scale") or "1 1 1").split()])
            vertices = np.asarray(trimesh.load(mesh.get("filename"), force="mesh").vertices) * scale
            kept = simplified_hull(vertices, tolerance_m)
            name = f"{link.get('name')}_{k}.stl"
            trimesh.convex.convex_hull(kept).export(staging / name)
            mesh.set("filename", str(folder / name))
            mesh.attrib.pop("scale", None)
    tree.write(staging / "hand.urdf")
    try:
        os.rename(staging, folder)
    except OSError:  # another process wrote it first
        shutil.rmtree(staging, ignore_errors=True)
    return folder / "hand.urdf"
