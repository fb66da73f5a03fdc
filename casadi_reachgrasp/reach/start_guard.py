"""The start-posture guard: a scene that cuts the robot's start posture is refused, and the
start overlaps of the capsules where the real meshes are clear become allowances.
"""
from __future__ import annotations

import numpy as np

from ..exceptions import ProblemError
from ..scene.robot_contacts import MeshScene


def check_start_posture(graph) -> np.ndarray:
    """Refuse a scene that cuts the robot's start posture; return, per SSV pair, how
    far the capsule model overlaps at the start where the real meshes do not.

    The capsules enclose the meshes, so at q0 a pair can overlap by a few
    millimetres while the meshes are clear. Only then are the URDF meshes
    consulted (coal, exact): a real contact is a ProblemError naming the links,
    the objects and the depth; otherwise that start overlap is each pair's
    allowance in the verdict (it counts as a penetration only deeper than that).
    """
    if graph.collision is None or not graph.collision.pairs:
        return np.zeros(0)
    problem = graph.problem
    d0 = np.array(graph.collision.distances(problem.q0, graph.env_values)).ravel()
    if d0.min() >= 0 or not problem.scene.objects:
        return np.minimum(d0, 0.0)
    meshes = MeshScene(problem.robot, list(problem.scene.objects.values()),
                       target=problem.grasped_object)
    contacts = sorted((d, a, b) for d, a, b in meshes.distances(problem.q0) if d <= 0)
    if contacts:
        where = "; ".join(f"{a} is {1000 * -d:.1f} mm inside {b}" for d, a, b in contacts[:5])
        raise ProblemError(f"the scene cuts the robot's start posture ({len(contacts)} mesh "
                           f"contact(s)): {where}; move those objects away from the robot")
    return np.minimum(d0, 0.0)
