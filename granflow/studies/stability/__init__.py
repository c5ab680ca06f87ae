"""Linear stability of steady states: verdicts by the sharp-interface or the finite-volume model.

:func:`point_stability` and :func:`state_stability` (in :mod:`.verdicts`) give
a verdict; the generalised eigenproblem and its result are in :mod:`.linear`,
the finite-volume state matched to a BVP state in :mod:`.fv_states`.
"""

from .linear import StabilityResult
from .verdicts import linear_stability, nonlinear_growth_rate, point_stability, state_stability

__all__ = ["point_stability", "state_stability", "linear_stability", "nonlinear_growth_rate",
           "StabilityResult"]
