"""Does the coarse-to-fine scoring of map seeds pick the grasp that scoring every grasp picks?

    python benchmarks/seed_scoring.py [--seeds N] [--refine N] [--best N] [--no-compile]

For 21 map problems (the stick at six placements and with the left hand, the basket
at its three placements, three more and with the left hand, the mug at seven yaws),
the initial guess scores straight reaches to every usable map grasp
(``map_seeds=256``, more than any committed map has). From those scores it replays
the rule (by default ``MapTarget``'s: 40, 16, 3): ``--seeds`` grasps spread over the map (farthest-point sampling),
then the ``--refine`` grasps nearest to each of the ``--best`` cheapest. It prints, per
problem, how many reaches each rule scores, the grasp each picks and its cost.
"""

from __future__ import annotations

import argparse

from casadi_reachgrasp.apps.problem_files import load_problem_module
from casadi_reachgrasp.reach.codegen import compiler
from casadi_reachgrasp.reach.map_cost import MapTarget
from casadi_reachgrasp.reach.seeding import farthest_points

CASES = ([("cylinder_table", {"goal": "map", **kw}) for kw in
          ({}, {"stick_y": 0.25}, {"stick_y": 0.10}, {"stick_y": -0.15}, {"stick_x": 0.45},
           {"hand": "left"})]
         + [("basket", kw) for kw in
            ({"placement": 0}, {"placement": 1}, {"placement": 2}, {"basket_y": -0.30},
             {"basket_y": 0.0}, {"basket_y": 0.25}, {"basket_x": 0.5}, {"hand": "left"})]
         + [("mug_table", {"mug_yaw": yaw}) for yaw in (0.0, 0.785, 1.5708, 2.356, 3.1416, 4.71, 5.5)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=MapTarget.seeds, help="spread grasps scored first")
    parser.add_argument("--refine", type=int, default=MapTarget.refine, help="then this many around each of the best")
    parser.add_argument("--best", type=int, default=MapTarget.refine_best,
                        help="how many of the cheapest seeds are refined around")
    parser.add_argument("--no-compile", action="store_true", help="run on CasADi's virtual machine")
    args = parser.parse_args()
    compile_ = not args.no_compile and compiler() is not None
    same = 0
    print(f"{'problem':44s} {'grasps':>6s} {'every grasp':>18s} {'coarse-to-fine':>24s}")
    for name, overrides in CASES:
        graph = load_problem_module(name).make_problem(**overrides, map_seeds=256).build(compile=compile_)
        scores, pm = graph.seed_costs, graph.placed_map
        best = min(scores, key=scores.get)
        spread = pm.usable[farthest_points(pm.points[pm.usable], args.seeds)]
        scored = set(spread.tolist())
        for i in sorted(spread, key=scores.get)[:args.best]:
            scored |= {int(j) for j in pm.nearest_k(pm.points[i], args.refine)[1]}
        pick = min(scored, key=scores.get)
        same += pick == best
        label = f"{name} " + " ".join(f"{k}={v}" for k, v in overrides.items())
        print(f"{label:44s} {len(scores):6d} #{best:<4d} {scores[best]:.4f}      "
              f"{len(scored):3d} scored: #{pick:<4d} {scores[pick]:.4f}"
              f"{'' if pick == best else '  DIFFERENT'}", flush=True)
    print(f"the same grasp in {same} of {len(CASES)} problems")


if __name__ == "__main__":
    main()
