"""Independent checks of an exported solution (``reachgrasp check TRAJ.csv``).

They use neither the optimiser's model nor its costs:

- **grasp**: the final hand pose relative to the object to grasp is replayed
  in the Bullet grasp evaluator, which must succeed (skipped for a point
  target on no object, or a hand without an evaluator), and so are 8 copies
  of it moved by up to 2 mm and 2°: the share that holds is reported;
- **collisions**: the robot's real collision meshes from the URDF (Pinocchio's
  geometry model, with the locked fingers at their preshape) against the
  scene's primitives, at every step: minimum distance, and any contact with
  link names and time;
- **robot**: joint limits, and the drift of the feet and the centre of mass.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import ProblemError, TrajectoryFileError, is_number
from .export import read_sidecar, read_trajectory
from .robot import load_robot
from .scene import MeshObject


@dataclass
class Verdict:
    name: str
    passed: bool
    detail: str
    skipped: bool = False  # the check does not apply (it passes, and says why)

    @property
    def label(self) -> str:
        return "SKIP" if self.skipped else ("PASS" if self.passed else "FAIL")


@dataclass
class ExportedScene:
    """The scene of an exported solution: every object, and the one to grasp (if any)."""

    objects: list
    target: object | None

    @property
    def others(self) -> list:
        return [o for o in self.objects if self.target is None or o.name != self.target.name]


def _scene_from_meta(meta: dict) -> ExportedScene:
    """The objects of the sidecar (``objects``), or of its reference arrangement
    (``scene``, written by earlier versions), or none."""
    from .scene import arrangement, from_description

    if meta.get("objects") is not None:
        if not isinstance(meta["objects"], list):
            raise TrajectoryFileError("the sidecar's objects must be a list of descriptions")
        try:
            objects = [from_description(d) for d in meta["objects"]]
        except ProblemError as err:
            raise TrajectoryFileError(f"the sidecar's objects: {err}") from err
        name = meta.get("target_object")
        target = next((o for o in objects if o.name == name), None)
        if name is not None and target is None:
            raise TrajectoryFileError(f"the sidecar's target_object {name!r} is not among its objects")
        return ExportedScene(objects, target)
    scene = meta.get("scene")
    if not scene:
        return ExportedScene([], None)
    try:
        position = tuple(float(v) for v in scene["position"])
        yaw = float(scene["yaw"])
        name, prefix = str(scene["arrangement"]), str(scene.get("prefix", ""))
    except (KeyError, TypeError, ValueError) as err:
        raise TrajectoryFileError(f"the sidecar's scene is malformed ({type(err).__name__}: {err}); "
                                  "it needs arrangement, position (3 numbers) and yaw") from err
    if len(position) != 3 or not np.isfinite([*position, yaw]).all():
        raise TrajectoryFileError(f"the sidecar's scene position must be 3 finite numbers and its "
                                  f"yaw finite; got {scene['position']}, {scene['yaw']}")
    obj, fixtures = arrangement(name).placed(position, yaw, prefix)
    return ExportedScene([obj, *fixtures], obj)


# The grasp check passes a final pose when most of its replays hold, its own and its
# perturbed copies' alike. The pose's own replay alone is no verdict: near a grasp that
# holds in only some of its neighbours, Bullet's outcome flips with round-off (2 of the
# 242 basket map grasps, replayed from their stored poses with the code that learned
# them, failed on a later machine though they held when learned), and a robot never
# reaches a pose to 0.1 mm anyway.
GRASP_PASS_SHARE = 0.5


@dataclass
class GraspReplay:
    """The Bullet replay of a final hand pose: where the hand is in the object's frame, the
    quality of the grasp there, and the share of ``samples`` perturbed replays that hold."""

    object_name: str
    position: np.ndarray
    quality: float
    robustness: float
    samples: int
    position_m: float
    angle_deg: float
    hull_tolerance_m: float = 0.0  # the hand's hulls thinned this much (0: the URDF's meshes)

    @property
    def held(self) -> int:
        """How many of the perturbed replays hold."""
        return round(self.robustness * self.samples)

    @property
    def replays_held(self) -> int:
        """How many of all the replays hold: the pose's own and its perturbed copies'."""
        return int(self.quality > 0) + self.held

    @property
    def passes(self) -> bool:
        """More than :data:`GRASP_PASS_SHARE` of all the replays hold."""
        return self.replays_held > GRASP_PASS_SHARE * (self.samples + 1)


def replay_grasp(robot, q_T: np.ndarray, meta: dict) -> GraspReplay | str:
    """Replay the final hand pose (Pinocchio's, at ``q_T``) relative to the object to grasp
    in the Bullet evaluator, the other objects around it as they stood (``meta``: a
    sidecar's ``robot``, ``objects`` and ``target_object``), and 8 perturbed copies of it,
    with the hand's hulls as the map's grasps were simulated (``hull_tolerance_m``).
    A string says why there is nothing to replay (no object to grasp, no evaluator)."""
    from scipy.spatial.transform import Rotation

    from .grasp_eval import EvaluatorConfig, GraspEvaluator, Perturbations, load_hand
    from .scene import arrangement_around

    hulls = meta.get("hull_tolerance_m", 0.0)
    if not (is_number(hulls) and hulls >= 0):
        raise TrajectoryFileError(f"the sidecar's hull_tolerance_m must be a number ≥ 0 [m]; got {hulls!r}")
    scene = _scene_from_meta(meta)
    obj = scene.target
    if obj is None:
        return "the goal is a point, not a grasp of an object"
    try:
        hand_model = load_hand(meta["robot"], robot.active_hand)
    except ProblemError:
        return f"no evaluator for this hand ({meta['robot']}, {robot.active_hand})"
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(q_T))
    hand = data.oMf[robot.model.getFrameId(robot.hand_frame)]
    p = obj.R.T @ (hand.translation - obj.p)
    quat = Rotation.from_matrix(obj.R.T @ hand.rotation).as_quat()
    evaluator = GraspEvaluator(arrangement_around(obj, scene.others), hand_model,
                               EvaluatorConfig(hull_tolerance_m=float(hulls)))
    shake = Perturbations()
    try:
        quality = evaluator.evaluate(p, quat)
        robustness = evaluator.robustness(p, quat, shake)
    finally:
        evaluator.close()
    return GraspReplay(obj.name, p, quality, robustness, shake.samples, shake.position_m, shake.angle_deg,
                       float(hulls))


def check_grasp(robot, q_T: np.ndarray, meta: dict) -> Verdict:
    """The grasp check: most of the Bullet replays of the final hand pose and of its
    perturbed copies must hold (:func:`replay_grasp`, :attr:`GraspReplay.passes`). Skipped
    when the goal is no object's grasp, or the hand has no evaluator."""
    replay = replay_grasp(robot, q_T, meta)
    if isinstance(replay, str):
        return Verdict("grasp", True, replay, skipped=True)
    where = ", ".join(f"{v:+.3f}" for v in replay.position)
    return Verdict("grasp", replay.passes,
                   f"Bullet replays of the final hand pose (at ({where}) m in the {replay.object_name}'s "
                   f"frame): {replay.replays_held} of {replay.samples + 1} hold"
                   + ("" if replay.passes else ", not a majority")
                   + f" (the pose itself: quality {replay.quality:.3f}"
                   + ("" if replay.quality > 0 else ", the grasp fails")
                   + f"; {replay.held} of {replay.samples} moved up to {1000 * replay.position_m:g} mm "
                   f"and turned up to {replay.angle_deg:g}°: robustness {replay.robustness:.2f})"
                   + (f"; the hand's hulls thinned to {1000 * replay.hull_tolerance_m:g} mm, as the map's "
                      "grasps were simulated" if replay.hull_tolerance_m else ""))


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
                             _full_configuration(self.robot, q))
        names = [g.name for g in self.geom.geometryObjects]
        return [(res.min_distance, names[pair.first], names[pair.second])
                for res, pair in zip(self.gdata.distanceResults, self.geom.collisionPairs)]


def check_collisions(robot, Q: np.ndarray, meta: dict, dt: float) -> Verdict:
    scene = _scene_from_meta(meta)
    if not scene.objects:
        return Verdict("collisions", True, "no scene objects: nothing to collide with (the "
                                           "robot's self-collision is not checked)")
    meshes = MeshScene(robot, scene.objects, target=scene.target.name if scene.target else None)
    worst = (np.inf, "", 0)
    contacts = []
    for t, q in enumerate(Q.T):
        for d, first, second in meshes.distances(q):
            if d < worst[0]:
                worst = (d, f"{first}–{second}", t)
            if d <= 0 and len(contacts) < 5:
                contacts.append(f"{first}–{second} at t = {t * dt:.2f} s")
    d, pair, t = worst
    detail = f"URDF meshes against the scene: minimum distance {1000 * d:.1f} mm ({pair}, t = {t * dt:.2f} s)"
    if contacts:
        detail += "; collisions: " + "; ".join(contacts)
    return Verdict("collisions", not contacts, detail)


def _full_configuration(robot, q: np.ndarray) -> np.ndarray:
    full = robot.full_model
    q_full = pin.neutral(full)
    q_full[:7] = robot.to_pinocchio(q)[:7]
    for name in robot.joint_names:
        q_full[full.joints[full.getJointId(name)].idx_q] = q[robot.joint_index(name)]
    for name, value in robot.spec.preshape.items():
        q_full[full.joints[full.getJointId(name)].idx_q] = value
    return q_full


def check_robot(robot, Q: np.ndarray, dt: float, *, feet_tol_m: float = 1e-3,
                com_tol_m: float = 1e-3) -> Verdict:
    lo, hi = robot.lower[6:, None], robot.upper[6:, None]
    over = np.maximum(Q[6:] - hi, lo - Q[6:])
    problems = []
    if (over > 1e-9).any():
        j, t = np.unravel_index(int(np.argmax(over)), over.shape)
        problems.append(f"{robot.joint_names[j]} {over[j, t]:.4f} rad past its limit at t = {t * dt:.2f} s")
    model, data = robot.model, robot.model.createData()
    feet0 = com0 = None
    feet_drift = com_drift = 0.0
    for q in Q.T:
        q_pin = robot.to_pinocchio(q)
        pin.framesForwardKinematics(model, data, q_pin)
        feet = [data.oMf[model.getFrameId(f)].translation.copy() for f in robot.feet_frames]
        com = pin.centerOfMass(model, data, q_pin)[:2]
        feet0 = feet if feet0 is None else feet0
        com0 = com if com0 is None else com0
        feet_drift = max(feet_drift, *(np.linalg.norm(a - b) for a, b in zip(feet, feet0)))
        com_drift = max(com_drift, float(np.linalg.norm(com - com0)))
    if feet_drift > feet_tol_m:
        problems.append(f"the feet drift more than {1000 * feet_tol_m:g} mm")
    if com_drift > com_tol_m:
        problems.append(f"the centre of mass drifts more than {1000 * com_tol_m:g} mm")
    detail = (f"joint limits {'kept' if not (over > 1e-9).any() else 'violated'}; feet drift "
              f"{1000 * feet_drift:.3f} mm; centre-of-mass drift {1000 * com_drift:.3f} mm")
    return Verdict("robot", not problems, detail + ("; " + "; ".join(problems) if problems else ""))


def read_exported(csv_path: str | Path) -> tuple[dict, object, np.ndarray, float]:
    """An exported trajectory and its JSON sidecar, validated: (sidecar, robot, Q (nq ×
    rows), dt [s]).

    The sidecar must be JSON naming the robot and the time step, the CSV's
    columns must be the robot's joints and every value a finite number;
    TrajectoryFileError names the defect.
    """
    if not Path(csv_path).is_file():
        raise TrajectoryFileError(f"{csv_path} does not exist; export a solution with "
                                  "`reachgrasp solve --csv PATH`")
    meta = read_sidecar(csv_path)
    header, data = read_trajectory(csv_path)
    steps = meta.get("steps")
    if isinstance(steps, int) and len(data) != steps + 1:
        raise TrajectoryFileError(f"{csv_path} has {len(data)} rows, but its sidecar says "
                                  f"{steps} steps ({steps + 1} rows): the file was cut short or "
                                  "edited; re-export it with `reachgrasp solve --csv`")
    robot = load_robot(meta["robot"], active_hand=str(meta.get("hand_side", "right")))
    joints = header[1:1 + robot.nq]
    if joints != robot.names:
        missing = [n for n in robot.names if n not in header]
        extra = [n for n in joints if n not in robot.names]
        raise TrajectoryFileError(
            f"{csv_path}: the columns after t must be the {robot.nq} joints of {meta['robot']} in "
            f"order; missing {missing[:5]}, unexpected {extra[:5]}")
    return meta, robot, data[:, 1:1 + robot.nq].T, float(meta["dt_s"])


def check_solution(csv_path: str | Path) -> list[Verdict]:
    """All three checks of an exported trajectory and its JSON sidecar (validated
    first, :func:`read_exported`)."""
    meta, robot, Q, dt = read_exported(csv_path)
    return [check_grasp(robot, Q[:, -1], meta), check_collisions(robot, Q, meta, dt),
            check_robot(robot, Q, dt)]
