"""The flat module path of earlier versions, kept for problem files written for it; new code
imports :class:`MapTarget` from :mod:`casadi_reachgrasp.reach`."""

from .reach.map_cost import MapTarget

__all__ = ["MapTarget"]
