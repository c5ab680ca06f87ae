"""granflow's finite-volume transient solver (FiPy mesh, implicit steps, Newton).

The time-dependent momentum and fluctuation-energy equations are discretised
on a FiPy ``Grid1D`` over the whole gap [0, h] (fine and uniform at the
moving wall and around the interface, geometric in the deep bed), with u and
ln T as unknowns. Each cell uses the fast-flow closures where nu < nu_E and
the bed equations where nu >= nu_E, blended in the cell that contains the
crossing, so delta is an outcome. The equations, the switch, the flux that is
conserved across it (the energy flux, equal to (13)/(25) at the interface)
and the boundary conditions are documented in :mod:`.model`, the sub-cell
interface in :mod:`.interface`, the discrete helpers in :mod:`.discrete`; the
steppers in :mod:`.stepping`; the entry point is :func:`solve_transient`, its
options :class:`granflow.solvers.options.TransientOptions`.

How FiPy is used, and why the Newton solve is our own
-----------------------------------------------------
FiPy provides the mesh and its geometry (cell centres, faces, volumes) and
the finite-volume assembly: :mod:`.fipy_terms` writes the two balances with
``DiffusionTerm`` (face coefficients), boundary fluxes and sources, and the
tests check that FiPy's ``justResidualVector`` equals the model's residual to
round-off. The nonlinear solve does not use FiPy sweeps: evaluating the FiPy
terms costs far more per residual than the vectorised NumPy residual (the
benchmark validation/bench_transient.py measures both), a Newton step needs some fifteen
residuals for its coloured finite-difference Jacobian, and sweeps would lag
coefficients that vary by fifteen decades instead of converging
quadratically. The benchmark reports the solve times, as ratios to the BVP.

FiPy is imported with ``FIPY_SOLVERS=scipy`` unless the environment already
chooses a solver suite.

Public names
------------
solve_transient
    Steady state by pseudo-transient continuation (``mode="pseudo"``) or by
    time-accurate physical stepping followed by continuation (``"physical"``).
TransientModel
    The discretised physics: ``residual(state)``, ``mass(state)`` (physical
    mass, d(state)/dt = residual/mass), ``run(t_end, state0, dt0)`` for
    physical-time evolution, ``profiles``, ``interface_flux``.
jacobian
    Sparse finite-difference Jacobian of ``TransientModel.residual`` (coloured).
"""

from ..options import BOTTOM_CONDITIONS, MODES, TransientOptions
from . import stepping
from .evaluation import Evaluation
from .mesh import TransientMesh, build_mesh, default_mesh
from .model import TransientModel
from .solve import solve_transient
from .stepping import integrate, jacobian, pseudo_transient

__all__ = ["solve_transient", "TransientModel", "TransientMesh", "TransientOptions", "Evaluation",
           "build_mesh", "default_mesh", "jacobian", "integrate", "pseudo_transient", "stepping",
           "MODES", "BOTTOM_CONDITIONS"]
