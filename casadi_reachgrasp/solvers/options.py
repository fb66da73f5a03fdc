"""Each solver's options: frozen dataclasses, checked when they are built.

The registry (:mod:`.registry`) makes them from a solver's name and keyword
options, so that a name or an option is checked in one place; each field's
meaning is in its ``metadata["help"]`` (``reachgrasp solve --help`` and the docs
read it).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import is_integer, is_number, require

STEP_TOL = 1e-4  # RPROP stops when every step Δ is below this [task units]

# The final attractor sets the final pose, on which the stiff terms act (the exact
# target's weight 1e5, the map's pull): the cost's curvature along it is 10³–10⁵ times
# that along the others. IPOPT's L-BFGS starts from a multiple of the identity and then
# backtracks 10–15 times per early iteration; with the final attractor seen in units of
# this scale, six of seven reference runs took 31–67 % fewer evaluations, the seventh 15 %
# more (basket placement 2, which ends at 0.448 against 0.486); the costs end within 1.1 %.
FINAL_ATTRACTOR_SCALE = 0.003


def _positive(name: str, value) -> None:
    require(is_number(value) and value > 0, f"{name} must be a positive number; got {value!r}")


def _iterations(name: str, value) -> None:
    require(is_integer(value) and value >= 1, f"{name} must be an integer ≥ 1; got {value!r}")


@dataclass(frozen=True)
class RpropOptions:
    """iRprop+ (Igel & Hüsken 2000): per coordinate, the step Δ grows by η⁺ while the
    gradient keeps its sign and shrinks by η⁻ when it flips. It stops when every
    Δ < ``step_tol``, when the best cost improved by less than ``cost_rtol`` over
    ``window`` iterations, or at ``max_iter``."""

    # 200: with the joints' accelerations priced, descents take longer (at 100 some ended unconverged).
    max_iter: int = field(default=200, metadata={"help": "iteration cap, ≥ 1"})
    initial_step: float | np.ndarray = field(default=0.02, metadata={
        "help": "the first step Δ₀ [task units: m, rad]; an array of the decision's shape gives "
                "one per coordinate (a warm start's carried steps)"})
    step_tol: float = field(default=STEP_TOL, metadata={"help": "stop when every Δ is below this"})
    cost_rtol: float = field(default=1e-2, metadata={
        "help": "stop when the best cost improved by less than this (relative) over `window`"})
    window: int = field(default=10, metadata={"help": "iterations of the stall rule, ≥ 1"})
    eta_plus: float = field(default=1.2, metadata={"help": "growth of Δ while the sign holds, > 1"})
    eta_minus: float = field(default=0.5, metadata={"help": "shrink of Δ on a sign flip, in (0, 1)"})
    max_step: float = field(default=0.1, metadata={"help": "the largest Δ [task units]"})

    def __post_init__(self) -> None:
        _iterations("max_iter", self.max_iter)
        _iterations("window", self.window)
        for name in ("step_tol", "max_step", "cost_rtol"):
            _positive(name, getattr(self, name))
        step = self.initial_step
        if isinstance(step, np.ndarray):
            require(np.isfinite(step).all() and (step > 0).all(),
                    "initial_step must be a positive number or a positive array of x's shape; "
                    "got an array with entries ≤ 0 or not finite")
        else:
            _positive("initial_step", step)
        require(is_number(self.eta_plus) and self.eta_plus > 1, f"eta_plus must be > 1; got {self.eta_plus!r}")
        require(is_number(self.eta_minus) and 0 < self.eta_minus < 1,
                f"eta_minus must lie in (0, 1); got {self.eta_minus!r}")


@dataclass(frozen=True)
class IpoptOptions:
    """IPOPT through ``casadi.nlpsol`` with a limited-memory Hessian. It also stops on
    RPROP's stall rule (``cost_rtol`` over ``window``) and returns the best iterate."""

    max_iter: int = field(default=200, metadata={"help": "IPOPT's iteration cap, ≥ 1"})
    tol: float = field(default=1e-4, metadata={"help": "IPOPT's tol (dual infeasibility)"})
    obj_change_rtol: float = field(default=1e-3, metadata={
        "help": "IPOPT's acceptable exit: the objective changed by less than this for 10 iterations"})
    cost_rtol: float = field(default=1e-3, metadata={"help": "the stall rule's relative improvement"})
    window: int = field(default=10, metadata={"help": "the stall rule's iterations, ≥ 1"})
    hard_collisions: bool = field(default=False, metadata={
        "help": "every SSV distance at every step ≥ 0 as a hard constraint (uncompiled graph)"})
    hard_map: bool = field(default=False, metadata={
        "help": "the final hand within the map term's tolerance of its nearest grasp, as a hard "
                "constraint (uncompiled graph, a problem with a task map)"})
    print_level: int = field(default=0, metadata={"help": "IPOPT's print_level"})
    trust_box: tuple[float, float] = field(default=(0.5, 1.5), metadata={
        "help": "bounds of the attractors around the initial ones: ± (metres, radians)"})
    final_attractor_scale: float = field(default=FINAL_ATTRACTOR_SCALE, metadata={
        "help": "IPOPT sees the final attractor's coordinates divided by this"})
    options: Mapping | None = field(default=None, metadata={"help": "passed to nlpsol as they are"})

    def __post_init__(self) -> None:
        _iterations("max_iter", self.max_iter)
        _iterations("window", self.window)
        _positive("cost_rtol", self.cost_rtol)
        _positive("final_attractor_scale", self.final_attractor_scale)
