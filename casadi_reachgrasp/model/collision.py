"""The robot's swept-sphere model and its collision/proximity cost (docs/design.md §5).

Each robot segment is a capsule fitted to the URDF's collision geometry of a
few links: the links' meshes (locked fingers included, at their preshape) are
expressed in the first link's frame; the capsule axis is their principal axis
and the radius the largest distance of a vertex from it. The fit runs once at
load time, from the meshes example-robot-data ships.

For each (robot capsule, other SSV) pair with signed distance d and margin
d_B, the penalty is 0 for d ≥ d_B, (d_B − d)² below, and linear for d < 0.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..exceptions import ProblemError
from .capsules import LinkCapsule
from .kinematics import KinematicTree
from .ssv import (
    SSV_SIZES,
    Capsule,
    Rss,
    Sphere,
    capsule_distance,
    point_rectangle_distance,
    point_segment_distance,
    proximity_penalty,
    segment_segment_distance,
    symbolic_ssv,
)


@dataclass(frozen=True)
class CollisionPair:
    """A robot capsule and another SSV (scene or robot) with a margin [m]."""

    robot_capsule: str
    other: str
    margin_m: float


def _differentiable(kind: str, *gates: str) -> dict:
    """Function options marking which of ``(*gates, A, B, r, other, margin)`` carry
    derivatives: a capsule's ends do, and so does ``other`` when it is another robot
    capsule ("self"); the radius, the margin, the gates and a scene SSV's numbers are
    constants of a motion (nothing differentiates with respect to the scene). Without
    this every reverse sweep through a pair computes, zero-fills and copies their
    adjoints as well: 14 % of a gradient's instructions (HISTORY, release 38)."""
    return {"is_diff_in": [False] * len(gates) + [True, True, False, kind == "self", False]}


@functools.lru_cache(maxsize=None)  # one SX build per kind (5 ms each), shared by its groups
def _pair_function(kind: str) -> ca.Function:
    """``pair_<kind>: (a, b, r, other, margin) -> (d, penalty)`` for a robot capsule
    (a–b, radius r) against one SSV of ``kind``: another robot capsule ("self",
    other = (a, b, r)) or a scene Capsule, Rss or Sphere (other = its
    :func:`ssv.ssv_values`)."""
    a, b, r, margin = ca.SX.sym("a", 3), ca.SX.sym("b", 3), ca.SX.sym("r"), ca.SX.sym("margin")
    if kind == "self":
        other = ca.SX.sym("other", 7)
        d = segment_segment_distance(a, b, other[0:3], other[3:6]) - r - other[6]
    else:
        cls = {"Capsule": Capsule, "Rss": Rss, "Sphere": Sphere}[kind]
        other = ca.SX.sym("other", SSV_SIZES[cls])
        d = capsule_distance(a, b, r, symbolic_ssv(cls, other))
    return ca.Function(f"pair_{kind}", [a, b, r, other, margin], [d, proximity_penalty(d, margin)],
                       ["a", "b", "r", "other", "margin"], ["d", "penalty"],
                       {"cse": True, **_differentiable(kind)})


_SSV_CLASS = {"self": Capsule, "Capsule": Capsule, "Rss": Rss, "Sphere": Sphere}


@functools.lru_cache(maxsize=None)
def _near_pairs(kind: str, n: int) -> ca.Function:
    """``near_<kind>: (A, B, r, other, margin) -> near`` (1 × n, 0 or 1): whether a cheap
    lower bound on each pair's distance is below its margin: the distance from the
    capsule's midpoint to the other core, less the capsule's half length and both radii.
    One flat SX function over the n pairs (columns); not for spheres."""
    A, B, r, other, margin = _pair_symbols(kind, n)
    # The 1e-6 covers the ε inside the distances' square roots.
    near = [_distance_bound(kind, A[:, i], B[:, i], r[i], other[:, i]) < margin[i] + 1e-6 for i in range(n)]
    return ca.Function(f"near_{kind}", [A, B, r, other, margin], [ca.horzcat(*near)], {"cse": True})


def _pair_symbols(kind: str, n: int) -> tuple[ca.SX, ...]:
    """SX inputs (A, B, r, other, margin) of n pairs of ``kind``, one pair per column."""
    return (ca.SX.sym("A", 3, n), ca.SX.sym("B", 3, n), ca.SX.sym("r", 1, n),
            ca.SX.sym("other", SSV_SIZES[_SSV_CLASS[kind]], n), ca.SX.sym("margin", 1, n))


def _distance_bound(kind: str, a: ca.SX, b: ca.SX, r: ca.SX, other: ca.SX) -> ca.SX:
    """A lower bound on the distance of capsule a–b (radius r) to the other SSV, cheap
    beside the distance itself: every point of the segment is within half its length
    of its midpoint."""
    cls = _SSV_CLASS[kind]
    mid, half = 0.5 * (a + b), 0.5 * ca.norm_2(b - a)
    ssv = symbolic_ssv(cls, other)
    core = point_segment_distance(mid, ssv.a, ssv.b) if cls is Capsule else point_rectangle_distance(mid, ssv)
    return core - half - r - ssv.radius


@functools.lru_cache(maxsize=None)
def _gated_distances(kind: str, n: int) -> ca.Function:
    """``gated_d_<kind>: (A, B, r, other, margin) -> (d, exact)`` (1 × n each): each pair's
    distance where its bound (:func:`_distance_bound`) is within its margin (exact = 1),
    elsewhere the bound itself, a lower bound above the margin (exact = 0). For the
    verdict, which wants exact distances only where a pair may be near: the gating of
    :func:`_gated_penalties`, with the bound kept. Spheres: every pair exact."""
    full = _pair_function(kind)
    names = ["A", "B", "r", "other", "margin"]
    syms = [ca.MX.sym(name, sx.sparsity()) for name, sx in zip(names, _pair_symbols(kind, n))]
    if kind == "Sphere":
        return ca.Function(f"gated_d_{kind}", syms, [full.map(n)(*syms)[0], ca.DM.ones(1, n)],
                           names, ["d", "exact"])
    sx = _pair_symbols(kind, 1)
    bound_sx = _pair_symbols(kind, n)
    bounds = ca.Function(f"bounds_{kind}", bound_sx[:4], [ca.horzcat(*[
        _distance_bound(kind, bound_sx[0][:, i], bound_sx[1][:, i], bound_sx[2][i], bound_sx[3][:, i])
        for i in range(n)])], {"cse": True})
    bound = ca.SX.sym("bound")
    exact = ca.Function(f"exact_{kind}", [*sx, bound], [full(*sx)[0]])
    kept = ca.Function(f"bound_{kind}", [*sx, bound], [bound])
    switch = ca.Function.conditional(f"dgate_{kind}", [kept], exact)
    mask, lower = ca.MX.sym("near", 1, n), ca.MX.sym("bound", 1, n)
    pairs = ca.Function(f"d_pairs_{kind}", [mask, *syms, lower], [switch.map(n)(mask, *syms, lower)])
    none = ca.Function(f"d_none_near_{kind}", [mask, *syms, lower], [lower])
    block = ca.Function.conditional(f"d_block_{kind}", [none], pairs)
    lower = bounds(*syms[:4])
    near = lower < syms[4] + 1e-6
    return ca.Function(f"gated_d_{kind}", syms, [block(ca.mmax(near), near, *syms, lower), near],
                       names, ["d", "exact"])


@functools.lru_cache(maxsize=None)
def _gated_penalties(kind: str, n: int) -> ca.Function:
    """``gated_<kind>: (A, B, r, other, margin, near) -> penalty``, the sum of
    :func:`_pair_function`'s penalties over n pairs of ``kind`` (columns), each
    evaluated only where ``near`` (:func:`_near_pairs`) says it may be within its
    margin (for spheres: ``(A, B, r, other, margin)``, every pair evaluated).

    Above the margin a penalty and all its derivatives are exactly zero, so skipping
    the full distance (a segment against a rectangle is six distances) changes no
    number, and most pairs are far at most steps. Each pair is a switch between zero
    and its penalty, so a far pair costs one call in the step and in each derivative
    of it, and the code holds one copy of the pair (gating chunks of pairs ran no
    faster and doubled the code to compile). A Sphere's full distance is as cheap as
    the bound: it is not gated pair by pair."""
    full = _pair_function(kind)
    m = SSV_SIZES[_SSV_CLASS[kind]]
    names = ["A", "B", "r", "other", "margin"]
    syms = [ca.MX.sym("A", 3, n), ca.MX.sym("B", 3, n), ca.MX.sym("r", 1, n),
            ca.MX.sym("other", m, n), ca.MX.sym("margin", 1, n)]
    if kind == "Sphere":
        return ca.Function(f"gated_{kind}", syms, [ca.sum2(full.map(n)(*syms)[1])], names, ["penalty"],
                           _differentiable(kind))
    one = [ca.SX.sym("A", 3), ca.SX.sym("B", 3), ca.SX.sym("r"), ca.SX.sym("other", m), ca.SX.sym("margin")]
    penalty = ca.Function(f"penalty_{kind}", one, [full(*one)[1]], _differentiable(kind))
    zero = ca.Function(f"far_{kind}", one, [ca.SX(1, 1)], _differentiable(kind))
    switch = ca.Function.conditional(f"gate_{kind}", [zero], penalty, _differentiable(kind, "near"))
    # At most steps no pair of a kind is near: one switch for the whole block then skips
    # the n per-pair calls (and their derivatives' zero-filling), in every sweep.
    mask = ca.MX.sym("near", 1, n)
    pairs = ca.Function(f"pairs_{kind}", [mask, *syms], [ca.sum2(switch.map(n)(mask, *syms))],
                        _differentiable(kind, "mask"))
    none = ca.Function(f"none_near_{kind}", [mask, *syms], [ca.MX(1, 1)], _differentiable(kind, "mask"))
    block = ca.Function.conditional(f"block_{kind}", [none], pairs, _differentiable(kind, "any", "mask"))
    near = ca.MX.sym("near", 1, n)
    total = block(ca.mmax(near), near, *syms)
    flags = _differentiable(kind)["is_diff_in"] + [False]  # and the near mask
    return ca.Function(f"gated_{kind}", [*syms, near], [total], names + ["near"], ["penalty"],
                       {"is_diff_in": flags})


def gated_penalty(kind: str, A: ca.MX, B: ca.MX, r: ca.MX, other: ca.MX, margin: ca.MX) -> ca.MX:
    """Σ penalty over the n pairs of ``kind`` (columns of A, B, r, other, margin), gated
    by :func:`_near_pairs`. The bounds are a call of their own, so that a step that
    inlines this stores them for its reverse sweep, which then does not recompute them."""
    n = A.size2()
    if kind == "Sphere":
        return _gated_penalties(kind, n)(A, B, r, other, margin)
    return _gated_penalties(kind, n)(A, B, r, other, margin, _near_pairs(kind, n)(A, B, r, other, margin))


class CollisionModel:
    """Signed SSV distances of the robot against the scene and itself, in CasADi.

    ``distances``: ``(q, env) -> d`` (one entry per pair, [m]); ``penalty``:
    ``(q, env) ->`` Σ_pairs penalty(d). ``env`` is the scene's SSVs as one vector
    (:func:`ssv.ssv_values`, in the scene's order, ``env_dim`` long), so the
    functions depend on which kinds of SSV the scene has and which pairs are
    checked, not on where the objects are.

    The pairs are slots of a few small functions, one per kind of pair (robot
    capsule against a robot capsule, a scene capsule, rectangle or sphere), each
    mapped over its pairs; the capsule endpoints follow the kinematic tree in one
    function of q. Compiled, that is a handful of small C functions rather than
    one that inlines every pair, and the same for any placement. The scene's pairs
    are gated in groups, one per scene SSV (:func:`_gated_penalties`, shared by the
    groups of one size): a thigh beside the table then keeps only the table's
    pairs switched on, not every rectangle's.
    """

    def __init__(self, tree: KinematicTree, capsules: list[LinkCapsule],
                 scene_ssvs: dict[str, Capsule | Rss | Sphere], pairs: list[CollisionPair]) -> None:
        self.capsules = {c.name: c for c in capsules}
        self.scene_names = list(scene_ssvs)  # structure only: the SSVs' numbers are an input
        self.pairs = pairs
        q = tree.q
        ends = []
        for c in capsules:
            p, R = tree.frame_pose_expr(c.frame)
            ends += [p + R @ ca.DM(c.a), p + R @ ca.DM(c.b)]
        self.world_capsules = ca.Function("capsules_world", [q], [ca.horzcat(*ends)],
                                          ["q"], ["endpoints"], {"cse": True})
        # Only the sizes of the scene's SSVs are structure; their values are an input.
        sizes = [SSV_SIZES[type(s)] for s in scene_ssvs.values()]
        self.env_dim = int(sum(sizes))
        offsets = np.cumsum([0] + sizes)
        scene_index = {name: i for i, name in enumerate(scene_ssvs)}
        # Each scene SSV's kind and its slice of env.
        self.scene_slots = {name: (type(s).__name__, int(offsets[i]), int(offsets[i + 1]))
                            for i, (name, s) in enumerate(scene_ssvs.items())}
        index = {name: i for i, name in enumerate(self.capsules)}

        groups: dict[str | tuple[str, str], list[int]] = {}  # self, or (kind, scene SSV)
        for k, pair in enumerate(pairs):
            if pair.robot_capsule not in index:
                raise ProblemError(f'collision pair names robot capsule "{pair.robot_capsule}"; '
                                   f"capsules are: {sorted(index)}")
            if pair.other in index:
                kind = "self"
            elif pair.other in scene_ssvs:
                kind = type(scene_ssvs[pair.other]).__name__
            else:
                raise ProblemError(f'collision pair names "{pair.other}"; valid names are: '
                                   f"{sorted(index) + sorted(scene_ssvs)}")
            groups.setdefault(kind if kind == "self" else (kind, pair.other), []).append(k)

        q_m, env = ca.MX.sym("q", q.numel()), ca.MX.sym("env", self.env_dim)
        E = self.world_capsules(q_m)
        radius = {name: c.radius for name, c in self.capsules.items()}
        d_parts, groups_in, order = [], [], []
        for key, members in sorted(groups.items(), key=lambda kv: str(kv[0])):
            kind = key if isinstance(key, str) else key[0]
            ps = [pairs[k] for k in members]
            ia = [2 * index[p.robot_capsule] for p in ps]
            A, B = E[:, ia], E[:, [i + 1 for i in ia]]
            r = ca.DM([[radius[p.robot_capsule] for p in ps]])
            margin = ca.DM([[p.margin_m for p in ps]])
            if kind == "self":
                ja = [2 * index[p.other] for p in ps]
                other = ca.vertcat(E[:, ja], E[:, [j + 1 for j in ja]], ca.DM([[radius[p.other] for p in ps]]))
            else:
                other = ca.horzcat(*[env[int(offsets[scene_index[p.other]]):
                                         int(offsets[scene_index[p.other] + 1])] for p in ps])
            d, _ = _pair_function(kind).map(len(ps))(A, B, r, other, margin)
            d_parts.append(d.T)
            groups_in.append((kind, A, B, r, other, margin))
            order += members
        self._pair_order = [order.index(k) for k in range(len(pairs))]
        d_all = ca.vertcat(*d_parts)[self._pair_order] if order else ca.MX.zeros(0, 1)
        self.distances = ca.Function("ssv_distances", [q_m, env], [d_all], ["q", "env"], ["d"])
        self._penalty_inputs = (q_m, env, groups_in)

    def gated_distances(self, within_m: float) -> ca.Function:
        """``ssv_gated_distances: (q, env) -> (d, exact)``: each pair's distance where a
        cheap bound says it may be within ``within_m`` (exact = 1), elsewhere that bound, a
        lower bound of at least ``within_m`` (:func:`_gated_distances`). So every entry
        below ``within_m`` is exact, and when one is, the smallest entry is too."""
        q_m, env, groups = self._penalty_inputs
        if not groups:
            return ca.Function("ssv_gated_distances", [q_m, env], [ca.MX.zeros(0, 1), ca.MX.zeros(0, 1)],
                               ["q", "env"], ["d", "exact"])
        parts = [_gated_distances(kind, A.size2())(A, B, r, other, ca.DM.ones(1, A.size2()) * within_m)
                 for kind, A, B, r, other, _ in groups]
        d, exact = (ca.vertcat(*[p[k].T for p in parts])[self._pair_order] for k in (0, 1))
        return ca.Function("ssv_gated_distances", [q_m, env], [d, exact], ["q", "env"], ["d", "exact"])

    @functools.cached_property
    def penalty(self) -> ca.Function:
        """``collision_penalty: (q, env) ->`` Σ_pairs penalty(d), the pairs gated
        (:func:`_gated_penalties`). Built when first asked for: a model whose compiled
        step and stage terms come from the cache never needs it (0.1 s of SX work)."""
        q_m, env, groups = self._penalty_inputs
        parts = [gated_penalty(kind, A, B, r, other, margin) for kind, A, B, r, other, margin in groups]
        total = sum(parts[1:], parts[0]) if parts else ca.MX(0)
        return ca.Function("collision_penalty", [q_m, env], [total], ["q", "env"], ["penalty"])

    def capsule_distances(self, A: np.ndarray, B: np.ndarray, radii: np.ndarray, ssv: str,
                          env: np.ndarray) -> np.ndarray:
        """Signed distances [m] of n capsules (ends A, B: 3 × n; ``radii``: n) to the scene
        SSV named ``ssv``, its numbers read from the scene vector ``env``."""
        kind, lo, hi = self.scene_slots[ssv]
        n = A.shape[1]
        d, _ = _pair_function(kind).map(n)(A, B, np.reshape(radii, (1, n)),
                                           np.repeat(np.asarray(env)[lo:hi, None], n, axis=1),
                                           np.zeros((1, n)))
        return np.array(d).ravel()

    def pair_names(self) -> list[str]:
        return [f"{p.robot_capsule}-{p.other}" for p in self.pairs]

    def swept_penetration(self, capsule_names: list[str], ssv_names: list[str]) -> ca.Function:
        """``swept_penetration: (q, q_next, env) -> Σ min(0, d)²`` [m²] over the paths that
        the two ends and the middle of each named robot capsule take from q to q_next, each
        a capsule of that capsule's radius, against the named scene SSVs.

        A pose's own distances cannot see an obstacle crossed between steps, and inside an
        obstacle their gradient points along the path (in at the front, out at the back),
        so a descent pushes a reach through a thin obstacle rather than around it. Where a
        path crosses the obstacle's core, the nearest points of the two are on the common
        normal of path and core: the gradient points sideways."""
        unknown = [n for n in ssv_names if n not in self.scene_slots]
        if unknown:
            raise ProblemError(f"swept penetration: no scene SSV named {unknown}; scene SSVs are: "
                               f"{sorted(self.scene_slots)}")
        names = list(self.capsules)
        nq = self.world_capsules.size1_in(0)
        q, q_next, env = ca.MX.sym("q", nq), ca.MX.sym("q_next", nq), ca.MX.sym("env", self.env_dim)
        E0, E1 = self.world_capsules(q), self.world_capsules(q_next)
        starts, ends, radii = [], [], []
        for name in capsule_names:
            i = 2 * names.index(name)
            for w in (0.0, 0.5, 1.0):  # the ends and the middle
                starts.append((1 - w) * E0[:, i] + w * E0[:, i + 1])
                ends.append((1 - w) * E1[:, i] + w * E1[:, i + 1])
                radii.append(self.capsules[name].radius)
        total = ca.MX(0)
        for ssv in ssv_names:
            kind, lo, hi = self.scene_slots[ssv]
            n = len(starts)
            d, _ = _pair_function(kind).map(n)(ca.horzcat(*starts), ca.horzcat(*ends), ca.DM([radii]),
                                               ca.repmat(env[lo:hi], 1, n), ca.DM.zeros(1, n))
            total += ca.sumsqr(ca.fmin(d, 0))
        return ca.Function("swept_penetration", [q, q_next, env], [total], ["q", "q_next", "env"],
                           ["penetration"])
