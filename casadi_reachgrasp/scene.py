"""Scene objects, described once for every consumer (DESIGN §8).

Each object has a world pose and is built from primitives. ``ssvs()`` gives
its swept-sphere volumes for the optimiser's collision model; ``primitives()``
gives boxes and cylinders in the object frame for physics and mesh checks, so
the two never disagree about where the object is.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from dataclasses import fields as dataclass_fields

import numpy as np

from .exceptions import ProblemError
from .ssv import Capsule, Rss, Sphere


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of quaternions (N, 4), x y z w, normalised first: in
    numpy, bit for bit as scipy's Rotation computes them (IPOPT's path, and a Bullet
    replay, can turn on the last bit), without the 0.25 s import of scipy.spatial; the grasp
    evaluator converts its hand's every pose with them."""
    q = np.asarray(q, float)
    x, y, z, w = (q / np.sqrt(np.sum(q * q, axis=1, keepdims=True))).T
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.stack([np.stack([x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)], axis=-1),
                     np.stack([2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)], axis=-1),
                     np.stack([2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2], axis=-1)], axis=-2)


def matrix_quaternion(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (x y z w) of a rotation matrix, by the largest of its four
    candidate components (Shepperd's method), bit for bit as scipy's Rotation."""
    R = np.asarray(R, float)
    d = np.array([R[0, 0], R[1, 1], R[2, 2], R[0, 0] + R[1, 1] + R[2, 2]])
    k = int(np.argmax(d))
    q = np.empty(4)
    if k == 3:
        q[:] = [R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1], 1 + d[3]]
    else:
        i, j, m = k, (k + 1) % 3, (k + 2) % 3
        q[i] = 1 - d[3] + 2 * R[i, i]
        q[j] = R[j, i] + R[i, j]
        q[m] = R[m, i] + R[i, m]
        q[3] = R[m, j] - R[j, m]
    return q / np.sqrt(np.sum(q * q))


def rotation_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Primitive:
    """A box (``size`` = full extents [m]), or a cylinder or capsule along z
    (``size`` = (radius, length of the axis segment)), or a convex hull
    (``mesh_file``, an OBJ of its vertices, ``size`` empty), in the object frame."""

    kind: str  # "box", "cylinder", "capsule" or "convex"
    size: tuple[float, ...]
    position: np.ndarray  # in the object frame [m]
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    mesh_file: str = ""


@dataclass(frozen=True)
class SceneObject:
    """Base of scene objects: a name, a world position [m] and a yaw [rad]."""

    name: str
    position: tuple[float, float, float]
    yaw: float = 0.0

    @property
    def R(self) -> np.ndarray:
        """Rotation of the object frame in the world."""
        return rotation_z(self.yaw)

    @property
    def p(self) -> np.ndarray:
        return np.asarray(self.position, dtype=float)

    def to_world(self, point: np.ndarray) -> np.ndarray:
        return self.p + self.R @ np.asarray(point, dtype=float)

    def ssvs(self) -> dict[str, Capsule | Rss | Sphere]:
        raise NotImplementedError

    def primitives(self) -> list[Primitive]:
        raise NotImplementedError


@dataclass(frozen=True)
class Table(SceneObject):
    """A table; ``position`` is the centre of the top surface.

    The top (size_x × size_y × thickness) is a rectangle-swept sphere with its
    core at mid-thickness and radius thickness/2; the legs are not modelled.
    """

    size_x: float = 0.6
    size_y: float = 1.0
    thickness: float = 0.04

    def __post_init__(self) -> None:
        if min(self.size_x, self.size_y, self.thickness) <= 0:
            raise ProblemError(f"table {self.name}: sizes must be positive")

    def ssvs(self) -> dict[str, Rss]:
        r = 0.5 * self.thickness
        return {self.name: Rss(
            center=self.to_world([0.0, 0.0, -r]), u=self.R[:, 0], v=self.R[:, 1],
            half_u=0.5 * self.size_x - r, half_v=0.5 * self.size_y - r, radius=r)}

    def primitives(self) -> list[Primitive]:
        return [Primitive("box", (self.size_x, self.size_y, self.thickness),
                          np.array([0.0, 0.0, -0.5 * self.thickness]))]


@dataclass(frozen=True)
class Cylinder(SceneObject):
    """A cylinder (stick) lying along the object frame's y-axis; ``position`` is its centre."""

    radius: float = 0.02
    length: float = 0.4

    def __post_init__(self) -> None:
        if self.radius <= 0 or self.length <= 0:
            raise ProblemError(f"cylinder {self.name}: radius and length must be positive")

    @property
    def axis(self) -> np.ndarray:
        """The cylinder axis in the world."""
        return self.R[:, 1]

    def ssvs(self) -> dict[str, Capsule]:
        half = 0.5 * self.length - self.radius
        return {self.name: Capsule(self.to_world([0, -half, 0]), self.to_world([0, half, 0]),
                                   self.radius)}

    def primitives(self) -> list[Primitive]:
        R_y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # z -> y
        return [Primitive("cylinder", (self.radius, self.length), np.zeros(3), R_y)]


@dataclass(frozen=True)
class Basket(SceneObject):
    """A box-like basket with a semicircular handle; ``position`` is the centre of its floor.

    The body (size_x × size_y × height, open top) is modelled by its floor and
    four walls; the handle is an arc of radius ``handle_radius`` in the object's
    x–z plane, from one rim to the other, as a chain of ``handle_links``
    capsules of radius ``handle_thickness``.
    """

    size_x: float = 0.30
    size_y: float = 0.20
    height: float = 0.12
    wall: float = 0.01
    handle_radius: float = 0.14
    handle_thickness: float = 0.012
    handle_links: int = 8

    def __post_init__(self) -> None:
        if min(self.size_x, self.size_y, self.height, self.wall, self.handle_radius,
               self.handle_thickness) <= 0 or self.handle_links < 2:
            raise ProblemError(f"basket {self.name}: sizes must be positive, handle_links ≥ 2")

    def handle_point(self, u: float) -> np.ndarray:
        """Point of the handle's centre line at arc parameter u ∈ [0, π] (object frame)."""
        r = self.handle_radius
        return np.array([r * np.cos(u), 0.0, self.height + r * np.sin(u)])

    def handle_tangent(self, u: float) -> np.ndarray:
        return np.array([-np.sin(u), 0.0, np.cos(u)])

    def _handle_segments(self) -> list[tuple[np.ndarray, np.ndarray]]:
        us = np.linspace(0.0, np.pi, self.handle_links + 1)
        return [(self.handle_point(a), self.handle_point(b)) for a, b in zip(us[:-1], us[1:])]

    def ssvs(self) -> dict[str, Capsule | Rss]:
        out: dict[str, Capsule | Rss] = {}
        w = 0.5 * self.wall
        hx, hy, h = 0.5 * self.size_x, 0.5 * self.size_y, self.height
        out[f"{self.name}_floor"] = Rss(self.to_world([0, 0, w]), self.R[:, 0], self.R[:, 1],
                                        hx - w, hy - w, w)
        for sign in (-1, 1):
            out[f"{self.name}_wall_x{sign:+d}"] = Rss(
                self.to_world([sign * (hx - w), 0, 0.5 * h]), self.R[:, 1], self.R[:, 2],
                hy - w, 0.5 * h - w, w)
            out[f"{self.name}_wall_y{sign:+d}"] = Rss(
                self.to_world([0, sign * (hy - w), 0.5 * h]), self.R[:, 0], self.R[:, 2],
                hx - w, 0.5 * h - w, w)
        for i, (a, b) in enumerate(self._handle_segments()):
            out[f"{self.name}_handle{i}"] = Capsule(self.to_world(a), self.to_world(b),
                                                    self.handle_thickness)
        return out

    def primitives(self) -> list[Primitive]:
        hx, hy, h, t = 0.5 * self.size_x, 0.5 * self.size_y, self.height, self.wall
        prims = [Primitive("box", (self.size_x, self.size_y, t), np.array([0, 0, 0.5 * t]))]
        for sign in (-1, 1):
            prims.append(Primitive("box", (t, self.size_y, h), np.array([sign * (hx - 0.5 * t), 0, 0.5 * h])))
            prims.append(Primitive("box", (self.size_x, t, h), np.array([0, sign * (hy - 0.5 * t), 0.5 * h])))
        for a, b in self._handle_segments():
            axis = b - a
            length = float(np.linalg.norm(axis))
            z = axis / length
            x = np.cross([0.0, 1.0, 0.0], z)
            R = np.column_stack([x / np.linalg.norm(x), [0.0, 1.0, 0.0], z])
            prims.append(Primitive("capsule", (self.handle_thickness, length), 0.5 * (a + b), R))
        return prims


@dataclass(frozen=True)
class Block(SceneObject):
    """A box resting on a surface; ``position`` is the centre of its bottom face."""

    size_x: float = 0.04
    size_y: float = 0.04
    height: float = 0.04

    def ssvs(self) -> dict[str, Rss]:
        sizes = np.array([self.size_x, self.size_y, self.height])
        thin = int(np.argmin(sizes))  # swept by the sphere; the other two span the core
        r = 0.5 * sizes[thin]
        u, v = [k for k in range(3) if k != thin]
        return {self.name: Rss(self.to_world([0, 0, 0.5 * self.height]), self.R[:, u], self.R[:, v],
                               0.5 * sizes[u] - r, 0.5 * sizes[v] - r, r)}

    def primitives(self) -> list[Primitive]:
        return [Primitive("box", (self.size_x, self.size_y, self.height),
                          np.array([0.0, 0.0, 0.5 * self.height]))]


@dataclass(frozen=True)
class Bottle(SceneObject):
    """An upright cylinder (a bottle) standing on a surface; ``position`` is the centre of
    its bottom face. Its SSV is the capsule over its axis from bottom to top, which
    encloses it (a box's rectangle-swept sphere would cut its edges)."""

    radius: float = 0.035
    height: float = 0.3

    def __post_init__(self) -> None:
        if self.radius <= 0 or self.height <= 0:
            raise ProblemError(f"bottle {self.name}: radius and height must be positive")

    def ssvs(self) -> dict[str, Capsule]:
        return {self.name: Capsule(self.to_world([0.0, 0.0, 0.0]), self.to_world([0.0, 0.0, self.height]),
                                   self.radius)}

    def primitives(self) -> list[Primitive]:
        return [Primitive("cylinder", (self.radius, self.height), np.array([0.0, 0.0, 0.5 * self.height]))]


@dataclass(frozen=True)
class MeshObject(SceneObject):
    """An object given by a mesh file (OBJ, STL, GLB or PLY) or a URDF's mesh.

    ``position`` is the centre of the bottom of the mesh's bounding box (where it
    rests), ``yaw`` turns it about z; ``roll`` and ``pitch`` orient the mesh in the
    object's frame (how it rests: the frame itself stays upright, so a task map
    learned for one resting pose holds at any position and yaw), and ``scale``
    scales it. One description feeds every consumer (:mod:`.meshes`): the
    optimiser's SSVs are one capsule or sphere enclosing each piece of its convex
    decomposition, Bullet's body is those pieces with the mass and inertia of
    ``density_kg_m3``, and ``check`` takes the mesh itself.
    """

    mesh_path: str = ""
    scale: float = 1.0
    roll: float = 0.0
    pitch: float = 0.0
    density_kg_m3: float = 500.0
    friction: float = 1.0  # Bullet's lateral friction of the object

    def __post_init__(self) -> None:
        if not self.mesh_path:
            raise ProblemError(f"mesh object {self.name}: give mesh_path, a mesh file")
        if not (np.isfinite([self.scale, self.roll, self.pitch, self.density_kg_m3, self.friction]).all()
                and self.scale > 0 and self.density_kg_m3 > 0 and self.friction >= 0):
            raise ProblemError(f"mesh object {self.name}: scale and density must be positive, "
                               "friction ≥ 0, roll and pitch finite")

    @property
    def prepared(self):
        """The mesh in the object frame and its convex pieces (:func:`meshes.prepare_mesh`)."""
        from .meshes import prepare_mesh

        return prepare_mesh(str(self.mesh_path), float(self.scale), float(self.roll), float(self.pitch))

    @property
    def mass_kg(self) -> float:
        return self.density_kg_m3 * self.prepared.volume

    def ssvs(self) -> dict[str, Capsule | Sphere]:
        from .collision import fit_capsule

        out: dict[str, Capsule | Sphere] = {}
        for k, piece in enumerate(self.prepared.pieces):
            a, b, r = fit_capsule(piece)
            if np.linalg.norm(b - a) < 1e-9:
                out[f"{self.name}_{k}"] = Sphere(self.to_world(a), r)
            else:
                out[f"{self.name}_{k}"] = Capsule(self.to_world(a), self.to_world(b), r)
        return out

    def primitives(self) -> list[Primitive]:
        return [Primitive("convex", (), np.zeros(3), mesh_file=f) for f in self.prepared.piece_files]


def _moved(obj: SceneObject, position: np.ndarray, R: np.ndarray, yaw: float, name: str) -> SceneObject:
    """``obj`` (given in a local frame) moved into the world by (position, R)."""
    return replace(obj, name=name, position=tuple(position + R @ obj.p), yaw=obj.yaw + yaw)


@dataclass(frozen=True)
class Arrangement:
    """An object resting on its fixtures (table, supports), in the object's frame.

    The grasp evaluator simulates exactly this; a problem places it in the
    world with :meth:`placed`, so the task map learned here stays valid there.
    """

    name: str
    obj: SceneObject  # at the origin, yaw 0
    fixtures: tuple[SceneObject, ...]  # static, relative to the object frame

    def placed(self, position: tuple[float, float, float], yaw: float = 0.0,
               prefix: str = "", support_yaw: float | None = None
               ) -> tuple[SceneObject, list[SceneObject]]:
        """The object and its fixtures with the object frame at (position, yaw) in the world.

        With ``support_yaw`` the tables keep that yaw instead of turning with the
        object (the stick turned on a table square to the robot): each table turns
        about the object's position, so the object still rests above the same point
        of it. Supports on the table (the stick's blocks) turn with the object.
        """
        p, R = np.asarray(position, float), rotation_z(yaw)
        obj = _moved(self.obj, p, R, yaw, prefix + self.obj.name)
        fixtures = []
        for f in self.fixtures:
            if support_yaw is not None and isinstance(f, Table):
                fixtures.append(_moved(f, p, rotation_z(support_yaw), support_yaw, prefix + f.name))
            else:
                fixtures.append(_moved(f, p, R, yaw, prefix + f.name))
        return obj, fixtures


def cylinder_arrangement() -> Arrangement:
    """A stick (r = 2 cm, 0.5 m) lying along y on two blocks, 8 cm above a table
    whose front edge runs 8 cm in front of it (object −x side).

    The blocks leave room for the fingers and the thumb under the stick, so a
    power grasp is possible between them.
    """
    radius, block_h = 0.02, 0.08
    top = -(radius + block_h)
    stick = Cylinder("stick", position=(0.0, 0.0, 0.0), radius=radius, length=0.5)
    blocks = tuple(Block(f"block{i}", position=(0.0, y, top), size_x=0.06, size_y=0.04, height=block_h)
                   for i, y in enumerate((-0.21, 0.21)))
    table = Table("table", position=(0.22, 0.0, top), size_x=0.6, size_y=1.0)
    return Arrangement("cylinder", stick, (table,) + blocks)


def basket_arrangement() -> Arrangement:
    """A basket (floor at the object origin) on a table; its handle spans x. The
    table's front edge runs 8 cm beyond the basket's +y side (turned toward the
    robot when the basket is placed with yaw = π/2)."""
    basket = Basket("basket", position=(0.0, 0.0, 0.0))
    edge = 0.5 * basket.size_y + 0.08
    return Arrangement("basket", basket, (Table("table", position=(0.0, edge - 0.3, 0.0),
                                                size_x=1.0, size_y=0.6),))


ARRANGEMENTS = {"cylinder": cylinder_arrangement, "basket": basket_arrangement}


def mesh_arrangement(obj: MeshObject) -> Arrangement:
    """A mesh object standing at the origin of a 0.6 m square table (its top at z = 0)."""
    local = replace(obj, position=(0.0, 0.0, 0.0), yaw=0.0)
    return Arrangement(obj.name, local, (Table("table", position=(0.0, 0.0, 0.0), size_x=0.6, size_y=0.6),))


def mesh_spec(obj: MeshObject) -> str:
    """The name of a mesh object's arrangement, as the map learners and their workers pass
    it: ``mesh:`` and the object's description (:func:`describe`) as JSON."""
    return "mesh:" + json.dumps(describe(obj))


MESH_META_FIELDS = {"path": "mesh_path", "scale": "scale", "roll": "roll", "pitch": "pitch",
                    "density_kg_m3": "density_kg_m3", "friction": "friction"}


def mesh_meta(obj: MeshObject) -> dict:
    """What a map file records of the mesh object it was learned on (``meta.mesh``)."""
    return {key: getattr(obj, field) for key, field in MESH_META_FIELDS.items()}


def map_arrangement(meta: dict) -> Arrangement:
    """The arrangement a task map was learned on, from its meta: a reference object by
    name, or the mesh object its ``mesh`` entry describes."""
    mesh = meta.get("mesh")
    if isinstance(mesh, dict):
        try:
            values = {field: mesh[key] for key, field in MESH_META_FIELDS.items() if key in mesh}
            return mesh_arrangement(MeshObject(str(meta["object"]), (0.0, 0.0, 0.0), **values))
        except (KeyError, TypeError, ValueError) as err:
            raise ProblemError(f"the map's meta.mesh is malformed ({type(err).__name__}: {err}); "
                               "it needs path and scale") from err
    return arrangement(str(meta["object"]))


def arrangement(name: str) -> Arrangement:
    """A reference object arrangement by name (``cylinder`` or ``basket``), or a mesh
    object on a table named by :func:`mesh_spec`."""
    from .exceptions import UnknownNameError

    if name.startswith("mesh:"):
        try:
            obj = from_description(json.loads(name[len("mesh:"):]))
        except ValueError as err:  # JSONDecodeError is a ValueError
            raise ProblemError(f"a mesh object is named mesh:<its description as JSON>; got "
                               f"{name!r}") from err
        if not isinstance(obj, MeshObject):
            raise ProblemError(f"mesh:… must describe a MeshObject; got a {type(obj).__name__}")
        return mesh_arrangement(obj)
    if name not in ARRANGEMENTS:
        raise UnknownNameError("object", name, ARRANGEMENTS)
    return ARRANGEMENTS[name]()


def stands_inside(other: SceneObject, obj: SceneObject) -> bool:
    """Whether ``other``'s base point lies within the footprint of ``obj``'s boxes and above
    its lowest face: a load carried in it (a bottle in the basket), not a fixture. A
    support's base (a table's top, where ``obj`` stands) is not above it."""
    boxes = [p for p in obj.primitives() if p.kind == "box"]
    if not boxes:
        return False
    lo = np.min([p.position - 0.5 * np.abs(p.rotation) @ np.array(p.size) for p in boxes], axis=0)
    hi = np.max([p.position + 0.5 * np.abs(p.rotation) @ np.array(p.size) for p in boxes], axis=0)
    local = obj.R.T @ (other.p - obj.p)
    return bool(np.all(local[:2] > lo[:2]) and np.all(local[:2] < hi[:2]) and local[2] > lo[2] + 1e-3)


def arrangement_around(obj: SceneObject, others: list[SceneObject]) -> Arrangement:
    """The arrangement a grasp evaluator simulates for ``obj`` in a scene: the object at
    the origin, the ``others`` as fixtures in its frame. Objects standing inside ``obj``
    (:func:`stands_inside`) are left out: held fixed they would stop the lift, and
    carried they rise with it; the motion's mesh check keeps the hand off them."""
    R = obj.R
    local = replace(obj, position=(0.0, 0.0, 0.0), yaw=0.0)
    fixtures = tuple(replace(o, position=tuple(R.T @ (o.p - obj.p)), yaw=o.yaw - obj.yaw)
                     for o in others if not stands_inside(o, obj))
    return Arrangement(obj.name, local, fixtures)


def describe(obj: SceneObject) -> dict:
    """A JSON-ready description of a scene object (its type and every field)."""
    fields = {f.name: getattr(obj, f.name) for f in dataclass_fields(obj)}
    fields["position"] = [float(v) for v in obj.position]
    return {"type": type(obj).__name__, **fields}


OBJECT_TYPES = {cls.__name__: cls for cls in (Table, Cylinder, Basket, Block, Bottle, MeshObject)}


def from_description(description: dict) -> SceneObject:
    """The scene object of :func:`describe`; ProblemError names what is wrong."""
    from .exceptions import UnknownNameError

    if not isinstance(description, dict) or "type" not in description:
        raise ProblemError(f"a scene object description must be a JSON object with a type; "
                           f"got {description!r}")
    kind = description["type"]
    if kind not in OBJECT_TYPES:
        raise UnknownNameError("scene object type", str(kind), OBJECT_TYPES)
    cls = OBJECT_TYPES[kind]
    known = {f.name for f in dataclass_fields(cls)}
    values = {k: v for k, v in description.items() if k != "type"}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ProblemError(f"{kind}: unknown fields {unknown}; valid fields are {sorted(known)}")
    try:
        values["position"] = tuple(float(v) for v in values["position"])
        obj = cls(**values)
    except (KeyError, TypeError, ValueError) as err:
        raise ProblemError(f"{kind} {values.get('name', '?')}: {type(err).__name__}: {err}") from err
    if len(obj.position) != 3 or not np.isfinite([*obj.position, obj.yaw]).all():
        raise ProblemError(f"{kind} {obj.name}: position must be 3 finite numbers, yaw finite")
    return obj


class Scene:
    """The objects around the robot, by name."""

    def __init__(self, *objects: SceneObject) -> None:
        self.objects: dict[str, SceneObject] = {}
        for obj in objects:
            self.add(obj)

    def add(self, obj: SceneObject) -> SceneObject:
        if obj.name in self.objects:
            raise ProblemError(f'scene already has an object named "{obj.name}"')
        self.objects[obj.name] = obj
        return obj

    def __getitem__(self, name: str) -> SceneObject:
        from .exceptions import UnknownNameError

        if name not in self.objects:
            raise UnknownNameError("scene object", name, self.objects)
        return self.objects[name]

    def ssvs(self) -> dict[str, Capsule | Rss | Sphere]:
        out: dict[str, Capsule | Rss | Sphere] = {}
        for obj in self.objects.values():
            out.update(obj.ssvs())
        return out
