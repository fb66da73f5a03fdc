"""Execute an exported motion on the whole simulated robot (``reachgrasp simulate``).

The phases, after a settle of :attr:`SimSettings.settle_s` at the first posture:

1. **follow** the motion at the controller's rate (its rows, linearly interpolated);
2. **close** the grasping hand to the evaluator's closed posture;
3. **lift**: a continuation of the same whole-body controller (feet and centre of mass
   held) that takes the hand :attr:`SimSettings.lift_m` straight up;
4. **hold** the last posture for :attr:`SimSettings.hold_s`.

Without a grasp (a point target, or a hand the evaluator does not know) the motion is
followed and held, and the reach alone is judged.

Each joint's motor tracks its reference with a PD law plus a quasi-static gravity
feed-forward, τ = kp (q_ref − q) + kd (q̇_ref − q̇) + τ_g, its force clipped at the
URDF's effort limit by MuJoCo; τ_g is the gravity torque of the robot at its measured
posture with the base's share carried by the feet (the base rows of the bias force
balanced by the feet's wrenches through their Jacobians). The PD part runs inside
MuJoCo's implicit integrator, as a position actuator with a shifted set point.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from ..exceptions import ProblemError
from ..learn.evaluator import EvaluatorConfig
from ..learn.hand import HandModel, load_hand
from ..model.kinematics import KinematicTree
from ..model.robot import Robot
from ..reach.controller import ControllerConfig, WholeBodyController
from ..scene.descriptions import scene_from_meta
from .world import SimWorld, build_world, foot_jacobian, joint_gains, new_data, set_robot_state


@dataclass(frozen=True)
class SimSettings:
    settle_s: float = 0.3  # at the first posture, before the motion starts
    lift_m: float = EvaluatorConfig.lift_m
    lift_s: float = EvaluatorConfig.lift_s
    close_s: float = EvaluatorConfig.close_s
    hold_s: float = 1.0
    realtime: bool = False  # pace the simulation to the wall clock


@dataclass
class Trace:
    """What the simulation logged, at the plan's rows (every ``dt``) of every phase."""

    t: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)  # the project's q (base 6 + joints)
    fingers: list[dict[str, float]] = field(default_factory=list)
    q_ref: list[np.ndarray] = field(default_factory=list)
    hand: list[np.ndarray] = field(default_factory=list)
    hand_ref: list[np.ndarray] = field(default_factory=list)
    tilt_deg: list[float] = field(default_factory=list)
    feet: list[np.ndarray] = field(default_factory=list)
    object_pose: list[tuple[np.ndarray, float]] = field(default_factory=list)  # position, yaw
    hand_touches: list[set[str]] = field(default_factory=list)  # hand links on the target


@dataclass
class Contact:
    link: str
    other: str
    t_s: float
    phase: str
    depth_m: float  # the deepest penetration seen

    def as_dict(self) -> dict:
        return {"link": self.link, "object": self.other, "t_s": round(self.t_s, 4), "phase": self.phase,
                "depth_m": round(self.depth_m, 5)}


def lift_plan(robot: Robot, q_T: np.ndarray, q0: np.ndarray, task_dim: int, lift_m: float,
              steps: int) -> np.ndarray:
    """The whole-body controller's continuation from ``q_T``: the hand task's attractor
    raised ``lift_m`` in ``steps`` equal steps, its orientation kept, the feet and the
    centre of mass held at their values at ``q0`` (nq × steps)."""
    controller = WholeBodyController(KinematicTree(robot), ControllerConfig(hand_roll=task_dim == 6))
    step = controller.step_function()
    held = controller.held_targets(q0)
    x_T = np.array(controller.hand_task(q_T)).ravel()
    q, out = np.asarray(q_T, float), []
    for k in range(1, steps + 1):
        x = x_T.copy()
        x[2] += lift_m * k / steps
        q = np.array(step(q, x, held, np.zeros(0))).ravel()
        out.append(q)
    return np.array(out).T


def _link_body(world: SimWorld, frame: str) -> int:
    """The MuJoCo body of a Pinocchio frame: the frame's own link, or the nearest parent
    frame that is one."""
    by_name = {n: b for b, n in world.robot_bodies.items()}
    model = world.robot.full_model
    f = model.getFrameId(frame)
    while f < len(model.frames):
        name = model.frames[f].name
        if name in by_name:
            return by_name[name]
        if f == 0:
            break
        f = model.frames[f].parentFrame
    raise ProblemError(f"frame {frame} of {world.robot.name} is on no link MuJoCo knows")


def _descendants(m: mujoco.MjModel, body: int) -> set[int]:
    out = {body}
    for b in range(body + 1, m.nbody):
        if m.body_parentid[b] in out:
            out.add(b)
    return out


class Execution:
    """One simulated execution of an exported motion."""

    def __init__(self, meta: dict, robot: Robot, Q: np.ndarray, dt: float,
                 settings: SimSettings = SimSettings()) -> None:
        self.meta, self.robot, self.Q, self.dt, self.settings = meta, robot, Q, dt, settings
        self.scene = scene_from_meta(meta)
        target = self.scene.target
        self.hand: HandModel | None = None
        if target is not None:
            try:
                self.hand = load_hand(meta["robot"], robot.active_hand)
            except ProblemError:
                self.hand = None  # no evaluated hand: the reach alone
        self.grasps = self.hand is not None
        task_dim = len(meta.get("attractor_rows") or [0] * 6)
        self.n_lift = max(1, round(settings.lift_s / dt)) if self.grasps else 0
        self.Q_lift = (lift_plan(robot, Q[:, -1], Q[:, 0], task_dim, settings.lift_m, self.n_lift)
                       if self.grasps else np.zeros((robot.nq, 0)))
        q0 = Q[:, 0]
        fingers = {n: robot.spec.preshape.get(n, 0.0) for n in robot.locked_joint_names}
        self.open_fingers = fingers
        self.world = build_world(robot, self.scene.objects, target.name if self.grasps else None,
                                 self._joint_dict(q0), self._base(q0))
        m = self.world.model
        self.data = new_data(self.world)
        self.feet = [_link_body(self.world, f) for f in robot.feet_frames]
        self.palm = _link_body(self.world, robot.palm_frame)
        self.hand_bodies = _descendants(m, self.palm)
        self.joint_idx = self.world.actuated(robot.joint_names)
        self.finger_idx = self.world.actuated(robot.locked_joint_names)
        set_robot_state(self.world, self.data, self._base(q0), self._joint_dict(q0))
        self.kp, self.kd = joint_gains(self.world, self.data)
        m.actuator_gainprm[:, 0] = self.kp
        m.actuator_biasprm[:, 1] = -self.kp
        m.actuator_biasprm[:, 2] = -self.kd
        self.trace = Trace()
        self.contacts: dict[tuple[str, str], Contact] = {}
        self.self_contacts: dict[tuple[str, str], Contact] = {}
        self.closest_at_close: tuple[float, str] | None = None
        self.wall_s = 0.0

    # -- conversions -------------------------------------------------------------
    def _joint_dict(self, q: np.ndarray, fingers: dict[str, float] | None = None) -> dict[str, float]:
        out = dict(zip(self.robot.joint_names, q[6:]))
        out.update(self.open_fingers if fingers is None else fingers)
        return out

    @staticmethod
    def _base(q: np.ndarray) -> np.ndarray:
        R = pin.rpy.rpyToMatrix(*q[3:6])
        x, y, z, w = pin.Quaternion(R).coeffs()
        return np.array([*q[:3], w, x, y, z])

    def measured_q(self) -> np.ndarray:
        """The robot's state as the project's q: the root's pose as x y z roll pitch yaw."""
        d, w = self.data, self.world
        adr = w.model.jnt_qposadr[w.model.body_jntadr[w.root_body]]
        p, (qw, qx, qy, qz) = d.qpos[adr:adr + 3], d.qpos[adr + 3:adr + 7]
        rpy = pin.rpy.matrixToRpy(pin.Quaternion(qw, qx, qy, qz).toRotationMatrix())
        return np.concatenate([p, rpy, d.qpos[w.qpos_adr[self.joint_idx]]])

    def hand_position(self) -> np.ndarray:
        d = self.data
        return d.xpos[self.palm] + d.xmat[self.palm].reshape(3, 3) @ self.robot.grasp_center

    # -- the reference -------------------------------------------------------------
    def schedule(self) -> list[tuple[str, float]]:
        s = self.settings
        phases = [("settle", s.settle_s), ("follow", (self.Q.shape[1] - 1) * self.dt)]
        if self.grasps:
            phases += [("close", s.close_s), ("lift", self.n_lift * self.dt)]
        return phases + [("hold", s.hold_s)]

    def reference(self, phase: str, tau: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """(q_ref, q̇_ref) of the robot's joints and whether the grasping hand is closed,
        ``tau`` seconds into ``phase``: the rows linearly interpolated, q̇ their difference."""
        rows = {"settle": self.Q[:, :1], "follow": self.Q, "close": self.Q[:, -1:],
                "lift": np.column_stack([self.Q[:, -1], self.Q_lift]) if self.grasps else self.Q[:, -1:],
                "hold": self.Q_lift[:, -1:] if self.grasps else self.Q[:, -1:]}[phase]
        closed = phase in ("close", "lift", "hold") and self.grasps
        zero = np.zeros(rows.shape[0] - 6)
        if rows.shape[1] == 1:
            return rows[6:, 0], zero, closed
        k = min(int(tau / self.dt), rows.shape[1] - 2)
        a = min(max(tau / self.dt - k, 0.0), 1.0)
        q = (1 - a) * rows[:, k] + a * rows[:, k + 1]
        qd = (rows[:, k + 1] - rows[:, k]) / self.dt
        return q[6:], qd[6:], closed

    def plan_at(self, phase: str, tau: float) -> np.ndarray | None:
        """The plan's full q at this time (None in the phases the plan does not cover)."""
        rows = {"follow": self.Q, "lift": np.column_stack([self.Q[:, -1], self.Q_lift]) if self.grasps else None}
        if phase not in rows or rows[phase] is None:
            return None
        k = min(int(round(tau / self.dt)), rows[phase].shape[1] - 1)
        return rows[phase][:, k]

    # -- the loop -----------------------------------------------------------------
    def _set_controls(self, q_ref: np.ndarray, qd_ref: np.ndarray, closed: bool) -> None:
        m, d, w = self.world.model, self.data, self.world
        target = np.zeros(len(w.joint_names))
        vel = np.zeros(len(w.joint_names))
        target[self.joint_idx] = q_ref
        vel[self.joint_idx] = qd_ref
        fingers = dict(self.open_fingers)
        if closed:
            fingers.update(self.hand.closed)
        target[self.finger_idx] = [fingers[n] for n in self.robot.locked_joint_names]
        # Gravity feed-forward, the feet's wrenches f carrying the base's rows. Not M q̈_ref:
        # the plan's second differences are spiky, and feeding them forward doubled the
        # largest joint error (docs/design.md §14).
        need = d.qfrc_bias
        J = foot_jacobian(m, d, self.feet)
        f = np.linalg.lstsq(J[:, :6].T, need[:6], rcond=None)[0]
        tau_ff = (need - J.T @ f)[w.dof_adr]
        d.ctrl[:] = target + (self.kd * vel + tau_ff) / self.kp

    def _log_contacts(self, t: float, phase: str) -> set[str]:
        m, d, w = self.world.model, self.data, self.world
        touching = set()
        for c in d.contact[:d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if b1 not in w.robot_bodies and b2 not in w.robot_bodies:
                continue
            if b1 not in w.robot_bodies:
                b1, b2, g2 = b2, b1, c.geom1
            else:
                g2 = c.geom2
            link = w.robot_bodies[b1]
            if b2 in w.robot_bodies:
                key, book = (link, w.robot_bodies[b2]), self.self_contacts
            else:
                other = "floor" if g2 == w.floor_geom else w.object_bodies[b2]
                if other == "floor" and b1 in self.feet:
                    continue
                if b2 == w.target_body and b1 in self.hand_bodies:
                    touching.add(link)
                    continue
                key, book = (link, other), self.contacts
            seen = book.get(key)
            if seen is None:
                book[key] = Contact(key[0], key[1], t, phase, max(0.0, -c.dist))
            else:
                seen.depth_m = max(seen.depth_m, -c.dist)
        return touching

    def _closest_to_target(self) -> tuple[float, str]:
        """The grasping hand's smallest distance to the object and the link that has it."""
        m, d = self.world.model, self.data
        best = (np.inf, "")
        target_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == self.world.target_body]
        for g in range(m.ngeom):
            if m.geom_bodyid[g] in self.hand_bodies:
                for h in target_geoms:
                    dist = mujoco.mj_geomDistance(m, d, g, h, 0.5, None)
                    if dist < best[0]:
                        best = (float(dist), self.world.robot_bodies[m.geom_bodyid[g]])
        return best

    def _log_row(self, t: float, phase: str, tau: float, touching: set[str]) -> None:
        d, tr = self.data, self.trace
        tr.t.append(t)
        tr.phase.append(phase)
        tr.q.append(self.measured_q())
        tr.fingers.append(dict(zip(self.robot.locked_joint_names,
                                   d.qpos[self.world.qpos_adr[self.finger_idx]])))
        plan = self.plan_at(phase, tau)
        tr.q_ref.append(plan)
        tr.hand.append(self.hand_position())
        tr.tilt_deg.append(float(np.degrees(np.arccos(np.clip(d.xmat[self.world.root_body][8], -1, 1)))))
        tr.feet.append(np.array([d.xpos[b].copy() for b in self.feet]))
        b = self.world.target_body
        if b is not None:
            R = d.xmat[b].reshape(3, 3)
            tr.object_pose.append((d.xpos[b].copy(), float(np.arctan2(R[1, 0], R[0, 0]))))
        tr.hand_touches.append(touching)

    def run(self, progress=None) -> None:
        m, d = self.world.model, self.data
        mujoco.mj_forward(m, d)
        start = time.perf_counter()
        t, every = -self.settings.settle_s, max(1, round(self.dt / m.opt.timestep))
        schedule = self.schedule()
        total = sum(s for _, s in schedule)
        for phase, span in schedule:
            n = int(round(span / m.opt.timestep))
            if phase == "close":
                self.closest_at_close = self._closest_to_target()
            for k in range(n + (phase == "hold")):
                tau = k * m.opt.timestep
                self._set_controls(*self.reference(phase, tau))
                mujoco.mj_step(m, d)
                touching = self._log_contacts(t, phase)
                if k % every == 0 and phase != "settle":
                    self._log_row(t, phase, tau, touching)
                t += m.opt.timestep
                if self.settings.realtime:
                    lag = t - (time.perf_counter() - start)
                    if lag > 0:
                        time.sleep(lag)
                if not np.isfinite(d.qpos).all():
                    raise ProblemError(f"the simulation diverged at t = {t:.3f} s ({phase})")
            if progress is not None:
                progress(phase, t, total)
        self.wall_s = time.perf_counter() - start
