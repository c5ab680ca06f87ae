"""The paper's method, the reference: the fast flow as a boundary-value problem matched to the analytic bed.

:func:`solve_bvp` (in :mod:`.solve`) is the entry point. The fast layer's
equations are in :mod:`.fast_layer`, the boundary conditions and unknowns of
the collocation problem in :mod:`.problem`, the bed below it (analytic, or a
second region where no closed form exists) in :mod:`.bed` and
:mod:`.bed_profiles` (also the state without fast flow and the onset
velocity), the initial guesses in :mod:`.guess`, the searches in δ and S in
:mod:`.search`, and the assembly of the :class:`~granflow.SteadyState` in
:mod:`.result`.
"""

from .bed_profiles import no_fast_flow_state, onset_velocity
from .solve import solve_bvp

__all__ = ["solve_bvp", "onset_velocity", "no_fast_flow_state"]
