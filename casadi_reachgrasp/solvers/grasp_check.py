"""The grasp's own verdict: a converged motion whose final grasp does not hold is not converged.

The kinematic verdict (:mod:`.verdict`) knows the hand ends at a learned grasp, not
that the grasp holds there: a map grasp that held in 6 of its 8 perturbed replays when
it was learned can fail at the same pose in the problem's scene, beside another table
edge, because Bullet's outcome flips with round-off near a grasp's edge (16 of the
mug map's 164 grasps do not reproduce their stored outcome at their stored pose). So
before a solve says "converged" on a grasp, its final pose is replayed exactly as
``reachgrasp check`` replays it: the same Bullet evaluator, the same scene, the same
perturbed copies, and the posture rounded as the CSV writes it. A map goal whose grasp
does not hold moves on to the nearest grasp that has not failed, up to
:data:`VERIFY_TRIES` grasps in all.

The replay is passed in by the caller (:func:`learn.replay.replay_final_pose`), so that
the optimiser never imports the evaluator.
"""
from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import numpy as np

from ..reach.graph import ReachGraph
from .continuum import Replay
from .solution import Solution

VERIFY_TRIES = 3  # grasps of a map replayed in turn before the solve gives up


def as_written(q: np.ndarray) -> np.ndarray:
    """``q`` rounded as the exported CSV writes it (12 significant digits): the replay then
    sees the very posture that ``reachgrasp check`` reads back."""
    return np.array([float(f"{v:.12g}") for v in np.asarray(q, float)])


def replay_text(replay) -> str:
    return (f"{replay.replays_held} of {replay.samples + 1} Bullet replays hold (the pose itself: quality "
            f"{replay.quality:.2f}; {replay.held} of {replay.samples} perturbed copies)")


def solve_verified(graph: ReachGraph, run: Callable[..., Solution], replay: Replay | None,
                   x0: np.ndarray | None = None) -> Solution:
    """``run`` (a solver on ``graph``), then the Bullet replay of a converged motion's final
    grasp: the Solution is converged only if the grasp holds as ``check`` judges it
    (:attr:`GraspReplay.passes`). With a task map, a grasp that fails is set aside and the
    motion re-solved from the attractors moved toward the nearest grasp left. Without a
    ``replay``, or when there is nothing to replay (a point goal, a hand without an
    evaluator), the run's own verdict stands. The replays' time is ``timings["replay_s"]``."""
    solution = run(graph, x0=x0)
    if replay is None:
        return solution
    pm = graph.placed_map
    failed: list[int] = []
    spent = {"solve_s": 0.0, "rollouts": 0, "gradients": 0}
    replay_s = 0.0
    with (pm.restored() if pm is not None else contextlib.nullcontext()):
        while solution.converged:
            t = time.perf_counter()
            result = replay(graph, as_written(solution.Q[:, -1]))
            replay_s += time.perf_counter() - t
            if isinstance(result, str):  # nothing to replay
                break
            solution.grasp_replay = {"quality": result.quality, "robustness": result.robustness,
                                     "replays_held": result.replays_held, "replays": result.samples + 1,
                                     "holds": result.passes}
            if result.passes:
                solution.reason += f"; the grasp holds: {replay_text(result)}"
                break
            solution.converged = False
            why = f"the grasp does not hold: {replay_text(result)}, not a majority"
            solution.reason += f"; but {why}"
            if pm is None or len(failed) + 1 >= VERIFY_TRIES:
                break
            index = int(solution.grasp["map_index"])
            failed.append(index)
            if not np.setdiff1d(pm.usable, failed).size:
                break
            pm.set_aside(failed)
            _, near = pm.nearest_k(np.array(graph.final_embedding(solution.x)).ravel(), 1)
            previous, toward = solution, int(near[0])
            spent["solve_s"] += previous.timings["solve_s"]
            for key in ("rollouts", "gradients"):
                spent[key] += previous.solver_stats[key]
            x_next = graph.attractors_toward(previous.x, graph.map_task_point(toward), previous.hand[:, -1])
            solution = run(graph, x0=x_next)
            solution.reason = (f"map grasp #{index} converged but {why}; from the attractors moved toward "
                               f"grasp #{toward}: {solution.reason}")
            solution.iterations += previous.iterations
    solution.timings["solve_s"] += spent["solve_s"]
    solution.timings["replay_s"] = replay_s
    for key in ("rollouts", "gradients"):
        solution.solver_stats[key] += spent[key]
    return solution
