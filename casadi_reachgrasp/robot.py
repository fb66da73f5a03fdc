"""Robot loading: example-robot-data or a URDF, parsed by Pinocchio.

The motion problem uses an *active model*: the URDF with its finger joints
locked at an open preshape, and the floating base replaced by six virtual
joints ``base_x, base_y, base_z, base_roll, base_pitch, base_yaw`` with
R = Rz(yaw) Ry(pitch) Rx(roll). A configuration ``q`` of the active model is
therefore ``[base (6), URDF joints (n)]``; :meth:`Robot.to_pinocchio` maps it
to Pinocchio's ``[x y z, quaternion, joints]`` for reference computations.
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import ProblemError, ReachGraspError, UnknownNameError

BASE_JOINT_NAMES = ("base_x", "base_y", "base_z", "base_roll", "base_pitch", "base_yaw")
ONE_DOF_JOINTS = {
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
}


@dataclass(frozen=True)
class RobotSpec:
    """What the motion problem needs to know about a robot beyond its URDF."""

    hand_frames: dict[str, str]  # side -> palm frame
    feet_frames: tuple[str, str]
    locked_joints: tuple[str, ...] = ()  # fnmatch patterns, e.g. finger joints
    preshape: dict[str, float] = field(default_factory=dict)  # locked joint -> [rad]
    posture: dict[str, float] = field(default_factory=dict)  # initial joint -> [rad]
    srdf_posture: str | None = None  # reference configuration name in the SRDF
    sole_height_m: float = 0.0  # height of the foot frames above the ground
    grasp_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)  # in the palm frame
    # The palm normal in the grasp-centre frame: the y-axis, as task maps store it.
    approach_axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    # Grasp centre in the palm frame [m]: where an enclosed object's axis lies.
    # The hand task controls this point; it becomes the frame "<side>_grasp_center".
    grasp_center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # Capsule segments: name -> links whose collision meshes it encloses. The
    # first link is the capsule's frame; locked finger links are merged in.
    # Segments of one side are mirrored to the other (see ``mirror``) unless given.
    capsules: dict[str, tuple[str, ...]] = field(default_factory=dict)
    # Segments whose links one capsule would enclose loosely (a gripper finger with
    # its fingertips): name -> number of capsules, fitted to clusters of the vertices
    # and named "<segment>_<i>". Mirrored like ``capsules``.
    capsule_pieces: dict[str, int] = field(default_factory=dict)
    # The side the hand data above (grasp centre, axes) describe; the other hand's
    # are its mirror image through the robot's sagittal plane, with names mapped by
    # swapping the two words of ``mirror``.
    reference_side: str = "right"
    mirror: tuple[str, str] = ("right", "left")

    def mirrored(self, name: str) -> str:
        """``name`` with the words of ``mirror`` swapped (right_elbow -> left_elbow)."""
        a, b = self.mirror
        return name.replace(a, "\0").replace(b, a).replace("\0", b)


_G1_FINGERS = ("*_hand_index_*", "*_hand_middle_*", "*_hand_thumb_*")
ROBOT_SPECS: dict[str, RobotSpec] = {
    "g1_with_hands": RobotSpec(
        hand_frames={"right": "right_hand_palm_link", "left": "left_hand_palm_link"},
        feet_frames=("left_ankle_roll_link", "right_ankle_roll_link"),
        locked_joints=_G1_FINGERS,
        # Open preshape: fingers straight, thumb turned to oppose them.
        preshape={"right_hand_thumb_0_joint": 0.0, "left_hand_thumb_0_joint": 0.0},
        posture={
            "left_hip_pitch_joint": -0.3, "left_knee_joint": 0.6, "left_ankle_pitch_joint": -0.3,
            "right_hip_pitch_joint": -0.3, "right_knee_joint": 0.6, "right_ankle_pitch_joint": -0.3,
            "left_shoulder_pitch_joint": 0.2, "left_shoulder_roll_joint": 0.25,
            "left_elbow_joint": 0.6,
            "right_shoulder_pitch_joint": 0.2, "right_shoulder_roll_joint": -0.25,
            "right_elbow_joint": 0.6,
        },
        sole_height_m=0.0,
        grasp_axis=(0.0, 0.0, 1.0),
        # Dex3 fingers extend along palm +x and close toward +y (the thumb side).
        grasp_center=(0.09, 0.04, 0.0),
        capsules={
            "right_palm": ("right_hand_palm_link", "right_wrist_yaw_link",
                           "right_hand_thumb_0_link"),
            "right_fingers": ("right_hand_palm_link", "right_hand_index_0_link",
                              "right_hand_index_1_link", "right_hand_middle_0_link",
                              "right_hand_middle_1_link"),
            "right_thumb": ("right_hand_thumb_1_link", "right_hand_thumb_2_link"),
            "right_forearm": ("right_elbow_link", "right_wrist_roll_link"),
            "right_upper_arm": ("right_shoulder_yaw_link", "right_shoulder_roll_link"),
            "torso": ("torso_link",),
            "pelvis": ("pelvis_contour_link",),
            "left_thigh": ("left_hip_yaw_link",),
            "right_thigh": ("right_hip_yaw_link",),
            "left_shin": ("left_knee_link",),
            "right_shin": ("right_knee_link",),
        },
    ),
    "talos": RobotSpec(
        hand_frames={"right": "gripper_right_base_link", "left": "gripper_left_base_link"},
        feet_frames=("left_sole_link", "right_sole_link"),
        locked_joints=("gripper_*",),
        srdf_posture="half_sitting",
        # The fingers of talos_reduced are fixed, open, and point along the gripper
        # base's −z; they close along its y. An object held between them lies along x.
        grasp_axis=(1.0, 0.0, 0.0),
        approach_axis=(0.0, 0.0, -1.0),
        grasp_center=(0.016, 0.0, -0.10),
        capsules={
            "right_gripper": ("gripper_right_base_link", "gripper_right_motor_double_link",
                              "gripper_right_motor_single_link"),
            "right_double_finger": ("gripper_right_inner_double_link",
                                    "gripper_right_fingertip_1_link", "gripper_right_fingertip_2_link"),
            "right_single_finger": ("gripper_right_inner_single_link", "gripper_right_fingertip_3_link"),
            "right_wrist": ("arm_right_7_link", "wrist_right_ft_link", "wrist_right_ft_tool_link"),
            "right_forearm": ("arm_right_5_link", "arm_right_6_link"),
            "right_elbow": ("arm_right_4_link",),
            "right_upper_arm": ("arm_right_3_link",),
            "right_shoulder": ("arm_right_2_link",),
            "torso": ("torso_2_link",),
            "pelvis": ("base_link",),
            "head": ("head_2_link",),
            "right_thigh": ("leg_right_3_link",),
            "right_shin": ("leg_right_4_link",),
        },
        # One capsule over a finger and its fingertips is 5 cm thick and reaches 2 cm
        # past the meshes, enough to keep the gripper off a grasp on a table.
        capsule_pieces={"right_double_finger": 3, "right_single_finger": 2},
    ),
}
# The robots whose hand the grasp evaluator simulates (its closing is the Dex3's): task maps
# can be learned for these only.
EVALUATED_ROBOTS = ("g1_with_hands",)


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
    from .codegen import cache_dir
    from .export import atomic_write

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


class Robot:
    """A humanoid's active model: fingers locked, floating base as six joints.

    Attributes:
        name: robot name (example-robot-data name or URDF stem).
        urdf_path: the URDF it was built from.
        full_model: Pinocchio model of the whole URDF with a free-flyer root.
        model: Pinocchio model with the locked joints removed (the reference
            for every kinematic quantity of the active model).
        joint_names: URDF joint names of the active model, in ``q`` order.
        names: ``BASE_JOINT_NAMES + joint_names``.
        lower, upper: position limits of ``q`` [m, rad]; ±inf for the base.
        hand_frame: frame of the active hand's palm.
        feet_frames: the two foot frames held by the controller.
        grasp_axis: body-fixed grasp axis in the palm frame.
    """

    def __init__(
        self,
        urdf_path: str | os.PathLike,
        *,
        spec: RobotSpec,
        name: str | None = None,
        active_hand: str = "right",
        srdf_path: str | os.PathLike | None = None,
    ) -> None:
        self.urdf_path = Path(urdf_path)
        self.name = name or self.urdf_path.stem
        self.spec = spec
        if not self.urdf_path.is_file():
            raise ProblemError(f"URDF file {self.urdf_path} does not exist")
        # The model is built from the bytes that content_hash keys the caches by, so a
        # file changed after loading cannot pair old numbers with a new key.
        self._urdf_bytes = self.urdf_path.read_bytes()
        try:
            self.full_model = pin.buildModelFromXML(self._urdf_bytes.decode(), pin.JointModelFreeFlyer())
        except (UnicodeDecodeError, RuntimeError, ValueError) as e:
            raise ProblemError(f"URDF file {self.urdf_path} could not be read as a robot model "
                               f"({str(e).strip()[:300]}); give a valid URDF") from None
        full = self.full_model
        if active_hand not in spec.hand_frames:
            raise UnknownNameError("hand", active_hand, spec.hand_frames)

        locked = [
            n for n in full.names[2:]
            if any(fnmatch.fnmatchcase(n, p) for p in spec.locked_joints)
        ]
        q_lock = pin.neutral(full)
        for joint_name, value in spec.preshape.items():
            self._set_joint(full, q_lock, joint_name, value)
        for joint_name in locked:  # the preshape must respect the URDF limits
            idx = full.joints[full.getJointId(joint_name)].idx_q
            q_lock[idx] = np.clip(q_lock[idx], full.lowerPositionLimit[idx], full.upperPositionLimit[idx])
        self.locked_joint_names = locked
        self.model = pin.buildReducedModel(full, [full.getJointId(n) for n in locked], q_lock)

        for joint in self.model.joints[2:]:
            if joint.shortname() not in ONE_DOF_JOINTS:
                raise ProblemError(
                    f"joint type {joint.shortname()} is not supported; supported types are "
                    f"{sorted(ONE_DOF_JOINTS)} (lock such joints in the RobotSpec)"
                )
        self.joint_names = list(self.model.names[2:])
        self.names = list(BASE_JOINT_NAMES) + self.joint_names
        lo = np.asarray(self.model.lowerPositionLimit)[7:]
        hi = np.asarray(self.model.upperPositionLimit)[7:]
        self.lower = np.concatenate([np.full(6, -np.inf), lo])
        self.upper = np.concatenate([np.full(6, np.inf), hi])

        self.palm_frame = self.check_frame(spec.hand_frames[active_hand])
        self.active_hand = active_hand
        self.grasp_center, self.grasp_axis, self.approach_axis = self._hand_data(active_hand)
        self.hand_frame = self._add_grasp_center_frame(active_hand)
        self.feet_frames = tuple(self.check_frame(f) for f in spec.feet_frames)
        self.srdf_path = Path(srdf_path) if srdf_path else None
        self.q_default = self._default_posture()

    def palm_mirror(self) -> np.ndarray:
        """P = R_otherᵀ M R_ref, the reflection that maps the reference palm's axes to
        the other palm's (M: y -> −y in the base frame, at the neutral posture).

        Raises ProblemError if the two palms are not mirror images of each other.
        """
        full, spec = self.full_model, self.spec
        sides = list(spec.hand_frames)
        other = next(s for s in sides if s != spec.reference_side)
        data = full.createData()
        pin.framesForwardKinematics(full, data, pin.neutral(full))
        ref = data.oMf[full.getFrameId(spec.hand_frames[spec.reference_side])]
        oth = data.oMf[full.getFrameId(spec.hand_frames[other])]
        M = np.diag([1.0, -1.0, 1.0])
        P = oth.rotation.T @ M @ ref.rotation
        symmetric = (np.linalg.norm(M @ ref.translation - oth.translation) < 1e-3
                     and np.abs(np.abs(P) - np.round(np.abs(P))).max() < 1e-3)
        if not symmetric:
            raise ProblemError(f"the {other} palm is not the mirror image of the "
                               f"{spec.reference_side} one; give a RobotSpec for that hand")
        return np.round(P)

    def _hand_data(self, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Grasp centre [m], grasp axis and approach axis of ``side``'s palm frame."""
        spec = self.spec
        data = [np.asarray(v, dtype=float)
                for v in (spec.grasp_center, spec.grasp_axis, spec.approach_axis)]
        if side == spec.reference_side or len(spec.hand_frames) < 2:
            return tuple(data)
        P = self.palm_mirror()
        return tuple(P @ v for v in data)

    def capsule_segments(self) -> dict[str, tuple[str, ...]]:
        """The spec's capsule segments and, for every segment of one side, its mirror
        on the other side (when the spec does not give it and the links exist)."""
        segments = dict(self.spec.capsules)
        for name, links in self.spec.capsules.items():
            twin, twin_links = self.spec.mirrored(name), tuple(map(self.spec.mirrored, links))
            if twin != name and twin not in segments and all(map(self.full_model.existFrame, twin_links)):
                segments[twin] = twin_links
        return segments

    def capsule_pieces(self, segment: str) -> int:
        """How many capsules segment ``segment`` is fitted with (its spec's, or its
        mirror's)."""
        pieces = self.spec.capsule_pieces
        return int(pieces.get(segment, pieces.get(self.spec.mirrored(segment), 1)))

    def subtree(self, model: pin.Model, joint: int) -> set[int]:
        """The joints at and below ``joint`` in ``model``."""
        below = {joint}
        for j in range(joint + 1, model.njoints):  # parents precede their children
            if model.parents[j] in below:
                below.add(j)
        return below

    def arm_roots(self) -> dict[str, int]:
        """Per side, the first joint of the arm in the active model: the first on the
        way from the root to that palm that no other palm's way shares."""
        model = self.model
        chains = {}
        for side, frame in self.spec.hand_frames.items():
            j, chain = model.frames[model.getFrameId(frame)].parentJoint, []
            while j > 0:
                chain.append(j)
                j = model.parents[j]
            chains[side] = chain[::-1]
        roots = {}
        for side, chain in chains.items():
            shared = set().union(*(set(c) for s, c in chains.items() if s != side))
            roots[side] = next((j for j in chain if j not in shared), chain[-1])
        return roots

    def segment_roles(self, frames: dict[str, str]) -> dict[str, str]:
        """Role of each capsule (name -> frame) from the kinematic tree: "hand" below the
        active palm's joint, "arm" elsewhere in the active arm, "other_arm" in another
        arm, "body" for the rest (trunk, legs, head)."""
        model = self.model
        palm_joint = model.frames[model.getFrameId(self.palm_frame)].parentJoint
        hand = self.subtree(model, palm_joint)
        arms = {side: self.subtree(model, j) for side, j in self.arm_roots().items()}
        roles = {}
        for name, frame in frames.items():
            j = model.frames[model.getFrameId(frame)].parentJoint
            if j in hand:
                roles[name] = "hand"
            elif j in arms[self.active_hand]:
                roles[name] = "arm"
            elif any(j in below for side, below in arms.items() if side != self.active_hand):
                roles[name] = "other_arm"
            else:
                roles[name] = "body"
        return roles

    def hand_links(self) -> set[str]:
        """Links of the URDF (full model, fingers included) that belong to the active hand."""
        full = self.full_model
        joint = full.frames[full.getFrameId(self.palm_frame)].parentJoint
        below = self.subtree(full, joint)
        return {f.name for f in full.frames if f.parentJoint in below}

    def _add_grasp_center_frame(self, side: str) -> str:
        """Add the frame the hand task controls: the palm frame moved to the grasp centre."""
        palm = self.model.frames[self.model.getFrameId(self.palm_frame)]
        offset = pin.SE3(np.eye(3), self.grasp_center)
        name = f"{side}_grasp_center"
        self.model.addFrame(pin.Frame(name, palm.parentJoint, self.model.getFrameId(self.palm_frame),
                                      palm.placement * offset, pin.FrameType.OP_FRAME))
        return name

    def content_hash(self) -> str:
        """SHA-256 of the URDF and of every mesh file it names that can be found: what
        anything cached from this robot's files (capsules, a hand URDF) is keyed by."""
        if getattr(self, "_content_hash", None) is None:
            self._content_hash = files_hash(self._urdf_bytes, self.urdf_path.parents)
        return self._content_hash

    @property
    def package_dirs(self) -> list[str]:
        """Folders in which ``package://`` mesh paths of the URDF are resolved."""
        return [str(p) for p in self.urdf_path.parents]

    @property
    def nq(self) -> int:
        """Dimension of the active model's configuration (6 base + joints)."""
        return len(self.names)

    @property
    def frame_names(self) -> list[str]:
        return [f.name for f in self.model.frames]

    def check_frame(self, frame: str) -> str:
        """Return ``frame`` if the model has it, else raise listing the frames."""
        if not self.model.existFrame(frame):
            raise UnknownNameError("frame", frame, self.frame_names)
        return frame

    def joint_index(self, joint: str) -> int:
        """Index of a joint (URDF or base name) in ``q``."""
        try:
            return self.names.index(joint)
        except ValueError:
            raise UnknownNameError("joint", joint, self.names) from None

    @staticmethod
    def _set_joint(model: pin.Model, q: np.ndarray, joint: str, value: float) -> None:
        if not model.existJointName(joint):
            raise UnknownNameError("joint", joint, model.names[1:])
        q[model.joints[model.getJointId(joint)].idx_q] = value

    def to_pinocchio(self, q: np.ndarray) -> np.ndarray:
        """Map an active-model ``q`` (6 base + joints) to Pinocchio's ``q``."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != self.nq:
            raise ValueError(f"q has {q.size} entries; the active model has {self.nq}: {self.names}")
        roll, pitch, yaw = q[3:6]
        R = pin.rpy.rpyToMatrix(roll, pitch, yaw)  # Rz(yaw) Ry(pitch) Rx(roll)
        quat = pin.Quaternion(R).coeffs()  # x y z w
        return np.concatenate([q[:3], quat, q[6:]])

    def from_pinocchio(self, q_pin: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_pinocchio`."""
        q_pin = np.asarray(q_pin, dtype=float)
        R = pin.Quaternion(q_pin[6], *q_pin[3:6]).toRotationMatrix()
        return np.concatenate([q_pin[:3], pin.rpy.matrixToRpy(R), q_pin[7:]])

    def _default_posture(self) -> np.ndarray:
        """Standing posture: spec posture (or SRDF reference), feet on z = 0."""
        q_pin = pin.neutral(self.model)
        if self.spec.srdf_posture and self.srdf_path and self.srdf_path.is_file():
            full_q = _srdf_configuration(self.full_model, self.srdf_path, self.spec.srdf_posture)
            if full_q is not None:
                for name in self.joint_names:
                    j_full = self.full_model.joints[self.full_model.getJointId(name)]
                    self._set_joint(self.model, q_pin, name, full_q[j_full.idx_q])
        for joint, value in self.spec.posture.items():
            self._set_joint(self.model, q_pin, joint, value)
        q_pin[7:] = np.clip(q_pin[7:], self.lower[6:], self.upper[6:])
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q_pin)
        foot_z = min(data.oMf[self.model.getFrameId(f)].translation[2] for f in self.feet_frames)
        q_pin[2] = self.spec.sole_height_m - foot_z
        return self.from_pinocchio(q_pin)


def _srdf_configuration(model: pin.Model, srdf: Path, name: str) -> np.ndarray | None:
    pin.loadReferenceConfigurations(model, str(srdf), False)
    configs = model.referenceConfigurations
    return np.array(configs[name]) if name in configs else None


def load_robot(
    name_or_urdf: str = "g1_with_hands",
    *,
    active_hand: str = "right",
    spec: RobotSpec | None = None,
) -> Robot:
    """Load a robot by example-robot-data name, or from a URDF path.

    Args:
        name_or_urdf: an example-robot-data name (default ``g1_with_hands``,
            the Unitree G1 with Dex3 hands) or a path to a ``.urdf`` file.
        active_hand: ``"right"`` or ``"left"``: the hand that reaches.
        spec: frames, locked joints and posture; required for a robot that has
            no entry in :data:`ROBOT_SPECS`.
    """
    path = Path(name_or_urdf)
    if path.suffix.lower() == ".urdf":
        if spec is None:
            spec = ROBOT_SPECS.get(path.stem)
        if spec is None:
            raise ProblemError(
                f"no RobotSpec for URDF {path.name}: pass spec=RobotSpec(hand_frames=..., "
                f"feet_frames=...) or use one of {sorted(ROBOT_SPECS)}"
            )
        return Robot(path, spec=spec, active_hand=active_hand)
    urdf, srdf = example_robot_files(name_or_urdf)
    spec = spec or ROBOT_SPECS.get(name_or_urdf)
    if spec is None:
        raise ProblemError(
            f'robot "{name_or_urdf}" has no RobotSpec (hand and feet frames); pass spec=... '
            f"or use one of {sorted(ROBOT_SPECS)}"
        )
    return Robot(urdf, spec=spec, name=name_or_urdf, active_hand=active_hand, srdf_path=srdf)
