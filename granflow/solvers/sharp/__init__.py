"""The sharp-interface model: a reference for growth rates, independent of the switch.

The finite-volume model's continuum, with the bed and the fast flow as two
domains joined at the interface y_I(t) (where nu = nu_E), discretised by
Chebyshev collocation and linearised about the BVP's steady state.
"""

from .grid import Layout, build_layout, chebyshev
from .model import SharpModel
from .stability import SharpStabilityResult, linearise, sharp_stability
from .steady import initial_state, newton, wall_values

__all__ = ["Layout", "build_layout", "chebyshev", "SharpModel", "initial_state", "newton",
           "wall_values", "SharpStabilityResult", "linearise", "sharp_stability"]
