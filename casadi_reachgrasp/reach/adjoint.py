"""The rollout's adjoint: the paper's gradient network written out as one backward mapaccum
(docs/design.md §4).

    λ_t = (∂step/∂state_t)ᵀ (λ_{t+1} + ∂C/∂state_{t+1}),   ∂C/∂r_t = (∂step/∂r_t)ᵀ (...)

The sweep runs the reverse-mode derivative of the step on the stored states and
tape; it costs about 3.8 forward rollouts (``benchmarks/rollout.py``).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .mapaccum import nested_mapaccum


def first_param(cost: ca.Function) -> int:
    """The index of a cost's first parameter: after ``(Q, X, S)``, or after ``(Q, X, S,
    env)`` when its fourth input is the scene (named "env")."""
    return 4 if cost.n_in() > 3 and cost.name_in(3) == "env" else 3


def cost_and_seeds(cost: ca.Function, env_dim: int) -> ca.Function:
    """``cost_and_seeds: (Q, X, S, env, *params) -> (*cost's outputs, ∂C/∂Q, ∂C/∂X, ∂C/∂S)``
    of a trajectory cost (see :meth:`Rollout.cost_gradient`): what the backward sweep
    starts from. Its own function, so that it can be compiled: a swept-path term's
    reverse pass on the virtual machine was 30 ms of a 41 ms gradient."""
    first = first_param(cost)
    Q, X, S = (ca.MX.sym(cost.name_in(i), cost.sparsity_in(i)) for i in range(3))
    env = ca.MX.sym("env", env_dim)
    params = [ca.MX.sym(cost.name_in(i), cost.sparsity_in(i)) for i in range(first, cost.n_in())]
    outputs = cost.call([Q, X, S, *([env] if first == 4 else []), *params], True, False)
    names_out = [cost.name_out(i) for i in range(cost.n_out())] + ["dC_dQ", "dC_dX", "dC_dS"]
    return ca.Function("cost_and_seeds", [Q, X, S, env, *params],
                       [*outputs, ca.gradient(outputs[0], Q), ca.gradient(outputs[0], X),
                        ca.gradient(outputs[0], S)],
                       ["Q", "X", "S", "env"] + [p.name() for p in params], names_out)


class RolloutAdjoint:
    """The backward sweep of a :class:`~.rollout.Rollout`: its cost's exact gradient.

    A mixin of the rollout: it uses the rollout's controller, config, forward function,
    stage terms, tape and ``adjoint_step``."""

    def cost_gradient(self, q0: np.ndarray, cost: ca.Function, name: str = "cost_grad",
                      env: np.ndarray | None = None) -> ca.Function:
        """``name: (attractors, *params) -> (C, dC/dx*, *extras)`` by an explicit adjoint sweep:
        the forward rollout, then :meth:`adjoint` on its trajectory, at start posture
        ``q0`` and scene ``env`` (constants here).

        ``cost`` maps the rollout's ``(Q, X, S, *params)``, or ``(Q, X, S, env, *params)``
        when its fourth input is named "env", to ``(C, *extras)``;
        C must be scalar. Parameters (e.g. the task-map target) are inputs the
        gradient treats as constants.
        """
        env = ca.DM(np.zeros(self.env_dim) if env is None else env)
        A = ca.MX.sym("attractors", self.controller.TASK_DIM, self.config.attractors)
        params = [ca.MX.sym(cost.name_in(i), cost.sparsity_in(i))
                  for i in range(first_param(cost), cost.n_in())]
        adjoint = self.adjoint(cost)
        outputs = adjoint.call([A, *self.function(ca.DM(q0), A, env), ca.DM(q0), env, *params])
        return ca.Function(name, [A, *params], outputs, ["attractors"] + [p.name() for p in params],
                           [adjoint.name_out(i) for i in range(adjoint.n_out())])

    def adjoint(self, cost: ca.Function, name: str = "rollout_adjoint",
                from_state: ca.Function | None = None) -> ca.Function:
        """``name: (attractors, Q, X, S, tape, q0, env, *params) -> (C, dC/dx*, *extras,
        dC/dq0)``: the cost of a rolled-out trajectory (Q, X, S, tape from :attr:`function`
        at ``q0``, ``env``) and its gradient by the backward sweep. Split from the forward pass so
        that a caller can look at the trajectory (e.g. the task-map lookup at q_T) in
        between. dC/dq0 counts every path from the start posture: the first state, the
        hand task's start x_0 = x_{−1} = φ(q0) and the held targets (the stance's gradient)."""
        c = self.controller
        n, dim = c.tree.robot.nq, c.TASK_DIM
        from_state = from_state or self.adjoint_from(cost)  # :meth:`adjoint_from` of ``cost``
        A, Q, X, S, Z = (ca.MX.sym(from_state.name_in(i), from_state.sparsity_in(i)) for i in range(5))
        q0, env = ca.MX.sym("q0", n), ca.MX.sym("env", self.env_dim)
        params = [ca.MX.sym(cost.name_in(i), cost.sparsity_in(i))
                  for i in range(first_param(cost), cost.n_in())]
        x0 = c.hand_task(q0)
        *outputs, g_q, g_x, g_xp, g_held = from_state.call(
            [A, Q, X, S, Z, q0, x0, x0, c.held_targets(q0), ca.MX(ca.DM(self.weights.T)), env, *params],
            True, False)
        q, v_x, v_held = c.tree.q, ca.SX.sym("v_x", dim), ca.SX.sym("v_held", c.held_dim)
        pullback = ca.Function("start_pullback", [q, v_x, v_held], [ca.gradient(
            ca.dot(c.hand_task(q), v_x) + ca.dot(c.held_targets(q), v_held), q)])
        g_q0 = g_q + pullback(q0, g_x + g_xp, g_held)
        names = (["attractors", "Q", "X", "S", "tape", "q0", "env"] + [p.name() for p in params],
                 [from_state.name_out(i) for i in range(len(outputs))] + ["dC_dq0"])
        return ca.Function(name, [A, Q, X, S, Z, q0, env, *params], [*outputs, g_q0], *names)

    def adjoint_from(self, cost: ca.Function, name: str = "rollout_adjoint_from",
                     seeds: ca.Function | None = None) -> ca.Function:
        """The backward sweep of :attr:`function_from`: ``name: (attractors, Q, X, S, tape,
        q_start, x_start, x_prev_start, held, schedule, env, *params) -> (C, dC/dx*,
        *extras, dC/dq_start, dC/dx_start, dC/dx_prev_start, dC/dheld)``. ``seeds``:
        :func:`cost_and_seeds` of ``cost``, perhaps compiled (else built here)."""
        c = self.controller
        T, K, n = self.config.steps, self.config.attractors, c.tree.robot.nq
        dim, n_stage = c.TASK_DIM, self.stage.numel_out()
        A = ca.MX.sym("attractors", dim, K)
        Q, X = ca.MX.sym("Q", n, T + 1), ca.MX.sym("X", dim, T + 1)
        S = ca.MX.sym("S", n_stage, T + 1)
        Z = ca.MX.sym("tape", self.tape_dim, T)
        q_s, x_s, xp_s = ca.MX.sym("q_start", n), ca.MX.sym("x_start", dim), ca.MX.sym("x_prev_start", dim)
        held, schedule = ca.MX.sym("held", c.held_dim), ca.MX.sym("schedule", K, T)
        env = ca.MX.sym("env", self.env_dim)
        params = [ca.MX.sym(cost.name_in(i), cost.sparsity_in(i))
                  for i in range(first_param(cost), cost.n_in())]
        R = A @ schedule
        H, E = ca.repmat(held, 1, T), ca.repmat(env, 1, T)
        # Seeds ∂C/∂(Q, X, S); the terminal stage term is folded into ∂C/∂q_T.
        *outputs, gQ, gX, gS_all = (seeds or cost_and_seeds(cost, self.env_dim)).call(
            [Q, X, S, env, *params], True, False)
        gQ = ca.horzcat(gQ[:, :-1], gQ[:, -1] + self.stage_pullback(Q[:, -1], env, gS_all[:, -1]))
        gS = gS_all[:, :-1]

        # From step T−1 back to 0, reading every input at its own step's column.
        back = nested_mapaccum(self.adjoint_step, "adjoint_sweep", T, 3, reverse=True)
        states = (Q[:, :-1], X[:, :-1], ca.horzcat(xp_s, X[:, :-2]))  # (q_t, x_t, x_{t-1})
        lam_q, lam_x, lam_xp, adj_R, adj_held = back.call(
            [ca.DM.zeros(n), ca.DM.zeros(dim), ca.DM.zeros(dim), *states,
             R, H, E, Z, gQ[:, 1:], gX[:, 1:], gS], True, False)
        grad = adj_R @ schedule.T  # R = x* Wᵀ  =>  ∂C/∂x* = ∂C/∂R · W
        # The sweep's last λ (step 0's) is the adjoint of the start state; Q and X also hold it directly.
        start = [lam_q[:, 0] + gQ[:, 0], lam_x[:, 0] + gX[:, 0], lam_xp[:, 0], ca.sum2(adj_held)]
        names = (["attractors", "Q", "X", "S", "tape", "q_start", "x_start", "x_prev_start",
                  "held", "schedule", "env"] + [p.name() for p in params],
                 ["C", "dC_dx"] + [cost.name_out(i) for i in range(1, len(outputs))]
                 + ["dC_dq_start", "dC_dx_start", "dC_dx_prev_start", "dC_dheld"])
        return ca.Function(name, [A, Q, X, S, Z, q_s, x_s, xp_s, held, schedule, env, *params],
                           [outputs[0], grad, *outputs[1:], *start], *names)
