"""The flat module path of earlier versions, kept for problem files written for it; new code
imports the cost terms from :mod:`casadi_reachgrasp` or :mod:`casadi_reachgrasp.reach`."""

from .reach.costs import (
                          Collision,
                          CostTerm,
                          ExactTarget,
                          FinalHandVelocity,
                          JointLimits,
                          JointRange,
                          PathLength,
                          StanceStep,
                          SweptCollision,
)

__all__ = ["Collision", "CostTerm", "ExactTarget", "FinalHandVelocity", "JointLimits", "JointRange",
           "PathLength", "StanceStep", "SweptCollision"]
