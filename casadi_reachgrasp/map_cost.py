"""The task-map cost: pull the final hand pose toward the nearest valid grasp (DESIGN §6).

    C_map = ‖p − p_map‖² + w_a (‖a − a_map‖² + ‖n − n_map‖²)

p is the hand frame's position, a its grasp axis and n its approach direction
(palm normal) at q_T, in the world; n is left out when the hand task does not
control the roll about a. (p_map, a_map, n_map) is the nearest grasp of the
map, placed at the object's pose, under the *same* metric: the Euclidean
distance between embedded points e = (p, √w_a · a, √w_a · n). A
``scipy.spatial.cKDTree`` on the embedded map therefore returns the exact
nearest neighbour. The lookup is a ``casadi.Callback`` with a zero derivative
(the neighbour is piecewise constant), so dC_map/de is exactly 2 (e − e_map)
almost everywhere, as in the paper's eq. 19.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .costs import CostTerm, require_positive
from .exceptions import ProblemError, is_integer, is_number, require
from .task_map import MapError, TaskMap, load_map


class PlacedMap:
    """A task map placed at an object's world pose, embedded for the metric."""

    def __init__(self, task_map: TaskMap, p_obj: np.ndarray, R_obj: np.ndarray,
                 grasp_axis: np.ndarray, axis_weight: float,
                 approach_axis: np.ndarray | None = None, min_robustness: float = 0.0) -> None:
        if len(task_map) == 0:
            raise MapError("the task map is empty; learn it with a larger budget")
        # The grasps the cost may pull to: all of them, or those that held in at least
        # min_robustness of their perturbed replays (when the map was scored).
        if task_map.robustness.size and min_robustness > 0:
            self.usable = np.flatnonzero(task_map.robustness >= min_robustness)
            if not self.usable.size:
                raise MapError(f"no grasp of the map held in {min_robustness:.0%} of its perturbed "
                               "replays; lower the term's min_robustness or re-learn the map")
        else:
            self.usable = np.arange(len(task_map))
        self.task_map = task_map
        self.object_position = np.array(p_obj, dtype=float)  # where the map was placed
        self.axis_weight = axis_weight
        self.positions = p_obj + task_map.positions @ R_obj.T
        rotations = np.einsum("ij,njk->nik", R_obj, task_map.rotations())
        self.axes = rotations @ np.asarray(grasp_axis, float)
        parts = [self.positions, np.sqrt(axis_weight) * self.axes]
        self.approaches = None
        if approach_axis is not None:
            self.approaches = rotations @ np.asarray(approach_axis, float)
            parts.append(np.sqrt(axis_weight) * self.approaches)
        self.points = np.hstack(parts)
        self.dim = self.points.shape[1]
        from scipy.spatial import cKDTree  # here: scipy.spatial takes 0.1–0.3 s to import

        self.tree = cKDTree(self.points[self.usable])

    def nearest(self, e: np.ndarray) -> tuple[float, int]:
        """(distance, index in the map) of the usable grasp nearest to the embedded pose e."""
        d, i = self.tree.query(np.asarray(e, float).ravel())
        return float(d), int(self.usable[i])


class NearestGrasp(ca.Callback):
    """``nearest_grasp: e -> e_map``, the nearest embedded map grasp; zero derivative."""

    def __init__(self, placed: PlacedMap, name: str = "nearest_grasp") -> None:
        ca.Callback.__init__(self)
        self.placed = placed
        self.calls = 0
        self.construct(name, {"enable_fd": False})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.placed.dim, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.placed.dim, 1)

    def eval(self, arg):
        self.calls += 1
        _, i = self.placed.nearest(np.array(arg[0]))
        return [ca.DM(self.placed.points[i])]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        n = self.placed.dim
        e, out = ca.MX.sym("e", n), ca.MX.sym("e_map", n)
        return ca.Function(name, [e, out], [ca.MX(n, n)], inames, onames)


@dataclass
class MapTarget(CostTerm):
    """Terminal pull to the nearest grasp of a task map: C_map [m²].

    ``map_path`` is the map file, ``map_object`` the object it was learned for
    (its meta must say so), ``scene_object`` the problem's object it is placed
    on. ``tolerance_m``: the largest embedded distance to the map that still
    counts as "on the map". ``seeds``: how many map grasps the initial guess
    compares (1: the grasp nearest the map's centroid). ``min_robustness``: with a
    map scored for robustness, only grasps that held in at least this share of
    their perturbed replays count (0: all).
    """

    map_path: str = ""
    map_object: str = ""
    scene_object: str = ""
    axis_weight: float = 0.01  # w_a [m²]
    tolerance_m: float = 0.01
    seeds: int = 256  # map grasps scored for the initial guess (ReachGraph.initial_guess)
    min_robustness: float = 0.75
    name: str = "task_map"
    weight: float = 1e5

    def __post_init__(self) -> None:
        require_positive(self, "tolerance_m")
        require(is_number(self.axis_weight) and self.axis_weight >= 0,
                f"{self.name}: axis_weight must be a number ≥ 0; got {self.axis_weight!r}")
        require(is_integer(self.seeds) and self.seeds >= 1,
                f"{self.name}: seeds must be an integer ≥ 1; got {self.seeds!r}")
        require(is_number(self.min_robustness) and 0 <= self.min_robustness <= 1,
                f"{self.name}: min_robustness must lie in [0, 1]; got {self.min_robustness!r}")
        require(bool(self.map_path) and bool(self.map_object) and bool(self.scene_object),
                f"{self.name}: map_path, map_object and scene_object are all needed")

    def load(self, hand_name: str) -> TaskMap:
        task_map = load_map(self.map_path)
        meta = task_map.meta
        if meta["object"] != self.map_object:
            raise MapError(f"{self.map_path} is a map of \"{meta['object']}\", but the problem "
                           f"needs one of \"{self.map_object}\"; learn it with "
                           f"`reachgrasp learn-map {self.map_object}`")
        if meta["hand"] != hand_name:
            raise MapError(f"{self.map_path} was learned for hand \"{meta['hand']}\", but the "
                           f"problem's hand is \"{hand_name}\"")
        return task_map

    def trajectory(self, ctx, Q, X):
        if ctx.map_target is None:
            raise ProblemError("MapTarget needs the graph's map target parameter")
        return ca.sumsqr(ctx.hand_embedding(Q[:, -1]) - ctx.map_target)
