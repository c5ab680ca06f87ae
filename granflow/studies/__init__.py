"""Studies built on the solvers: branches of steady states and parameter sweeps."""

from .stability import linear_stability, nonlinear_growth_rate, state_stability
from .hysteresis import ramp, reachable_states
from .branch import (PARAMETERS, Branch, Fold, Onset, branch, point_stability,
                     states_at)
from .sweep import SerialExecutor, SweepResult, grid, read_sweep, sweep

__all__ = ["ramp", "reachable_states", "linear_stability", "nonlinear_growth_rate", "state_stability", "branch", "states_at", "point_stability", "Branch", "Fold", "Onset", "PARAMETERS",
           "sweep", "SweepResult",
           "read_sweep", "grid", "SerialExecutor"]
