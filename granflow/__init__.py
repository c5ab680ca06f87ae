"""granflow: dense, inhomogeneous granular shear flows with extended kinetic theory.

Quick use::

    >>> import granflow
    >>> res = granflow.solve(granflow.Annular(h=50, V=2.5), method="bvp")
    >>> print(res.delta, res.S)  # doctest: +SKIP
    >>> flow = granflow.solve(granflow.Inclined(theta=24, H=20))   # theta in degrees
    >>> print(flow.summary()["froude"])  # doctest: +SKIP
"""

from .physics.material import (
    ANNULAR_PAPER,
    B_RICHMAN_LIKELY,
    B_RICHMAN_PRINTED,
    CITATION,
    PLANAR_PAPER,
    Material,
    ModelOptions,
)
from .scenes import Annular, Inclined, Planar, Scene, Units
from .solvers import METHODS, BVPOptions, SteadyState, TransientOptions, solve, solve_bvp
from .solvers.bvp.bed_profiles import onset_velocity
from .studies import Branch, branch, point_stability, state_stability, states_at, sweep

#: The version of granflow; pyproject.toml reads it from here (its one source).
__version__ = "0.2.0"

_LAZY = {"solve_transient": ("granflow.solvers.transient", "solve_transient"),
         "TransientModel": ("granflow.solvers.transient", "TransientModel")}


def __getattr__(name):
    # The transient solver imports FiPy (about 1 s): load it on first use only.
    if name in _LAZY:
        import importlib
        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'granflow' has no attribute {name!r}")

__all__ = ["Material", "ModelOptions", "PLANAR_PAPER", "ANNULAR_PAPER", "B_RICHMAN_LIKELY",
           "B_RICHMAN_PRINTED", "CITATION", "Scene", "Units", "Planar", "Annular", "Inclined", "solve",
           "solve_bvp", "SteadyState", "METHODS", "BVPOptions", "TransientOptions", "onset_velocity",
           "solve_transient",
           "TransientModel", "branch", "Branch", "states_at", "point_stability",
           "state_stability", "sweep", "__version__"]
