"""The continuum strategy: solve on the continuous map, then snap to a learned grasp.

A pose between two valid grasps need not hold, so the motion found on the
continuum is pulled to the nearest learned grasp. Where that fails but the
continuum's end converged, a replay of that end (passed in by the caller, so that
the optimiser never imports the evaluator) decides whether it stands.
"""
from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..reach.graph import ReachGraph
from .solution import Solution

# Replays a final posture q_T in the graph's scene: a GraspReplay (quality, robustness,
# held, samples) or a string saying why there is nothing to replay.
Replay = Callable[[ReachGraph, np.ndarray], object]


def solve_on_continuum(graph: ReachGraph, run: Callable[..., Solution], replay: Replay | None = None,
                       **options) -> Solution:
    """``run`` on the continuous map, where the hand may slide between grasps, then again
    from its best iterate with the pull to the nearest learned grasp, so that the
    motion ends at a grasp the Bullet evaluator has tried: a pose between two valid
    grasps need not hold (3 of the 6 basket runs of ``benchmarks/map_travel.py`` that
    ended between grasps fail ``reachgrasp check``). That second run, the snap
    (``_snap``), heads for the nearest learned grasps in turn if the pull alone does
    not converge. The Solution is the snap's, with both stages' iterations, history and
    hand history, and both reasons. The snap pulls only to grasps clear of the map
    term's ``clear_of`` obstacles.

    When the second run does not converge but the first did (the learned grasps nearest
    the continuum's end are blocked, as beside an obstacle), the first run's final pose is
    replayed in the Bullet evaluator with its perturbed copies; if it holds in at least
    the map's ``min_robustness`` share of them, the first run is the Solution, converged,
    and its reason says so. ``replay`` is that replay (:func:`learn.replay.replay_final_pose`
    for the Bullet evaluator); without one, the first run never stands on its own."""
    pm = graph.placed_map
    first = run(graph, **options)
    surface, pm.surface = pm.surface, None
    try:
        with pm.clear_grasps_only():
            second = _snap(graph, run, first, options)
    finally:
        pm.surface = surface
    if first.converged and not second.converged and replay is None:
        first.reason += "; its final pose, between learned grasps, was not replayed (no replay given)"
    elif first.converged and not second.converged:
        t = time.perf_counter()
        replay = replay(graph, first.Q[:, -1])
        replay_s = time.perf_counter() - t
        if not isinstance(replay, str) and replay.quality > 0 \
                and replay.robustness >= graph.map_term.min_robustness:
            first.timings["solve_s"] += second.timings["solve_s"] + replay_s
            first.reason = (f"on the continuous map: {first.reason}; its final pose, between learned "
                            f"grasps, holds in the Bullet replay (quality {replay.quality:.2f}, "
                            f"{replay.held} of {replay.samples} perturbed replays); the pull to the "
                            f"nearest learned grasp did not converge ({second.reason})")
            first.grasp.update(bullet_quality=replay.quality, bullet_robustness=replay.robustness)
            for key in ("rollouts", "gradients"):
                first.solver_stats[key] += second.solver_stats[key]
            return first
        second.timings["solve_s"] += replay_s
        held = (replay if isinstance(replay, str) else
                f"quality {replay.quality:.2f}, {replay.held} of {replay.samples} perturbed replays hold")
        first.reason += f"; its final pose, between learned grasps, fails the Bullet replay ({held})"
    second.reason = f"on the continuous map: {first.reason}; then on its grasps: {second.reason}"
    second.history = first.history + second.history
    second.hand_history = first.hand_history + second.hand_history
    second.x_history = first.x_history + second.x_history
    second.iteration += first.iterations
    second.iterations += first.iterations
    second.timings["solve_s"] += first.timings["solve_s"]
    for key in ("rollouts", "gradients"):
        second.solver_stats[key] += first.solver_stats[key]
    return second


# Learned grasps nearest the continuum's end that the snap heads for, one by one, when the
# pull from that end does not converge. On 11 basket scenes with a bottle (placements 0-2,
# the bottle moved or resized) where it did not, one of the 3 converged in 9.
SNAP_TRIES = 3


ORDINALS = ("nearest", "2nd nearest", "3rd nearest")


def _snap(graph: ReachGraph, run: Callable[..., Solution], first: Solution, options: dict) -> Solution:
    """The second run of :func:`solve_on_continuum`: the pull to the nearest learned grasp
    from the continuum's end; if that does not converge, from the attractors moved toward
    each of the :data:`SNAP_TRIES` learned grasps nearest that end in turn
    (:meth:`ReachGraph.attractors_toward`), until one converges. The pull alone creeps:
    past an obstacle it spends its 100 iterations 1–5 cm short of the grasp. The run
    that converges is the Solution (if none does, the cheapest), with every run's time."""
    plain = run(graph, **{**options, "x0": first.x})
    if plain.converged:
        return plain
    e = np.array(graph.final_embedding(first.x)).ravel()
    _, near = graph.placed_map.nearest_k(e, SNAP_TRIES)
    tries = [plain]
    for rank, index in enumerate(near.tolist()):
        x0 = graph.attractors_toward(first.x, graph.map_task_point(index), first.hand[:, -1])
        attempt = run(graph, **{**options, "x0": x0})
        attempt.reason = (f"from the attractors moved toward grasp #{index} ({ORDINALS[rank]} "
                          f"the continuum's end): {attempt.reason}")
        tries.append(attempt)
        if attempt.converged:
            break
    best = min(tries, key=lambda s: (not s.converged, s.cost))
    for other in (t for t in tries if t is not best):
        best.timings["solve_s"] += other.timings["solve_s"]
        for key in ("rollouts", "gradients"):
            best.solver_stats[key] += other.solver_stats[key]
    if best is not plain:
        best.reason += f" (from the continuum's end itself: {plain.reason})"
    return best
