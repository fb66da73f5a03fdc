"""The grasp evaluator's sequence in MuJoCo: does a grasp that holds in Bullet hold here too?

The same hand (the evaluator's URDF of the robot's hand), the same arrangement (the object
free at the origin, the tables fixed), the same sequence and pass rule as
:class:`~casadi_reachgrasp.learn.evaluator.GraspEvaluator`: the open hand at the pregrasp
pose g, the approach along its axis until it touches (at most 4 cm), the fingers closed,
the lift of 10 cm, the turn of 0.3 rad, a settle of 0.2 s; it holds if the object came up
at least half the lift and the thumb and a finger still touch it. The palm follows a mocap
body through a weld, as Bullet's hand follows its fixed constraint; the fingers are the
whole robot's motors of :mod:`.world` (their effort limits, the same gain rule).

``benchmarks/map_in_mujoco.py`` replays a task map's grasps here (docs/design.md §12).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from ..learn.evaluator import EvaluatorConfig
from ..learn.hand import HandModel
from ..scene.arrangements import Arrangement
from ..scene.poses import quaternion_matrices
from .world import ARMATURE_PER_NM, add_object, mujoco_compiler, pd_gains, wxyz

STEPS_PER_TICK = 4  # MuJoCo steps of 2 ms per evaluator tick of 1/120 s


class MujocoGraspEvaluator:
    """C(g) in MuJoCo for one arrangement: :meth:`holds` replays a pregrasp pose."""

    def __init__(self, arrangement: Arrangement, hand: HandModel,
                 config: EvaluatorConfig = EvaluatorConfig()) -> None:
        self.arrangement, self.hand, self.config = arrangement, hand, config
        root = ET.parse(hand.urdf_path).getroot()
        mujoco_compiler(root)
        spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
        spec.option.timestep = config.timestep_s / STEPS_PER_TICK
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        palm = spec.worldbody.first_body()
        palm.add_freejoint()
        spec.worldbody.add_body(name="holder", mocap=True)
        weld = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1="holder", name2=palm.name,
                                 objtype=mujoco.mjtObj.mjOBJ_BODY)
        # As stiff as MuJoCo allows (a time constant of two steps): at 0.01 s the palm gave way
        # to the fingers' squeeze, and grasps that hold on the whole simulated robot failed.
        weld.solref = [2 * spec.option.timestep, 1.0]
        effort = {j.get("name"): float(j.find("limit").get("effort")) for j in root.findall("joint")
                  if j.find("limit") is not None}
        self.fingers = [j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE]
        for joint in spec.joints:
            if joint.name in self.fingers:
                joint.armature = ARMATURE_PER_NM * effort[joint.name]
        for name in self.fingers:
            act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-effort[name], effort[name]]
            act.gaintype, act.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
        add_object(spec, arrangement.obj, True, config)
        for fixture in arrangement.fixtures:
            add_object(spec, fixture, False, config)
        self.model = m = spec.compile()
        target = m.body(f"object:{arrangement.obj.name}").id
        m.body_mass[target], m.body_inertia[target] = (
            config.object_mass_kg, m.body_inertia[target] * config.object_mass_kg / m.body_mass[target])
        mujoco.mj_setConst(m, mujoco.MjData(m))
        self.target, self.palm = target, m.body(palm.name).id
        self.hand_bodies = {b for b in range(m.nbody) if b == self.palm or self._below_palm(b)}
        self.names = {b: m.body(b).name for b in self.hand_bodies}
        # Gains from the fingers' inertia at the open hand (the rule of world.joint_gains).
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        dofs = [m.jnt_dofadr[m.joint(n).id] for n in self.fingers]
        inertia = M[dofs, dofs]
        kp, kd = pd_gains(inertia)
        m.actuator_gainprm[:, 0], m.actuator_biasprm[:, 1], m.actuator_biasprm[:, 2] = kp, -kp, -kd
        self.qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in self.fingers])

    def _below_palm(self, b: int) -> bool:
        while b > 0:
            b = self.model.body_parentid[b]
            if b == self.palm:
                return True
        return False

    def _touching(self, d: mujoco.MjData) -> tuple[set[str], bool]:
        """The hand's links on the object, and whether the hand touches anything."""
        m, links, any_contact = self.model, set(), False
        for c in d.contact[:d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if (b1 in self.hand_bodies) == (b2 in self.hand_bodies):
                continue
            any_contact = True
            hand, other = (b1, b2) if b1 in self.hand_bodies else (b2, b1)
            if other == self.target:
                links.add(self.names[hand])
        return links, any_contact

    def holds(self, g_pos: np.ndarray, g_quat: np.ndarray) -> bool:
        """Whether the grasp whose pregrasp pose in the object frame is g holds here."""
        m, cfg, hand = self.model, self.config, self.hand
        d = mujoco.MjData(m)
        palm_R = quaternion_matrices(np.asarray(g_quat, float)[None])[0]  # x y z w, as Bullet's
        palm_p = np.asarray(g_pos, float) - palm_R @ hand.grasp_center
        targets = np.array([hand.preshape.get(n, 0.0) for n in self.fingers])

        def place(p: np.ndarray, Rm: np.ndarray) -> None:
            d.mocap_pos[0], d.mocap_quat[0] = p, wxyz(Rm)

        def tick(n: int = 1) -> None:
            for _ in range(n * STEPS_PER_TICK):
                d.ctrl[:] = targets
                mujoco.mj_step(m, d)

        d.qpos[:3], d.qpos[3:7] = palm_p, wxyz(palm_R)
        d.qpos[self.qadr] = targets
        place(palm_p, palm_R)
        mujoco.mj_forward(m, d)
        if any(c.dist < -cfg.start_penetration_m for c in d.contact[:d.ncon]
               if (m.geom_bodyid[c.geom1] in self.hand_bodies) != (m.geom_bodyid[c.geom2] in self.hand_bodies)):
            return False
        start_z = d.xpos[self.target][2]
        approach, travelled = palm_R @ hand.approach_axis, 0.0
        while travelled < cfg.max_approach_m and not self._touching(d)[1]:
            travelled += cfg.approach_step_m
            place(palm_p + travelled * approach, palm_R)
            tick(2)
        palm_p = palm_p + travelled * approach
        ticks = int(cfg.close_s / cfg.timestep_s)
        open_ = targets.copy()
        closed = np.array([hand.closed.get(n, hand.preshape.get(n, 0.0)) for n in self.fingers])
        for k in range(1, ticks + 1):  # the fingers close over half the phase, as in the simulation
            targets = open_ + min(1.0, 2 * k / ticks) * (closed - open_)
            tick()
        n_lift = int(cfg.lift_s / cfg.timestep_s)
        for k in range(1, n_lift + 1):
            place(palm_p + np.array([0, 0, cfg.lift_m * k / n_lift]), palm_R)
            tick()
        lifted = palm_p + np.array([0, 0, cfg.lift_m])
        n_rot = int(cfg.rotate_s / cfg.timestep_s)
        for k in range(1, n_rot + 1):
            a = cfg.rotate_rad * k / n_rot
            Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
            place(lifted, Rx @ palm_R)
            tick()
        tick(int(0.2 / cfg.timestep_s))
        links, _ = self._touching(d)
        thumb = any(link in hand.thumb_links for link in links)
        finger = any("index" in link or "middle" in link for link in links)
        return bool(d.xpos[self.target][2] - start_z >= 0.5 * cfg.lift_m and thumb and finger)
