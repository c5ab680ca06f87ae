"""Studies built on the solvers.

Branches of steady states (:mod:`.branches`), their stability
(:mod:`.stability`), parameter sweeps (:mod:`.sweeps`).
"""

from .branches import (
    PARAMETERS,
    Branch,
    Crossing,
    Fold,
    Onset,
    branch,
    ramp,
    reachable_states,
    states_at,
)
from .stability import linear_stability, nonlinear_growth_rate, point_stability, state_stability
from .sweeps import SerialExecutor, SweepResult, grid, read_sweep, sweep

__all__ = ["ramp", "reachable_states", "linear_stability", "nonlinear_growth_rate",
           "state_stability", "point_stability", "branch", "states_at", "Branch", "Fold",
           "Crossing", "Onset", "PARAMETERS", "sweep", "SweepResult", "read_sweep", "grid", "SerialExecutor"]
