"""Rollout benchmark: build time, forward rollout and gradient, G1, T = 100, K = 12.

    python benchmarks/rollout.py [--no-compile]

Prints the median of repeated calls, for CasADi's virtual machine and for the
generated C code (compiled once into the cache, ~/.cache/casadi_reachgrasp).
The cost is the tests' rollout cost: final hand offset + joint-limit integral.
"""

from __future__ import annotations

import argparse
import statistics
import time

import casadi as ca
import numpy as np

from casadi_reachgrasp import KinematicTree, Rollout, WholeBodyController, load_robot
from casadi_reachgrasp.reach.codegen import compile_function


def median_time(fn, arg, repeats: int) -> float:
    fn(arg)  # warm-up
    samples = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(arg)
        samples.append(time.perf_counter() - t)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--no-compile", action="store_true", help="skip the generated-C variant")
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()

    t = time.perf_counter()
    robot = load_robot("g1_with_hands")
    controller = WholeBodyController(KinematicTree(robot))
    rollout = Rollout(controller)
    q0 = robot.q_default
    A = ca.MX.sym("attractors", controller.TASK_DIM, rollout.config.attractors)
    Q, _, S, _ = rollout.function(q0, A, np.zeros(0))
    x0 = np.array(controller.hand_task(q0)).ravel()
    goal = x0 + np.array([0.15, 0.05, 0.08, 0.3, 0.2, -0.3][:x0.size])
    cost = ca.sumsqr(controller.tree.position_task(robot.hand_frame)(Q[:, -1]) - goal[:3]) \
        + 0.1 * ca.sum2(S[0, :])
    forward = ca.Function("bench_forward", [A], [cost])
    auto_gradient = ca.Function("bench_gradient", [A], [cost, ca.gradient(cost, A)])
    T = rollout.config.steps
    Q_s, X_s, S_s = ca.MX.sym("Q", robot.nq, T + 1), ca.MX.sym("X", controller.TASK_DIM, T + 1), ca.MX.sym("S", 1, T + 1)
    p_T = controller.tree.position_task(robot.hand_frame)(Q_s[:, -1])
    traj_cost = ca.Function("bench_cost", [Q_s, X_s, S_s], [ca.sumsqr(p_T - goal[:3]) + 0.1 * ca.sum2(S_s)])
    sweep = rollout.cost_gradient(q0, traj_cost, name="bench_adjoint_sweep")
    build_s = time.perf_counter() - t
    x = rollout.initial_attractors(q0, goal)

    print(f"G1 (nq = {robot.nq}), T = {rollout.config.steps}, K = {rollout.config.attractors}; "
          f"step function: {rollout.step.n_instructions()} SX instructions")
    print(f"graph build: {build_s:.3f} s")
    variants = [("VM", forward, auto_gradient, sweep)]
    if not args.no_compile:
        t = time.perf_counter()
        variants.append(("C", compile_function(forward), compile_function(auto_gradient),
                         compile_function(sweep)))
        print(f"C compile of the three (first run; later runs load the cache): "
              f"{time.perf_counter() - t:.1f} s")
    print("gradient = adjoint sweep (what the solvers use); whole-graph = ca.gradient of the "
          "nested mapaccum")
    print(f"{'':<4} {'forward [ms]':>13} {'gradient [ms]':>14} {'ratio':>6} "
          f"{'whole-graph [ms]':>17} {'ratio':>6}")
    for name, f, g_auto, g_sweep in variants:
        tf = median_time(f, x, args.repeats)
        tg = median_time(g_sweep, x, args.repeats)
        ta = median_time(g_auto, x, args.repeats)
        print(f"{name:<4} {1e3 * tf:13.3f} {1e3 * tg:14.3f} {tg / tf:6.2f} {1e3 * ta:17.3f} {ta / tf:6.2f}")


if __name__ == "__main__":
    main()
