"""Studies built on the solvers: branches of steady states, their stability, parameter sweeps."""

from .stability import linear_stability, nonlinear_growth_rate, point_stability, state_stability
from .hysteresis import ramp, reachable_states
from .results import Branch, Fold, Onset
from .branch import PARAMETERS, branch, states_at
from .sweep import SerialExecutor, SweepResult, grid, read_sweep, sweep

__all__ = ["ramp", "reachable_states", "linear_stability", "nonlinear_growth_rate",
           "state_stability", "point_stability", "branch", "states_at", "Branch", "Fold",
           "Onset", "PARAMETERS", "sweep", "SweepResult", "read_sweep", "grid", "SerialExecutor"]
