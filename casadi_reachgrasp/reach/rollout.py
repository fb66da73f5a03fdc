"""Attractor dynamics and the unrolled motion as one CasADi graph (docs/design.md §4).

    r_t = Σ_k w_k(t) x*_k
    x_t = x_{t−1} + a (r_t − x_{t−1}) + b (x_{t−1} − x_{t−2}),   x_0 = x_{−1} = φ(q_0)
    q_t = controller_step(q_{t−1}, x_t)

The weights w_k(t) interpolate linearly between neighbouring attractors over
the first ``1 − hold_fraction`` of the motion; the last attractor is then held
so the hand settles. b = (1 − √a)² is critical damping. The step function is
unrolled with ``Function.mapaccum``: the graph holds one copy of the step, and
its reverse-mode derivative is the paper's gradient network, exact and O(T).

:meth:`Rollout.cost_gradient` writes that network out as one forward and one
backward mapaccum: the backward sweep runs the reverse-mode derivative of the
step on the stored states,

    λ_t = (∂step/∂state_t)ᵀ (λ_{t+1} + ∂C/∂state_{t+1}),   ∂C/∂r_t = (∂step/∂r_t)ᵀ (...)

which costs about 3.8 forward rollouts, where differentiating the nested
mapaccum tower as a whole costs about 6.6 (``benchmarks/rollout.py``).

Compiled, the step is a composition of small functions, and the forward sweep
also stores the "tape": every output of every function the step calls (the
task Jacobians, the Cholesky factor, the joints left free, the avoidance
gradient, ...). The backward sweep then runs the pieces' reverse derivatives
on the tape instead of running the step's forward pass again. Uncompiled, the
step is one flat SX function, its tape is empty and its reverse reruns it.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..exceptions import ShapeError
from .adjoint import RolloutAdjoint
from .controller import WholeBodyController
from .mapaccum import nested_mapaccum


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


def _held(x: ca.MX) -> ca.MX:
    """``x`` through an identity that carries no derivative (CasADi's ``is_diff_in``):
    a constant to a reverse sweep, the same numbers to the forward one."""
    arg = ca.MX.sym("x", x.sparsity())
    return ca.Function("held_constant", [arg], [arg], {"is_diff_in": [False]}).call([x])[0]


def _nodes(*exprs: ca.MX) -> list[ca.MX]:
    """The nodes of the graph of ``exprs``, in a fixed order."""
    seen, nodes, stack = set(), [], list(exprs)
    while stack:
        e = stack.pop()
        if hash(e) in seen:  # hash(MX) is the node's identity
            continue
        seen.add(hash(e))
        nodes.append(e)
        stack.extend(e.dep(i) for i in range(e.n_dep()))
    return nodes


def _calls(*exprs: ca.MX) -> list[ca.MX]:
    """The function-call nodes in the graph of ``exprs``, in a fixed order."""
    return [e for e in _nodes(*exprs) if e.is_call()]


def tape_nodes(exprs: Sequence[ca.MX], needed_by: Sequence[ca.MX] | None = None) -> list[ca.MX]:
    """Every output of every function call in the graph of ``exprs``, in a fixed order:
    the values a reverse sweep needs from the forward pass besides its inputs. With
    ``needed_by`` (the reverse sweep's expressions), only the outputs those read."""
    tape = [call.get_output(k) for call in _calls(*exprs) for k in range(call.n_out())]
    if needed_by is not None:
        read = {hash(e) for e in _nodes(*needed_by)}
        tape = [t for t in tape if hash(t) in read]
    return tape


def stage_pullback(stage: ca.Function) -> ca.Function:
    """``stage_pullback: (q, env, seed) -> ∂(seed · s(q, env))/∂q`` of a stage function s."""
    q, env = ca.MX.sym("q", stage.size1_in(0)), ca.MX.sym("env", stage.size1_in(1))
    seed = ca.MX.sym("seed", stage.size1_out(0))
    return ca.Function("stage_pullback", [q, env, seed], [ca.gradient(ca.dot(stage(q, env), seed), q)],
                       ["q", "env", "seed"], ["dq"])


class Rollout(RolloutAdjoint):
    """The whole motion q_0..T, x_0..T as a function of the attractors.

    ``function`` is ``rollout: (q0, attractors 6×K, env) -> (Q nq×(T+1), X 6×(T+1), S,
    tape)`` where S (n_stage × (T+1)) holds the stage terms of ``stage`` evaluated at
    every q_t, ``tape`` (``tape_dim`` × T) what the backward sweep reads of each step,
    and ``env`` is the scene's SSV vector (empty without a scene); ``untaped`` is the
    same with an empty tape, for rollouts no gradient follows.
    ``stage`` is an SX or MX Function ``(q, env) -> vector``, or a builder of one
    (called only if the step is built); by default the joint-limit cost H alone.
    Nothing of a particular problem (start posture, scene) is a constant of these
    functions, so they can be compiled once per structure. ``compiled_stage``:
    the stage terms and their :func:`stage_pullback`, compiled, for the final
    posture's terms outside the step (else derived from ``stage``).

    ``compile_with`` takes a builder of the step and its adjoint step (the two
    functions the mapaccums repeat) and returns them compiled, perhaps without
    calling it (:func:`codegen.compiled_by_structure`); the rest is a thin MX layer
    around them. ``steps_from_cache`` says whether they were loaded as they were.
    """

    def __init__(
        self,
        controller: WholeBodyController,
        config: AttractorConfig | None = None,
        stage: ca.Function | Callable[[], ca.Function] | None = None,
        *,
        compile_with: Callable[[Callable[[], list[ca.Function]]], tuple[list[ca.Function], bool]]
        | None = None,
        compiled_stage: tuple[ca.Function, ca.Function] | None = None,
    ) -> None:
        self.controller = controller
        self.config = config = config or AttractorConfig()
        self.weights = config.weights()
        self.env_dim = controller.env_dim
        if stage is None:
            q, env = controller.tree.q, ca.SX.sym("env", self.env_dim)
            stage = ca.Function("stage_terms", [q, env], [controller.joint_limit_cost(q)],
                                ["q", "env"], ["terms"])
        self._stage = stage
        # Outside the step the stage terms are needed at q_T, with their pullback.
        if compiled_stage is not None:
            self.stage, self.stage_pullback = compiled_stage
        else:
            self.stage = self.symbolic_stage
            self.stage_pullback = stage_pullback(self.stage)
        self.steps_from_cache = False
        if compile_with is None:
            # On the virtual machine one flat SX step (and its flat adjoint) runs about
            # 2.5× faster than the MX composition of small functions that compiles fast.
            ins, outs = self._step_expressions()
            step = ca.Function("attractor_step", ins, [*outs, ca.MX(0, 1)], *self.STEP_NAMES)
            self.step = step.expand("attractor_step", {"cse": True})
            self.adjoint_step = self._flat_adjoint_step(self.step)
        else:
            (self.step, self.adjoint_step), self.steps_from_cache = compile_with(self._taped_steps)
        T = config.steps
        self.tape_dim = self.step.size1_out(4)  # per step; 0 uncompiled
        self.steps = nested_mapaccum(self.step, "rollout_steps", T, 3)
        self.function_from, self.function = self._rollouts(self.steps, "rollout")
        # Without the tape: a rollout only priced (the straight reaches scored for the
        # initial guess, the verdict's motion) skips writing it and copying it up the
        # sweep's levels, 15 % of a compiled rollout. Uncompiled the tape is empty.
        if self.tape_dim:
            ins = [ca.MX.sym(self.step.name_in(i), self.step.sparsity_in(i)) for i in range(self.step.n_in())]
            untaped = ca.Function("attractor_step_untaped", ins, [*self.step.call(ins)[:4], ca.MX(0, 1)],
                                  *self.STEP_NAMES)
            self.untaped = self._rollouts(nested_mapaccum(untaped, "rollout_steps_untaped", T, 3),
                                          "rollout_untaped")[1]
        else:
            self.untaped = self.function

    def _rollouts(self, steps: ca.Function, name: str) -> tuple[ca.Function, ca.Function]:
        """``name_from`` and ``name`` (see :attr:`function_from`, :attr:`function`) of a
        sweep ``steps`` of the step."""
        controller = self.controller
        T, K, n = self.config.steps, self.config.attractors, controller.tree.robot.nq
        dim = controller.TASK_DIM
        # From any state of the attractor dynamics (q, x, x_prev), with any schedule
        # Wᵀ (K × T: r_t = x* Wᵀ[:, t]) and held targets: a replan mid-motion starts here.
        q_s, x_s, xp_s = ca.MX.sym("q_start", n), ca.MX.sym("x_start", dim), ca.MX.sym("x_prev_start", dim)
        held = ca.MX.sym("held", controller.held_dim)
        schedule = ca.MX.sym("schedule", K, T)
        attractors = ca.MX.sym("attractors", dim, K)
        env = ca.MX.sym("env", self.env_dim)
        Q, X, _, S, Z = steps.call([q_s, x_s, xp_s, attractors @ schedule, ca.repmat(held, 1, T),
                                    ca.repmat(env, 1, T)], True, False)
        S_T = self.stage(Q[:, -1], env)
        function_from = ca.Function(
            f"{name}_from", [q_s, x_s, xp_s, held, attractors, schedule, env],
            [ca.horzcat(q_s, Q), ca.horzcat(x_s, X), ca.horzcat(S, S_T), Z],
            ["q_start", "x_start", "x_prev_start", "held", "attractors", "schedule", "env"],
            ["Q", "X", "S", "tape"])
        # From rest at q0, the feet and centre of mass held where q0 has them.
        q0 = ca.MX.sym("q0", n)
        x0 = controller.hand_task(q0)
        function = ca.Function(
            name, [q0, attractors, env],
            function_from.call([q0, x0, x0, controller.held_targets(q0), attractors,
                                ca.DM(self.weights.T), env], True, False),
            ["q0", "attractors", "env"], ["Q", "X", "S", "tape"])
        return function_from, function

    STEP_NAMES = (["q", "x", "x_prev", "r", "held", "env"],
                  ["q_next", "x_next", "x_now", "stage", "tape"])
    ADJOINT_NAMES = (["lam_q", "lam_x", "lam_xp", "q", "x", "x_prev", "r", "held", "env", "tape",
                      "g_q", "g_x", "g_s"], ["lam_q_prev", "lam_x_prev", "lam_xp_prev", "dC_dr",
                                             "dC_dheld"])

    @property
    def symbolic_stage(self) -> ca.Function:
        """The stage terms as built (an SX or MX function), to inline into a step."""
        if not isinstance(self._stage, ca.Function):
            self._stage = self._stage()
        return self._stage

    def _step_expressions(self) -> tuple[list[ca.MX], list[ca.MX]]:
        """The step's inputs ``(q_t, x_t, x_{t−1}, r_{t+1}, held, env)`` and outputs
        ``(q_{t+1}, x_{t+1}, x_t, s(q_t))`` as MX expressions, the controller inlined.

        When the stage terms price the pairs the controller avoids (the Collision
        term's P(q_t, env) is the avoidance potential), P and ∇P come from one
        function, and the stage reads that P: the pairs are evaluated once a step, and
        the backward sweep differentiates them once. That function is inlined, so that
        its calls (the pairs' near bounds, their gradient) are the step's own and their
        outputs go on the tape: the backward sweep recomputes none of them (22–29 %
        faster with the gradient, measured on the stick and the basket)."""
        c = self.controller
        a, b = self.config.stiffness, self.config.damping
        q = ca.MX.sym("q", c.tree.robot.nq)
        x, x_prev, r = (ca.MX.sym(n, c.TASK_DIM) for n in ("x", "x_prev", "r"))
        held, env = ca.MX.sym("held", c.held_dim), ca.MX.sym("env", self.env_dim)
        x_next = x + a * (r - x) + b * (x - x_prev)
        stage = self.symbolic_stage.call([q, env], True, False)[0]  # inlined: its calls are nodes here
        penalties = [call.get_output(0) for call in _calls(stage) if c.avoids
                     and call.which_function().name() == c.avoidance.name()
                     and hash(call.dep(0)) == hash(q) and hash(call.dep(1)) == hash(env)]
        if penalties:
            P, grad_P = c.avoidance_value_gradient().call([q, env], True, False)
            # The stage prices P + ∇Pᵀ(q − q) with P, ∇P and the second q held constant:
            # P's value and gradient, the gradient read from the tape (the step's own ∇P
            # for the avoidance), so the backward sweep differentiates the pairs once,
            # not again for the stage (8 % of a gradient's instructions).
            P_stage = _held(P) + ca.dot(_held(grad_P), q - _held(q))
            stage = ca.graph_substitute(stage, penalties, [P_stage] * len(penalties))
            q_next = c.step_expression(q, x_next, held, env, avoidance_gradient=grad_P)
        else:
            q_next = c.step_expression(q, x_next, held, env)
        return [q, x, x_prev, r, held, env], [q_next, x_next, x, stage]

    def _seeds(self, Sym) -> tuple[list, list, list]:
        """The adjoint step's symbols (λq, λx, λx_prev), (g_q, g_x, g_s), and the step's
        output seeds they make."""
        c = self.controller
        n, dim = c.tree.robot.nq, c.TASK_DIM
        lam = [Sym.sym("lam_q", n), Sym.sym("lam_x", dim), Sym.sym("lam_xp", dim)]
        g = [Sym.sym("g_q", n), Sym.sym("g_x", dim), Sym.sym("g_s", self.stage.numel_out())]
        return lam, g, [lam[0] + g[0], lam[1] + g[1], lam[2], g[2]]

    def _taped_steps(self) -> list[ca.Function]:
        """The compiled path's step and adjoint step.

        ``attractor_step: (q_t, x_t, x_{t−1}, r_{t+1}, held, env) -> (q_{t+1}, x_{t+1}, x_t,
        s(q_t), tape)``, the tape the nonzeros of every called function's outputs; and
        ``attractor_step_adjoint: (λq, λx, λx_prev, q, x, x_prev, r, held, env, tape, gq, gx,
        gs) -> (λq', λx', λx_prev', ∂C/∂r, ∂C/∂held)``, the step's reverse derivative with
        those outputs read from the tape, so that it calls only the pieces' reverses.
        """
        ins, outs = self._step_expressions()
        lam, g, seeds = self._seeds(ca.MX)
        reverse = ca.reverse(outs, ins, [seeds])[0][:5]
        tape = tape_nodes(outs, needed_by=reverse)
        step = ca.Function("attractor_step", ins, [*outs, ca.vertcat(*(ca.vec(t.nz[:]) for t in tape))],
                           *self.STEP_NAMES, {"cse": True})
        z = ca.MX.sym("tape", step.size1_out(4))
        read, offset = [], 0
        for t in tape:
            read.append(ca.MX(t.sparsity(), z[offset:offset + t.nnz()]))
            offset += t.nnz()
        adj = ca.graph_substitute(reverse, tape, read)
        return [step, ca.Function("attractor_step_adjoint", [*lam, *ins, z, *g], adj,
                                  *self.ADJOINT_NAMES, {"cse": True})]

    def _flat_adjoint_step(self, step: ca.Function) -> ca.Function:
        """The adjoint step of a flat SX ``step`` (its tape empty): its reverse reruns it."""
        ins = step.sx_in()
        lam, g, seeds = self._seeds(ca.SX)
        outputs = [ca.SX(ca.Sparsity(*step.size_out(i))) for i in range(step.n_out())]
        adj = step.reverse(1)(*ins, *outputs, *seeds, ca.SX(0, 1))
        return ca.Function("attractor_step_adjoint", [*lam, *ins, ca.SX.sym("tape", 0), *g],
                           adj[:5], *self.ADJOINT_NAMES, {"cse": True})

    def check_attractors(self, attractors: np.ndarray) -> np.ndarray:
        """Return the attractors as a (task dim, K) array, or raise a clear ShapeError."""
        shape = (self.controller.TASK_DIM, self.config.attractors)
        arr = np.asarray(attractors, dtype=float)
        if arr.shape != shape:
            raise ShapeError(
                f"attractors must have shape {shape} (task dimension × K: "
                f"{self.controller.task_names()} per attractor); got {arr.shape}")
        return arr

    def initial_attractors(self, q0: np.ndarray, x_goal: Sequence[float],
                           x_start: np.ndarray | None = None) -> np.ndarray:
        """K attractors on the straight line from the initial hand task to ``x_goal``
        (``x_start``: that task at q0, when the caller has it: scoring many reaches)."""
        x0 = np.array(self.controller.hand_task(q0)).ravel() if x_start is None else x_start
        x_goal = np.asarray(x_goal, float).ravel()
        if x_goal.shape != x0.shape:
            raise ShapeError(f"x_goal must have {x0.size} entries {self.controller.task_names()}; "
                             f"got {x_goal.size}")
        d = x_goal - x0
        for i in self.controller.angle_rows:
            d[i] = np.arctan2(np.sin(d[i]), np.cos(d[i]))
        s = np.linspace(1.0 / self.config.attractors, 1.0, self.config.attractors)
        return x0[:, None] + d[:, None] * s[None, :]

    def __call__(self, q0: np.ndarray, attractors: np.ndarray,
                 env: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Numeric rollout: (Q, X, S) as numpy arrays."""
        env = np.zeros(self.env_dim) if env is None else env
        Q, X, S, _ = self.function(q0, self.check_attractors(attractors), env)
        return np.array(Q), np.array(X), np.array(S)
