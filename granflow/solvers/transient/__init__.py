"""granflow's finite-volume transient solver (FiPy mesh, the balances as terms, two engines).

The time-dependent momentum and fluctuation-energy equations are discretised
on a FiPy ``Grid1D`` over the gap [0, h] (fine and uniform at the moving wall
and around the interface, geometric in the deep bed, :mod:`.mesh`; how fine
and how a fine mesh is reached, :mod:`.resolution`), with u and ln T as
unknowns. Each cell uses the fast-flow closures where nu < nu_E and
the bed equations where nu >= nu_E, blended in the cell that contains the
crossing, so delta is an outcome. The equations, the switch, the flux that is
conserved across it (the energy flux, equal to (13)/(25) at the interface)
and the boundary conditions are documented in :mod:`.model`, the sub-cell
interface in :mod:`.interface`, the discrete helpers in :mod:`.discrete`; the
steppers in :mod:`.stepping`; the entry point is :func:`solve_transient`, its
options :class:`granflow.solvers.options.TransientOptions`.

The balances as terms, and the two engines
------------------------------------------
Each balance is a short list of term objects (:mod:`.terms`): the face fluxes
(:class:`~.momentum_terms.StressFlux`, :class:`~.energy_terms.EnergyFlux`),
the cell sources (:class:`~.energy_terms.Production`,
:class:`~.energy_terms.Dissipation`, :class:`~.energy_terms.BedSink`,
:class:`~.momentum_terms.BodyForce`) and the boundary terms
(:class:`~.momentum_terms.WallSlip`, the Robin form of (11);
:class:`~.energy_terms.WallEnergySupply`, (12); the fixed wall,
:class:`~.momentum_terms.FixedWallVelocity` and
:class:`~.energy_terms.FixedWallTemperature` under the bed,
:class:`~.momentum_terms.FixedWallSlip` and :class:`~.energy_terms.FixedWallSupply`
where the fast flow reaches it in a thin gap). The model variants are terms
too: :class:`~.energy_terms.KineticBedSink` (``bed_energy="kinetic"``),
:class:`~.energy_terms.CurvilinearDivergence` with the curvilinear shear rate
in the stress and wall terms (``shear_rate="curvilinear"``), and the
centrifugal pressure as a third unknown per cell (``pressure="centrifugal"``,
:meth:`TransientModel.set_pressure`); both engines carry every variant and
the thin gap. Each term assembles itself for NumPy and as real FiPy terms
(``DiffusionTerm`` with face coefficients from the closures at the faces,
convection and diffusion terms for the face fluxes' dependence on the other
unknowns, sources, constraints and boundary fluxes), and the two assemblies
agree to round-off (``tests/test_terms.py``). Two engines step them:

* ``engine="numpy"`` (default): implicit pseudo steps solved by Newton with
  the coloured finite-difference Jacobian of the NumPy residual
  (:mod:`.stepping`, :mod:`.coloured_jacobian`), about 0.2 ms per residual and
  0.1-0.2 s per solve from
  rest for the paper's cases.
* ``engine="fipy"``: the FiPy equations of all balances swept together,
  coupled, by FiPy's LU solver (:mod:`.fipy_engine`; the terms' derivatives
  as FiPy terms, :mod:`.fipy_linear`; one matrix per sweep, :mod:`.fipy_system`
  and :mod:`.fipy_shim`), with the same stopping rule and the same switch at
  nu_E; about the NumPy engine's time (validation/bench_transient.py measures
  both), it carries terms written in FiPy form alone (``examples/add_a_term.py``).

granflow sets nothing in FiPy's environment: FiPy picks its solver suite as
it documents (a user's ``FIPY_SOLVERS`` first).

Public names
------------
solve_transient
    Steady state by pseudo-transient continuation (``mode="pseudo"``) or by
    time-accurate physical stepping followed by continuation (``"physical"``).
TransientModel
    The discretised physics: ``residual(state)``, ``mass(state)`` (physical
    mass, d(state)/dt = residual/mass), ``run(t_end, state0, dt0)`` for
    physical-time evolution, ``profiles``, ``interface_flux``; its balances
    ``momentum`` and ``energy`` (tuples of :class:`Term`).
Term
    Base of the terms; subclass it to add a term (``terms=`` of
    :func:`solve_transient`).
FipyAssembly
    The balances as FiPy equations on the model's mesh.
jacobian
    Sparse finite-difference Jacobian of ``TransientModel.residual`` (coloured).
"""

from ..options import BOTTOM_CONDITIONS, ENGINES, MODES, TransientOptions
from . import stepping
from .coloured_jacobian import jacobian
from .energy_terms import (
                           BedSink,
                           CurvilinearDivergence,
                           Dissipation,
                           EnergyFlux,
                           FixedWallSupply,
                           FixedWallTemperature,
                           KineticBedSink,
                           Production,
                           WallEnergySupply,
)
from .evaluation import Evaluation
from .fipy_engine import fipy_pseudo_transient
from .fipy_terms import FipyAssembly
from .mesh import TransientMesh, build_mesh, default_mesh
from .model import TransientModel, default_terms
from .momentum_terms import BodyForce, FixedWallSlip, FixedWallVelocity, StressFlux, WallSlip
from .solve import solve_transient
from .stepping import integrate, pseudo_transient
from .terms import Term

__all__ = ["solve_transient", "TransientModel", "TransientMesh", "TransientOptions", "Evaluation",
           "build_mesh", "default_mesh", "jacobian", "integrate", "pseudo_transient", "stepping",
           "fipy_pseudo_transient", "FipyAssembly", "Term", "default_terms", "StressFlux",
           "WallSlip", "FixedWallVelocity", "BodyForce", "EnergyFlux", "WallEnergySupply",
           "FixedWallTemperature", "Production", "Dissipation", "BedSink", "FixedWallSlip",
           "FixedWallSupply", "KineticBedSink", "CurvilinearDivergence",
           "MODES", "ENGINES", "BOTTOM_CONDITIONS"]
