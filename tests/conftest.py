"""Shared fixtures: robots and their graphs are built once per test session."""

import os

import numpy as np
import pytest
from hypothesis import settings

# CI draws the same examples on every run, so that a landing never hinges on luck;
# locally each run draws new ones.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

# The CLI compiles by default; the tests run its commands on the virtual machine (each
# new structure would compile for about 40 s). tests/test_compile.py and
# tests/test_reproduce.py (the longest test, faster compiled) compile for real.
os.environ.setdefault("REACHGRASP_COMPILE", "0")

from casadi_reachgrasp.model.kinematics import KinematicTree
from casadi_reachgrasp.model.robot import load_robot
from casadi_reachgrasp.reach.controller import WholeBodyController
from casadi_reachgrasp.reach.rollout import Rollout


@pytest.fixture(scope="session")
def g1():
    return load_robot("g1_with_hands")


@pytest.fixture(scope="session")
def g1_tree(g1):
    return KinematicTree(g1)


@pytest.fixture(scope="session")
def g1_controller(g1_tree):
    return WholeBodyController(g1_tree)


@pytest.fixture(scope="session")
def g1_rollout(g1_controller):
    return Rollout(g1_controller)


def central_difference(cost, A, h=1e-6):
    """∂cost/∂A by central differences, entry by entry."""
    g = np.zeros_like(A)
    for idx in np.ndindex(*A.shape):
        E = np.zeros_like(A)
        E[idx] = h
        g[idx] = (float(cost(A + E)) - float(cost(A - E))) / (2 * h)
    return g


def random_configurations(robot, n, seed):
    """n configurations with joints uniform within limits and a random base pose."""
    rng = np.random.default_rng(seed)
    qs = []
    for _ in range(n):
        q = np.empty(robot.nq)
        q[:3] = rng.uniform(-1.0, 1.0, 3)
        q[3:6] = rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi])
        q[6:] = rng.uniform(robot.lower[6:], robot.upper[6:])
        qs.append(q)
    return qs


@pytest.fixture(scope="session")
def cylinder_problem_module():
    from casadi_reachgrasp.apps.problem_files import load_problem_module

    return load_problem_module("cylinder_table")


@pytest.fixture(scope="session")
def cylinder_graph(cylinder_problem_module):
    return cylinder_problem_module.make_problem().build()


@pytest.fixture(scope="session")
def cylinder_solutions(cylinder_graph):
    from casadi_reachgrasp import solve

    return {name: solve(cylinder_graph, name) for name in ("rprop", "ipopt")}


def pytest_collection_modifyitems(items):
    """The longest test (``reachgrasp reproduce``, about a third of the suite) first, so that
    the other workers share the rest beside it rather than wait for it at the end."""
    items.sort(key=lambda item: "test_reproduce" not in item.nodeid)


@pytest.fixture(scope="session")
def mug_problem_module():
    from casadi_reachgrasp.apps.problem_files import load_problem_module

    return load_problem_module("mug_table")
