"""Replay every grasp of a committed map in the Bullet evaluator, from its stored pose.

    python benchmarks/map_replay.py [--object basket] [--side right]

Prints how many of the map's grasps still hold, which held when the map was
learned and fail now, and how many qualities differ. With the code that learned
a map, a difference comes from Bullet's round-off on this machine: near a
grasp that holds in only some of its perturbed copies, one bit changes the
outcome. That is why ``reachgrasp check`` judges a final pose by most of its
replays, not by its own alone.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_reachgrasp.grasp_eval import GraspEvaluator, load_hand
from casadi_reachgrasp.scene import arrangement
from casadi_reachgrasp.task_map import load_map


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--object", default="basket", help="cylinder or basket")
    parser.add_argument("--side", default="right")
    args = parser.parse_args()
    task_map = load_map(f"maps/{args.object}_g1_with_hands_{args.side}.npz")
    evaluator = GraspEvaluator(arrangement(args.object), load_hand(side=args.side))
    t = time.perf_counter()
    quality = np.array([evaluator.evaluate(p, q) for p, q in zip(task_map.positions, task_map.quaternions)])
    seconds = time.perf_counter() - t
    stored = task_map.quality
    flipped = np.flatnonzero((stored > 0) & (quality == 0))
    robustness = task_map.robustness if task_map.robustness.size else np.full(len(stored), np.nan)
    print(f"{args.object} map, {len(stored)} grasps replayed in {seconds:.1f} s: {(quality > 0).sum()} hold; "
          f"{len(flipped)} held when learned and fail now {flipped.tolist()} (their robustness "
          f"{robustness[flipped].round(3).tolist()}); {int((~np.isclose(quality, stored)).sum())} qualities differ")


if __name__ == "__main__":
    main()
