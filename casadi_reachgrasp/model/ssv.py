"""Swept-sphere volumes (SSVs) and their distances, in CasADi (docs/design.md §5).

An SSV is a core (point, segment or rectangle) swept by a sphere of radius r:

- ``Sphere``: point-swept sphere;
- ``Capsule``: line-swept sphere (robot segments, sticks, handle links);
- ``Rss``: rectangle-swept sphere (table tops, box-like bodies).

The distance between two SSVs is the distance between their cores minus both
radii; it is negative when they overlap. The functions work on casadi SX/MX
and on plain numbers alike (``casadi.if_else`` keeps them branch-free).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

_EPS = 1e-12


@dataclass(frozen=True)
class Sphere:
    """Point-swept sphere: centre [m], radius [m]."""

    center: np.ndarray
    radius: float


@dataclass(frozen=True)
class Capsule:
    """Line-swept sphere: segment a–b [m], radius [m]."""

    a: np.ndarray
    b: np.ndarray
    radius: float


@dataclass(frozen=True)
class Rss:
    """Rectangle-swept sphere: centre + s·half_u·u + t·half_v·v for s, t ∈ [−1, 1].

    ``u`` and ``v`` are orthonormal edge directions; ``half_u``, ``half_v`` the
    half edge lengths [m]; ``radius`` [m].
    """

    center: np.ndarray
    u: np.ndarray
    v: np.ndarray
    half_u: float
    half_v: float
    radius: float

    def corners(self) -> list[np.ndarray]:
        c, du, dv = np.asarray(self.center), self.half_u * np.asarray(self.u), self.half_v * np.asarray(self.v)
        return [c - du - dv, c + du - dv, c + du + dv, c - du + dv]


SSV = Sphere | Capsule | Rss


# Length of each kind's parameter vector (:func:`ssv_values`).
SSV_SIZES = {Sphere: 4, Capsule: 7, Rss: 12}


def ssv_values(ssv: SSV) -> np.ndarray:
    """The SSV as a flat vector: a sphere (centre, r), a capsule (a, b, r), a
    rectangle (centre, u, v, half_u, half_v, r). A compiled graph takes the scene
    as this vector, so moving an object changes an input, not the graph."""
    if isinstance(ssv, Sphere):
        parts = [ssv.center, [ssv.radius]]
    elif isinstance(ssv, Capsule):
        parts = [ssv.a, ssv.b, [ssv.radius]]
    elif isinstance(ssv, Rss):
        parts = [ssv.center, ssv.u, ssv.v, [ssv.half_u, ssv.half_v, ssv.radius]]
    else:
        raise TypeError(f"unsupported SSV {type(ssv).__name__}; use Sphere, Capsule or Rss")
    return np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts])


def symbolic_ssv(kind: type, p) -> SSV:
    """An SSV of ``kind`` whose fields are the entries of ``p`` (casadi, the layout
    of :func:`ssv_values`)."""
    if kind is Sphere:
        return Sphere(p[0:3], p[3])
    if kind is Capsule:
        return Capsule(p[0:3], p[3:6], p[6])
    if kind is Rss:
        return Rss(p[0:3], p[3:6], p[6:9], p[9], p[10], p[11])
    raise TypeError(f"unsupported SSV {kind.__name__}; use Sphere, Capsule or Rss")


def _col(x):
    """A casadi column: symbolic fields stay symbolic, numbers become DM."""
    return x if isinstance(x, (ca.SX, ca.MX)) else ca.DM(x)


def _clamp01(s):
    return ca.fmin(ca.fmax(s, 0.0), 1.0)


def _norm(v):
    # sqrt(0) has an infinite derivative; the tiny offset keeps touching cores differentiable.
    return ca.sqrt(ca.dot(v, v) + _EPS)


def point_segment_distance(p, a, b):
    """Distance from point p to segment a–b."""
    ab = b - a
    s = _clamp01(ca.dot(p - a, ab) / (ca.dot(ab, ab) + _EPS))
    return _norm(p - (a + s * ab))


def segment_segment_distance(p1, q1, p2, q2):
    """Distance between segments p1–q1 and p2–q2 (closest points, clamped; Ericson 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = ca.dot(d1, d1), ca.dot(d2, d2), ca.dot(d2, r)
    c, b = ca.dot(d1, r), ca.dot(d1, d2)
    denom = a * e - b * b
    # Parallel segments: any s works; s = 0 keeps the formula smooth.
    s = ca.if_else(denom > 1e-12 * a * e, _clamp01((b * f - c * e) / (denom + _EPS)), 0.0)
    t = (b * s + f) / (e + _EPS)
    s = ca.if_else(t < 0, _clamp01(-c / (a + _EPS)), ca.if_else(t > 1, _clamp01((b - c) / (a + _EPS)), s))
    t = _clamp01(t)
    return _norm((p1 + s * d1) - (p2 + t * d2))


def point_rectangle_distance(p, rect: Rss):
    """Distance from point p to the rectangle core of ``rect``."""
    c, u, v = _col(rect.center), _col(rect.u), _col(rect.v)
    d = p - c
    su = ca.fmin(ca.fmax(ca.dot(d, u), -rect.half_u), rect.half_u)
    sv = ca.fmin(ca.fmax(ca.dot(d, v), -rect.half_v), rect.half_v)
    return _norm(d - su * u - sv * v)


def segment_rectangle_distance(a, b, rect: Rss):
    """Distance between segment a–b and the rectangle core of ``rect``.

    The minimum over the segment's end points against the rectangle and the
    segment against the four edges; zero when the segment pierces the rectangle.
    """
    c, u, v = _col(rect.center), _col(rect.u), _col(rect.v)
    du, dv = rect.half_u * u, rect.half_v * v
    corners = [c - du - dv, c + du - dv, c + du + dv, c - du + dv]
    candidates = [point_rectangle_distance(a, rect), point_rectangle_distance(b, rect)]
    for i in range(4):
        candidates.append(segment_segment_distance(a, b, corners[i], corners[(i + 1) % 4]))
    d = candidates[0]
    for other in candidates[1:]:
        d = ca.fmin(d, other)
    # Piercing: the end points lie on opposite sides and the crossing is inside.
    n = ca.cross(u, v)
    ha, hb = ca.dot(a - c, n), ca.dot(b - c, n)
    s = ha / (ha - hb + _EPS)
    x = a + s * (b - a) - c
    inside = ca.logic_and(ca.fabs(ca.dot(x, u)) <= rect.half_u, ca.fabs(ca.dot(x, v)) <= rect.half_v)
    pierces = ca.logic_and(ha * hb < 0, inside)
    return ca.if_else(pierces, 0.0, d)


def capsule_distance(a, b, radius: float, other) -> ca.SX:
    """Signed distance between a capsule (a–b, radius) and a scene SSV ``other``."""
    if isinstance(other, Capsule):
        core = segment_segment_distance(a, b, _col(other.a), _col(other.b))
    elif isinstance(other, Rss):
        core = segment_rectangle_distance(a, b, other)
    elif isinstance(other, Sphere):
        core = point_segment_distance(_col(other.center), a, b)
    else:
        raise TypeError(f"unsupported SSV {type(other).__name__}; use Sphere, Capsule or Rss")
    return core - radius - other.radius


def proximity_penalty(d, margin_m: float):
    """0 for d ≥ d_B, (d_B − d)² below, continued linearly (C¹) for d < 0."""
    inside = (margin_m - ca.fmin(d, margin_m)) ** 2
    linear = margin_m ** 2 - 2.0 * margin_m * d
    return ca.if_else(d < 0, linear, inside)
