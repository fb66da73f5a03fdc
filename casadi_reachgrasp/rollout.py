"""Attractor dynamics and the unrolled motion as one CasADi graph (DESIGN §4).

    r_t = Σ_k w_k(t) x*_k
    x_t = x_{t−1} + a (r_t − x_{t−1}) + b (x_{t−1} − x_{t−2}),   x_0 = x_{−1} = φ(q_0)
    q_t = controller_step(q_{t−1}, x_t)

The weights w_k(t) interpolate linearly between neighbouring attractors over
the first ``1 − hold_fraction`` of the motion; the last attractor is then held
so the hand settles. b = (1 − √a)² is critical damping. The step function is
unrolled with ``Function.mapaccum``: the graph holds one copy of the step, and
its reverse-mode derivative is the paper's gradient network, exact and O(T).

:meth:`Rollout.cost_gradient` writes that network out as one forward and one
backward mapaccum: the backward sweep runs CasADi's reverse-mode derivative of
the step (``step.reverse(1)``) on the stored states,

    λ_t = (∂step/∂state_t)ᵀ (λ_{t+1} + ∂C/∂state_{t+1}),   ∂C/∂r_t = (∂step/∂r_t)ᵀ (...)

which costs about 3.8 forward rollouts, where differentiating the nested
mapaccum tower as a whole costs about 6.6 (``benchmarks/rollout.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .controller import WholeBodyController
from .exceptions import ShapeError


@dataclass(frozen=True)
class AttractorConfig:
    """Discretisation of the motion."""

    steps: int = 100  # T, controller steps
    attractors: int = 12  # K, attractor points in the hand task
    stiffness: float = 0.1  # a, per-step attractor gain [-]; settles in ≈ 4/√a steps
    hold_fraction: float = 0.2  # share of T during which the last attractor is held

    @property
    def damping(self) -> float:
        """b = (1 − √a)², critical damping."""
        return (1.0 - np.sqrt(self.stiffness)) ** 2

    def weights(self) -> np.ndarray:
        """W (T × K): r_t = Σ_k W[t−1, k] x*_k for t = 1..T."""
        T, K = self.steps, self.attractors
        if T < 2 or K < 1:
            raise ValueError(f"need steps ≥ 2 and attractors ≥ 1; got steps={T}, attractors={K}")
        move_steps = max(1, round((1.0 - self.hold_fraction) * T))
        s = np.clip(np.arange(1, T + 1) / move_steps, 0.0, 1.0) * (K - 1)
        W = np.zeros((T, K))
        lo = np.minimum(np.floor(s).astype(int), K - 1)
        hi = np.minimum(lo + 1, K - 1)
        frac = s - lo
        W[np.arange(T), lo] += 1.0 - frac
        W[np.arange(T), hi] += frac
        return W


class Rollout:
    """The whole motion q_0..T, x_0..T as a function of the attractors.

    ``function`` is ``rollout: (q0, attractors 5×K) -> (Q nq×(T+1), X 5×(T+1), S)``
    where S (n_stage × (T+1)) holds the stage terms of ``stage`` evaluated at
    every q_t. ``stage`` is an SX Function ``q -> vector``; by default the
    joint-limit cost H alone.
    """

    def __init__(
        self,
        controller: WholeBodyController,
        config: AttractorConfig | None = None,
        stage: ca.Function | None = None,
    ) -> None:
        self.controller = controller
        self.config = config = config or AttractorConfig()
        self.weights = config.weights()
        self.stage = stage if stage is not None else ca.Function(
            "stage_terms", [controller.tree.q], [controller.joint_limit_cost(controller.tree.q)],
            ["q"], ["terms"])
        self.step = self._step_function()
        T, K, n = config.steps, config.attractors, controller.tree.robot.nq
        dim = controller.TASK_DIM
        self.steps = self.step.mapaccum("rollout_steps", T, [0, 1, 2], [0, 1, 2])

        q0 = ca.MX.sym("q0", n)
        attractors = ca.MX.sym("attractors", dim, K)
        x0 = controller.hand_task(q0)
        held = controller.held_targets(q0)
        r = attractors @ ca.DM(self.weights.T)  # dim × T
        Q, X, _, S = self.steps(q0, x0, x0, r, ca.repmat(held, 1, T))
        S_T = self.stage(Q[:, -1])
        self.function = ca.Function(
            "rollout", [q0, attractors],
            [ca.horzcat(q0, Q), ca.horzcat(x0, X), ca.horzcat(S, S_T)],
            ["q0", "attractors"], ["Q", "X", "S"])

    def cost_gradient(self, q0: np.ndarray, cost: ca.Function, name: str = "cost_grad") -> ca.Function:
        """``name: (attractors, *params) -> (C, dC/dx*, *extras)`` by an explicit adjoint sweep:
        the forward rollout, then :meth:`adjoint` on its trajectory.

        ``cost`` maps the rollout's ``(Q, X, S, *params)`` to ``(C, *extras)``;
        C must be scalar. Parameters (e.g. the task-map target) are inputs the
        gradient treats as constants. The initial posture ``q0`` is a constant.
        """
        A = ca.MX.sym("attractors", self.controller.TASK_DIM, self.config.attractors)
        params = [ca.MX.sym(cost.name_in(i), cost.sparsity_in(i)) for i in range(3, cost.n_in())]
        adjoint = self.adjoint(q0, cost)
        outputs = adjoint.call([A, *self.function(ca.DM(q0), A), *params])
        return ca.Function(name, [A, *params], outputs, ["attractors"] + [p.name() for p in params],
                           [adjoint.name_out(i) for i in range(adjoint.n_out())])

    def adjoint(self, q0: np.ndarray, cost: ca.Function, name: str = "rollout_adjoint") -> ca.Function:
        """``name: (attractors, Q, X, S, *params) -> (C, dC/dx*, *extras)``: the cost of a
        rolled-out trajectory (Q, X, S from :attr:`function` at ``q0``) and its gradient
        by the backward sweep. Split from the forward pass so that a caller can look
        at the trajectory (e.g. the task-map lookup at q_T) in between."""
        c = self.controller
        T, K, n = self.config.steps, self.config.attractors, c.tree.robot.nq
        dim, n_stage = c.TASK_DIM, self.stage.numel_out()
        A = ca.MX.sym("attractors", dim, K)
        Q, X = ca.MX.sym("Q", n, T + 1), ca.MX.sym("X", dim, T + 1)
        S = ca.MX.sym("S", n_stage, T + 1)
        params = [ca.MX.sym(cost.name_in(i), cost.sparsity_in(i)) for i in range(3, cost.n_in())]
        q0 = ca.DM(q0)
        x0, held = c.hand_task(q0), c.held_targets(q0)
        R = A @ ca.DM(self.weights.T)
        H = ca.repmat(held, 1, T)
        Sn = S[:, :-1]
        outputs = cost.call([Q, X, S, *params])

        # Seeds ∂C/∂(Q, X, S_steps); the terminal stage term is folded into ∂C/∂q_T.
        Q_s, X_s = ca.MX.sym("Q", n, T + 1), ca.MX.sym("X", dim, T + 1)
        S_s = ca.MX.sym("S", n_stage, T)
        P_s = [ca.MX.sym(p.name(), p.sparsity()) for p in params]
        C_s = cost.call([Q_s, X_s, ca.horzcat(S_s, self.stage(Q_s[:, -1])), *P_s])[0]
        seeds = ca.Function("cost_seeds", [Q_s, X_s, S_s, *P_s],
                            [ca.gradient(C_s, Q_s), ca.gradient(C_s, X_s), ca.gradient(C_s, S_s)])
        gQ, gX, gS = seeds(Q, X, Sn, *params)

        back = self._adjoint_step().mapaccum("adjoint_sweep", T, [0, 1, 2], [0, 1, 2])
        rev = list(range(T - 1, -1, -1))
        states = (Q[:, :-1], X[:, :-1], ca.horzcat(x0, X[:, :-2]))  # (q_t, x_t, x_{t-1}), x_{-1} = x_0
        *_, adj_R = back(ca.DM.zeros(n), ca.DM.zeros(dim), ca.DM.zeros(dim),
                         *(s[:, rev] for s in states), R[:, rev], H,
                         gQ[:, 1:][:, rev], gX[:, 1:][:, rev], gS[:, rev])
        grad = adj_R[:, rev] @ ca.DM(self.weights)  # R = x* Wᵀ  =>  ∂C/∂x* = ∂C/∂R · W
        names = (["attractors", "Q", "X", "S"] + [p.name() for p in params],
                 ["C", "dC_dx"] + [cost.name_out(i) for i in range(1, len(outputs))])
        return ca.Function(name, [A, Q, X, S, *params], [outputs[0], grad, *outputs[1:]], *names)

    def _adjoint_step(self) -> ca.Function:
        """``(λq, λx, λx_prev, q, x, x_prev, r, held, gq, gx, gs) -> (λq', λx', λx_prev', ∂C/∂r)``."""
        step = self.step
        q, x, x_prev, r, held = step.sx_in()
        n, dim, n_stage = q.numel(), x.numel(), self.stage.numel_out()
        lam_q, lam_x, lam_xp = ca.SX.sym("lam_q", n), ca.SX.sym("lam_x", dim), ca.SX.sym("lam_xp", dim)
        g_q, g_x, g_s = ca.SX.sym("g_q", n), ca.SX.sym("g_x", dim), ca.SX.sym("g_s", n_stage)
        no_outputs = [ca.SX(ca.Sparsity(o.size1(), o.size2())) for o in step.sx_out()]
        adj = step.reverse(1)(q, x, x_prev, r, held, *no_outputs,
                              lam_q + g_q, lam_x + g_x, lam_xp, g_s)
        return ca.Function("attractor_step_adjoint",
                           [lam_q, lam_x, lam_xp, q, x, x_prev, r, held, g_q, g_x, g_s],
                           [adj[0], adj[1], adj[2], adj[3]], {"cse": True})

    def _step_function(self) -> ca.Function:
        """``attractor_step: (q_t, x_t, x_{t−1}, r_{t+1}, held) -> (q_{t+1}, x_{t+1}, x_t, s(q_t))``."""
        c = self.controller
        a, b = self.config.stiffness, self.config.damping
        q = c.tree.q
        dim = c.TASK_DIM
        x, x_prev, r = (ca.SX.sym(n, dim) for n in ("x", "x_prev", "r"))
        held = ca.SX.sym("held", c.held_dim)
        x_next = x + a * (r - x) + b * (x - x_prev)
        q_next = c.step_function()(q, x_next, held)
        return ca.Function(
            "attractor_step", [q, x, x_prev, r, held],
            [q_next, x_next, x, self.stage(q)],
            ["q", "x", "x_prev", "r", "held"], ["q_next", "x_next", "x_now", "stage"],
            {"cse": True})

    def check_attractors(self, attractors: np.ndarray) -> np.ndarray:
        """Return the attractors as a (task dim, K) array, or raise a clear ShapeError."""
        shape = (self.controller.TASK_DIM, self.config.attractors)
        arr = np.asarray(attractors, dtype=float)
        if arr.shape != shape:
            raise ShapeError(
                f"attractors must have shape {shape} (task dimension × K: "
                f"{self.controller.task_names()} per attractor); got {arr.shape}")
        return arr

    def initial_attractors(self, q0: np.ndarray, x_goal: Sequence[float]) -> np.ndarray:
        """K attractors on the straight line from the initial hand task to ``x_goal``."""
        x0 = np.array(self.controller.hand_task(q0)).ravel()
        x_goal = np.asarray(x_goal, float).ravel()
        if x_goal.shape != x0.shape:
            raise ShapeError(f"x_goal must have {x0.size} entries {self.controller.task_names()}; "
                             f"got {x_goal.size}")
        d = x_goal - x0
        for i in self.controller.angle_rows:
            d[i] = np.arctan2(np.sin(d[i]), np.cos(d[i]))
        s = np.linspace(1.0 / self.config.attractors, 1.0, self.config.attractors)
        return x0[:, None] + d[:, None] * s[None, :]

    def __call__(self, q0: np.ndarray, attractors: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Numeric rollout: (Q, X, S) as numpy arrays."""
        Q, X, S = self.function(q0, self.check_attractors(attractors))
        return np.array(Q), np.array(X), np.array(S)
