"""Branches of steady states: continuation through folds, turns, onset, results, resumable journals, ramps.

:func:`branch` (in :mod:`.branch`) traces a branch; the continuation engine is
in :mod:`.continuation`, the refinement of folds and extrema in :mod:`.turns`,
the crossings of zero by the leading rate (Hopf points) in :mod:`.crossings`
and the ranges of one verdict in :mod:`.ranges`, the result objects in
:mod:`.results`, what happens to each point found in :mod:`.recorder`, the
resumable file in :mod:`.journal` and its table in :mod:`.tables`;
quasi-static ramps of the transient solver (hysteresis) in :mod:`.hysteresis`.
"""

from .branch import PARAMETERS, branch, states_at
from .hysteresis import ramp, reachable_states
from .results import Branch, Crossing, Fold, Onset

__all__ = ["branch", "states_at", "PARAMETERS", "Branch", "Fold", "Crossing", "Onset", "ramp",
           "reachable_states"]
