"""A problem as plain data for a peer planner (``benchmarks/komo_peer.py``'s KOMO).

The robot's kinematic tree joint by joint from its Pinocchio model, its fitted capsules
and collision pairs with their margins, the scene's SSVs, the held feet, the masses for
the centre of mass, the start posture, the target, and Pinocchio's frames at four
postures so that the peer checks its own kinematics against them.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ProblemError
from ..model.ssv import Capsule, Rss, Sphere
from ..reach.costs import ExactTarget, StanceStep
from ..reach.map_cost import MapTarget
from ..reach.motion_model import collision_layout
from ..reach.problem import ReachProblem

GOAL_SET_HALF_M = 0.10  # a map goal's peer analogue: the stick's axis within ±10 cm of its centre

HINGES = ("JointModelRX", "JointModelRY", "JointModelRZ")


def _pose(M) -> dict:
    return {"p": M.translation.tolist(), "R": M.rotation.tolist()}


def _ssv(s) -> dict:
    if isinstance(s, Capsule):
        return {"kind": "capsule", "a": np.asarray(s.a).tolist(), "b": np.asarray(s.b).tolist(), "radius": s.radius}
    if isinstance(s, Rss):
        return {"kind": "rss", "center": np.asarray(s.center).tolist(), "u": np.asarray(s.u).tolist(),
                "v": np.asarray(s.v).tolist(), "half_u": s.half_u, "half_v": s.half_v, "radius": s.radius}
    if isinstance(s, Sphere):
        return {"kind": "sphere", "center": np.asarray(s.center).tolist(), "radius": s.radius}
    raise ProblemError(f"an SSV of kind {type(s).__name__} has no peer form")


def peer_scene(problem: ReachProblem) -> dict:
    """``problem`` as plain data (JSON-ready) for a peer planner; its goal an exact target,
    or a stick's map as a goal set along the stick's axis."""
    robot, model = problem.robot, problem.robot.model
    layout = collision_layout(problem)
    joints = []
    for j in range(2, model.njoints):  # 1 is the floating base
        kind = model.joints[j].shortname()
        if kind not in HINGES:
            raise ProblemError(f"joint {model.names[j]} is a {kind}: only axis-aligned hinges map onto rai")
        joints.append({"name": model.names[j], "parent": model.names[model.parents[j]],
                       "axis": kind[-1], "lower": float(model.lowerPositionLimit[model.joints[j].idx_q]),
                       "upper": float(model.upperPositionLimit[model.joints[j].idx_q]),
                       **_pose(model.jointPlacements[j])})
    masses = [{"joint": model.names[j], "mass": float(model.inertias[j].mass),
               "com": model.inertias[j].lever.tolist()}
              for j in range(1, model.njoints) if model.inertias[j].mass > 0]

    def frame(name: str) -> dict:
        f = model.frames[model.getFrameId(name)]
        return {"joint": model.names[f.parentJoint], **_pose(f.placement)}

    frames = {name: frame(name) for name in {robot.hand_frame, *robot.feet_frames,
                                               *(c.frame for c in layout.capsules)}}
    capsules = [{"name": c.name, "frame": c.frame, "a": c.a.tolist(), "b": c.b.tolist(),
                 "radius": float(c.radius)} for c in layout.capsules]
    # Pinocchio's numbers at the start and three random postures, for the peer's own check.
    data = model.createData()
    rng = np.random.default_rng(0)
    checks = []
    for k in range(4):
        q = robot.to_pinocchio(problem.q0).copy()
        if k:
            q[7:] = rng.uniform(model.lowerPositionLimit[7:], model.upperPositionLimit[7:])
            q[:3] += rng.normal(0, 0.1, 3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        pin.framesForwardKinematics(model, data, q)
        checks.append({"q": q.tolist(), "com": pin.centerOfMass(model, data, q).tolist(),
                       "frames": {n: _pose(data.oMf[model.getFrameId(n)]) for n in frames}})
    target = next(t for t in problem.costs.terms if isinstance(t, (ExactTarget, MapTarget)))
    if isinstance(target, ExactTarget):
        goal = {"kind": "exact", "center": list(target.position), "axis": list(target.axis),
                "tolerance_m": target.tolerance_m}
    else:
        stick = problem.scene[target.scene_object]
        goal = {"kind": "set", "center": stick.p.tolist(), "axis": stick.axis.tolist(), "half_m": GOAL_SET_HALF_M}
    return {"name": problem.name, "joints": joints, "masses": masses, "frames": frames, "capsules": capsules,
            "scene": {name: _ssv(s) for name, s in layout.scene.items()}, "hand": robot.hand_frame,
            "feet": list(robot.feet_frames), "pairs": [[p.robot_capsule, p.other, p.margin_m] for p in layout.pairs],
            "q0": checks[0]["q"], "fk_checks": checks, "goal": goal,
            "lower": model.lowerPositionLimit[7:].tolist(), "upper": model.upperPositionLimit[7:].tolist(),
            "duration_s": problem.dt * problem.attractor_config.steps, "steps": problem.attractor_config.steps,
            "free_stance": any(isinstance(t, StanceStep) for t in problem.costs.terms)}
