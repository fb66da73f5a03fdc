"""Robot specs: what the optimiser needs to know of a humanoid beyond its URDF.

A :class:`RobotSpec` names the hand frame and its grasp centre, the grasp and
approach axes, the feet, the locked finger preshape and the capsule segments. One
hand is described; the other is its mirror image, derived from the URDF.
"""
from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field

from ..exceptions import ProblemError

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


    def to_dict(self) -> dict:
        """The spec as JSON data (a sidecar's ``robot_spec``): tuples become lists."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "RobotSpec":
        """The spec that :meth:`to_dict` wrote. ProblemError names an unknown or malformed field."""
        if not isinstance(data, dict):
            raise ProblemError(f"a RobotSpec must be a JSON object; got {type(data).__name__}")
        hints = typing.get_type_hints(cls)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ProblemError(f"unknown RobotSpec fields {unknown}; valid fields are {sorted(names)}")
        values = {}
        for name, value in data.items():
            kind = typing.get_origin(hints[name]) or hints[name]
            try:
                if kind is tuple:
                    value = tuple(value)
                elif kind is dict and name in ("capsules",):
                    value = {str(k): tuple(v) for k, v in value.items()}
                elif kind is dict:
                    value = dict(value)
                elif kind is float:
                    value = float(value)
            except (TypeError, ValueError, AttributeError) as err:
                raise ProblemError(f"RobotSpec field {name!r} is malformed ({value!r}): {err}") from None
            values[name] = value
        try:
            return cls(**values)
        except TypeError as err:
            raise ProblemError(f"the RobotSpec is incomplete: {err}") from None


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
            # The wrist's pitch link too: left out, its mesh cut a stick and a basket's rim in
            # 2 of the benchmark's 500 problems while every capsule stayed clear.
            "right_forearm": ("right_elbow_link", "right_wrist_roll_link", "right_wrist_pitch_link"),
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
