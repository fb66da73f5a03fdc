"""Replay every grasp of a committed map in the Bullet evaluator, from its stored pose.

    python benchmarks/map_replay.py [--object basket] [--side right] [--hull-tolerance M]

Prints how many of the map's grasps still hold, which held when the map was
learned and fail now, and how many qualities differ. With the code that learned
a map, a difference comes from Bullet's round-off on this machine: near a
grasp that holds in only some of its perturbed copies, one bit changes the
outcome. That is why ``reachgrasp check`` judges a final pose by most of its
replays, not by its own alone. With ``--hull-tolerance`` the hand's hulls are
thinned (``EvaluatorConfig.hull_tolerance_m``): the rate, and how many of the
grasps that held with the URDF's meshes still hold.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_reachgrasp.learn.evaluator import EvaluatorConfig, GraspEvaluator
from casadi_reachgrasp.learn.hand import load_hand
from casadi_reachgrasp.scene.arrangements import arrangement
from casadi_reachgrasp.taskmaps.task_map import load_map


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--object", default="basket", help="cylinder or basket")
    parser.add_argument("--side", default="right")
    parser.add_argument("--hull-tolerance", type=float, default=0.0, metavar="M",
                        help="thin the hand's hulls to M [m] (default 0: the URDF's meshes)")
    args = parser.parse_args()
    task_map = load_map(f"maps/{args.object}_g1_with_hands_{args.side}.npz")
    evaluator = GraspEvaluator(arrangement(args.object), load_hand(side=args.side),
                               EvaluatorConfig(hull_tolerance_m=args.hull_tolerance))
    evaluator.evaluate(task_map.positions[0], task_map.quaternions[0])  # the world built, not timed
    t = time.perf_counter()
    quality = np.array([evaluator.evaluate(p, q) for p, q in zip(task_map.positions, task_map.quaternions)])
    seconds = time.perf_counter() - t
    stored = task_map.quality
    flipped = np.flatnonzero((stored > 0) & (quality == 0))
    robustness = task_map.robustness if task_map.robustness.size else np.full(len(stored), np.nan)
    hulls = f" (hand hulls thinned to {1000 * args.hull_tolerance:g} mm)" if args.hull_tolerance else ""
    print(f"{args.object} map{hulls}, {len(stored)} grasps replayed in {seconds:.1f} s "
          f"({len(stored) / seconds:.1f} a second): {(quality > 0).sum()} hold; "
          f"{len(flipped)} held when learned and fail now {flipped.tolist()} (their robustness "
          f"{robustness[flipped].round(3).tolist()}); {int((~np.isclose(quality, stored)).sum())} qualities differ")


if __name__ == "__main__":
    main()
