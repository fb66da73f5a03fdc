"""Controller and attractor rollout: behaviour, exact gradients and input errors."""

import itertools

import casadi as ca
import numpy as np
import pytest

from casadi_reachgrasp.exceptions import ShapeError
from casadi_reachgrasp.reach.controller import ControllerConfig, WholeBodyController
from casadi_reachgrasp.reach.rollout import Rollout

FD_STEP = 1e-5  # [m] / [rad]


def reachable_goal(controller, q0):
    x0 = np.array(controller.hand_task(q0)).ravel()
    return x0 + np.array([0.15, 0.05, 0.08, 0.3, 0.2, -0.3][:x0.size])


def held_drift(g1, g1_tree, Q):
    """Max feet position [m], feet rotation [rad] and held-CoM drift [m] over the motion."""
    pos, rot, com = 0.0, 0.0, 0.0
    c0 = np.array(g1_tree.com()(Q[:, 0])).ravel()
    for foot in g1.feet_frames:
        fk = g1_tree.frame_pose(foot)
        p0, R0 = (np.array(v) for v in fk(Q[:, 0]))
        for q in Q.T:
            p, R = (np.array(v) for v in fk(q))
            pos = max(pos, np.linalg.norm(p - p0))
            rot = max(rot, np.arccos(np.clip((np.trace(R0.T @ R) - 1) / 2, -1, 1)))
    for q in Q.T:
        com = max(com, np.linalg.norm((np.array(g1_tree.com()(q)).ravel() - c0)[:2]))
    return pos, rot, com


def test_hand_reaches_a_reachable_target_with_feet_and_balance_held(g1, g1_tree, g1_controller,
                                                                     g1_rollout):
    q0 = g1.q_default
    goal = reachable_goal(g1_controller, q0)
    attractors = np.repeat(goal[:, None], g1_rollout.config.attractors, axis=1)
    Q, X, _ = g1_rollout(q0, attractors)
    x_final = np.array(g1_controller.hand_task(Q[:, -1])).ravel()
    assert np.linalg.norm(x_final[:3] - goal[:3]) < 1e-3
    assert np.abs(x_final[3:] - goal[3:]).max() < 1e-3
    pos, rot, com = held_drift(g1, g1_tree, Q)
    assert pos <= 1e-4, f"feet drift {pos} m"
    assert rot <= 1e-4, f"feet rotation drift {rot} rad"
    assert com <= 1e-4, f"centre-of-mass drift {com} m"


def test_null_space_term_lowers_joint_limit_cost_when_task_is_met(g1, g1_controller, g1_rollout):
    q0 = g1.q_default.copy()
    for name, value in {"right_shoulder_yaw_joint": 1.8, "right_wrist_roll_joint": -1.5,
                        "waist_yaw_joint": 1.5}.items():
        q0[g1.joint_index(name)] = value
    x0 = np.array(g1_controller.hand_task(q0)).ravel()
    attractors = np.repeat(x0[:, None], g1_rollout.config.attractors, axis=1)
    Q, _, S = g1_rollout(q0, attractors)
    H = S[0]
    assert np.all(np.diff(H) < 0), "H must fall at every step"
    assert H[-1] < 0.95 * H[0]
    # ... and the hand stays where it was.
    x_final = np.array(g1_controller.hand_task(Q[:, -1])).ravel()
    assert np.linalg.norm(x_final[:3] - x0[:3]) < 1e-3


def rollout_cost(g1, g1_tree, g1_rollout, goal):
    """C = ‖p_hand(q_T) − p_goal‖² + 0.1 Σ_t H(q_t), as a Function of the attractors."""
    A = ca.MX.sym("attractors", g1_rollout.controller.TASK_DIM, g1_rollout.config.attractors)
    Q, _, S, _ = g1_rollout.function(g1.q_default, A, np.zeros(0))
    p_T = g1_tree.position_task(g1.hand_frame)(Q[:, -1])
    cost = ca.sumsqr(p_T - goal[:3]) + 0.1 * ca.sum2(S[0, :])
    return (ca.Function("cost", [A], [cost]),
            ca.Function("cost_grad", [A], [ca.gradient(cost, A)]))


@pytest.mark.slow
def test_reverse_mode_gradient_matches_central_differences(g1, g1_tree, g1_controller, g1_rollout):
    q0 = g1.q_default
    goal = reachable_goal(g1_controller, q0)
    cost, grad = rollout_cost(g1, g1_tree, g1_rollout, goal)
    rng = np.random.default_rng(7)
    for _ in range(3):
        target = goal + rng.normal(0, [0.05, 0.05, 0.05, 0.2, 0.2, 0.2])
        A = g1_rollout.initial_attractors(q0, target) + rng.normal(0, 0.01, (6, 12))
        g = np.array(grad(A))
        g_fd = np.zeros_like(A)
        for idx in np.ndindex(*A.shape):
            E = np.zeros_like(A)
            E[idx] = FD_STEP
            g_fd[idx] = (float(cost(A + E)) - float(cost(A - E))) / (2 * FD_STEP)
        rel = np.linalg.norm(g - g_fd) / np.linalg.norm(g_fd)
        assert rel <= 1e-5, f"relative gradient error {rel}"


def test_rollout_holds_one_step_not_inlined_copies(g1_rollout):
    """T inlined steps would give ≥ T × the step's nodes; mapaccum gives a handful."""
    step_nodes = g1_rollout.step.n_nodes()
    assert g1_rollout.function.n_nodes() < 0.01 * step_nodes * g1_rollout.config.steps
    assert g1_rollout.function.n_nodes() < step_nodes


def test_wrong_attractor_shape_is_a_clear_error(g1, g1_rollout):
    with pytest.raises(ShapeError) as err:
        g1_rollout(g1.q_default, np.zeros((3, 12)))
    assert "(6, 12)" in str(err.value) and "(3, 12)" in str(err.value)


def test_adjoint_sweep_equals_casadi_reverse_mode(g1, g1_tree, g1_controller, g1_rollout):
    """Rollout.cost_gradient's explicit backward mapaccum = ca.gradient of the whole graph."""
    q0 = g1.q_default
    goal = reachable_goal(g1_controller, q0)
    T = g1_rollout.config.steps
    Q_s, X_s, S_s = ca.MX.sym("Q", g1.nq, T + 1), ca.MX.sym("X", 6, T + 1), ca.MX.sym("S", 1, T + 1)
    p_T = g1_tree.position_task(g1.hand_frame)(Q_s[:, -1])
    C = ca.sumsqr(p_T - goal[:3]) + 0.1 * ca.sum2(S_s) + ca.sumsqr(X_s[:, T // 2] - goal)
    cost = ca.Function("c", [Q_s, X_s, S_s], [C])
    sweep = g1_rollout.cost_gradient(q0, cost)
    A = ca.MX.sym("A", 6, g1_rollout.config.attractors)
    auto = ca.Function("auto", [A], [ca.gradient(cost(*g1_rollout.function(q0, A, np.zeros(0))[:3]), A)])
    rng = np.random.default_rng(2)
    for _ in range(3):
        x = g1_rollout.initial_attractors(q0, goal) + rng.normal(0, 0.02, (6, 12))
        np.testing.assert_allclose(np.array(sweep(x)[1]), np.array(auto(x)), rtol=1e-10, atol=1e-13)


def test_five_row_task_without_the_roll_still_reaches_and_holds_the_feet(g1, g1_tree):
    controller = WholeBodyController(g1_tree, ControllerConfig(hand_roll=False))
    assert controller.TASK_DIM == 5 and controller.task_names()[-1] == "theta"
    rollout = Rollout(controller)
    goal = reachable_goal(controller, g1.q_default)
    Q, _, _ = rollout(g1.q_default, np.repeat(goal[:, None], rollout.config.attractors, axis=1))
    x_final = np.array(controller.hand_task(Q[:, -1])).ravel()
    assert np.abs(x_final - goal).max() < 1e-3
    assert held_drift(g1, g1_tree, Q)[0] <= 1e-4


def _called(fn: ca.Function) -> list[str]:
    return [fn.instruction_MX(k).which_function().name() for k in range(fn.n_instructions())
            if fn.instruction_id(k) == ca.OP_CALL]


def test_the_taped_adjoint_step_calls_only_reverses_and_equals_the_flat_one(cylinder_graph):
    """The compiled path's adjoint step reads the forward's tape: it calls no forward
    piece (not even the free-joint trial solve or the pairs' near bounds, whose
    derivatives are zero), each kind of pair is priced once a step for the stage and
    the avoidance and its gradient once, the backward sweep differentiates the pairs
    once (the avoidance gradient's reverse: the stage's gradient is read from the
    tape), and it gives the flat step's reverse derivative."""
    graph = cylinder_graph
    rollout = graph.rollout
    step, adjoint = rollout._taped_steps()
    step_calls, adjoint_calls = _called(step), _called(adjoint)
    groups = [name[len("gated_"):] for name in step_calls if name.startswith("gated_")]
    # One group of pairs per scene SSV (the table, the two blocks, the stick), one for self.
    assert sorted(groups) == ["Capsule", "Rss", "Rss", "Rss", "self"]
    for kind in set(groups):
        for name in (f"near_{kind}", f"adj1_gated_{kind}"):
            assert step_calls.count(name) == groups.count(kind), name
    assert "collision_penalty" not in step_calls and "adj1_collision_penalty" not in step_calls
    # The adjoint calls the reverse of each piece the step calls, and nothing else, but
    # for the pairs' values and the held constants the stage prices them with.
    assert set(adjoint_calls) == {f"adj1_{name}" for name in step_calls if name != "free_joints"
                                  and not name.startswith(("near_", "gated_", "held_constant"))}
    assert not any(name.startswith("adj1_gated_") for name in adjoint_calls)

    A = graph.attractors_of(graph.x0)
    Q, X, _ = rollout(graph.problem.q0, A, graph.env_values)
    rng = np.random.default_rng(3)
    n, dim = Q.shape[0], X.shape[0]
    for t in (5, 40, 90):
        state = [Q[:, t], X[:, t], X[:, t - 1], A[:, min(t // 8, A.shape[1] - 1)],
                 np.array(graph.controller.held_targets(graph.problem.q0)).ravel(), graph.env_values]
        lam = [rng.normal(size=n), rng.normal(size=dim), rng.normal(size=dim)]
        seeds = [rng.normal(size=n), rng.normal(size=dim), rng.normal(size=rollout.stage.numel_out())]
        taped_out = step(*state)
        flat_out = rollout.step(*state)
        for a, b in zip(taped_out[:4], flat_out[:4]):
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=0, atol=1e-12)
        taped = adjoint(*lam, *state, taped_out[4], *seeds)
        flat = rollout.adjoint_step(*lam, *state, np.zeros(0), *seeds)
        for a, b in zip(taped, flat):
            a, b = np.array(a), np.array(b)
            assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())


def test_nested_mapaccum_equals_casadis_mapaccum():
    """The rollout's own nesting of the sweeps gives CasADi's mapaccum, forward and
    backward, for lengths that are and are not powers of the block size."""
    from casadi_reachgrasp.reach.mapaccum import nested_mapaccum

    x, y, u, w = ca.MX.sym("x", 2), ca.MX.sym("y"), ca.MX.sym("u"), ca.MX.sym("w", 3)
    f = ca.Function("f", [x, y, u, w], [x * u + y, y + ca.sum1(x), ca.sin(x) * w[0] + u, ca.vertcat(u, w)])
    rng = np.random.default_rng(0)
    for N, base in itertools.product((1, 3, 4, 5, 16, 17, 100), (4, 10)):
        ours, theirs = nested_mapaccum(f, "F", N, 2, base=base), f.mapaccum("F", N, 2)
        args = [rng.normal(size=(2, 1)), rng.normal(), rng.normal(size=(1, N)), rng.normal(size=(3, N))]
        for a, b in zip(ours(*args), theirs(*args)):
            assert a.shape == b.shape
            np.testing.assert_array_equal(np.array(a), np.array(b))
        # Reversed: CasADi's mapaccum on the columns in reverse order, its outputs reversed back.
        backward = nested_mapaccum(f, "B", N, 2, reverse=True, base=base)
        flip = lambda m: np.array(m)[:, ::-1]
        for a, b in zip(backward(*args[:2], *map(flip, args[2:])), theirs(*args)):
            np.testing.assert_array_equal(flip(a), np.array(b))
