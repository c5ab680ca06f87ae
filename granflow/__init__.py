"""granflow: dense, inhomogeneous granular shear flows with extended kinetic theory.

Quick use::

    import granflow
    res = granflow.solve(granflow.Annular(h=50, V=2.5), method="bvp")
    print(res.delta, res.S)
"""

from .physics.material import (ANNULAR_PAPER, B_RICHMAN_LIKELY, B_RICHMAN_PRINTED, CITATION,
                               PLANAR_PAPER, Material, ModelOptions)
from .scenes import Annular, Planar, Scene, Units
from .solvers import METHODS, SteadyState, solve, solve_bvp
from .solvers.bed_profiles import onset_velocity

__version__ = "0.1.0"

__all__ = ["Material", "ModelOptions", "PLANAR_PAPER", "ANNULAR_PAPER", "B_RICHMAN_LIKELY",
           "B_RICHMAN_PRINTED", "CITATION", "Scene", "Units", "Planar", "Annular", "solve",
           "solve_bvp", "SteadyState", "METHODS", "onset_velocity", "__version__"]
