"""The balances of the finite-volume model, each written once as a list of terms.

The two balances of :class:`~.model.TransientModel` -- momentum for u, energy
for phi = ln T -- are tuples of term objects. A term states one piece of the
physics, with the closure of :mod:`granflow.physics` it uses and where it
acts: a face flux (the stress, the energy flux), a cell source (production,
dissipation, the bed sink, a body force) or a boundary condition (the slip
(11) as a Robin condition, the wall flux (12), the fixed wall). Each term
assembles itself two ways, from the same closures:

* **NumPy** (:meth:`Term.numpy`): it adds its face fluxes or its cell
  sources to the arrays of a :class:`~.assembly.NumpyAssembly`. The residual
  of the Newton engine is the sum of the terms, vectorised (about 0.3 ms for
  two hundred cells).
* **FiPy** (:meth:`Term.fipy` once, :meth:`Term.refresh` at every sweep):
  it returns real FiPy terms -- ``DiffusionTerm`` with face coefficients
  computed from the closures at the faces, sources, boundary conditions by
  constraints or by the flux through the boundary face -- whose
  coefficients it recomputes from the current state of a
  :class:`~.fipy_terms.FipyAssembly`. In ``refresh`` a term also states the
  derivatives its FiPy form does not carry (the stress flux's in ln T, a
  source's through the stress, a wall's in both cells next to it:
  :meth:`~.fipy_terms.FipyAssembly.add_flux_derivatives`,
  :meth:`~.fipy_terms.FipyAssembly.add_source_derivatives`), which the
  assembly writes as FiPy terms too (:mod:`.fipy_linear`), so that the FiPy
  engine's coupled sweep is a Newton step; a term that states none is
  lagged by a step (Picard), and still converges to the same state.

The two assemblies share the physics (the closures, the boundary objects of
the scene, the switch at nu_E of :mod:`.interface`), not the discretisation:
face interpolation, face gradients, cell sizes and the divergence are NumPy
arithmetic in one and the FiPy terms' (the FiPy mesh's geometry, the terms'
face fluxes) in the other, so comparing their residuals checks each term's
discretisation (``tests/test_terms.py``).

Boundary conditions follow FiPy's model: a *constraint* (a value of u or a
gradient of phi on a boundary face, :attr:`Term.constraint`) is applied by
the flux terms on that face; a *boundary flux* (the slip, the wall supply)
is a term of its own.

Adding a term
-------------
Subclass :class:`Term`, set :attr:`~Term.balance` and write :meth:`Term.fipy`
(and :meth:`Term.refresh` if its coefficients depend on the state): the FiPy
engine (``engine="fipy"``) then carries it. Writing :meth:`Term.numpy` as
well lets the NumPy engine carry it too; a term without it is refused by the
NumPy engine. ``examples/add_a_term.py`` adds a side-wall energy sink this way.
"""

from __future__ import annotations

__all__ = ["Term", "BALANCES", "split_terms"]

#: The balances of the model, in the order they are assembled.
BALANCES = ("momentum", "energy")


class Term:
    """One term of a balance of the finite-volume model.

    Attributes
    ----------
    balance : {"momentum", "energy"}
        The balance the term belongs to (its variable is u or phi = ln T).
    name : str
        What the term is, for messages.
    constraint : tuple or None
        For a boundary condition applied as a constraint: ``(kind, face,
        value)`` with kind ``"value"`` (of the variable) or ``"gradient"``
        (its derivative in y), face ``"bottom"`` or ``"top"``; None otherwise.
    """

    balance: str = "energy"
    name: str = "term"
    constraint: tuple | None = None

    # -- NumPy ------------------------------------------------------------------
    def numpy(self, a) -> None:
        """Add the term to the NumPy assembly ``a`` (its face fluxes or cell sources)."""
        raise TypeError(f"the term {self.name!r} has no NumPy assembly: only engine='fipy' "
                        "carries it")

    @property
    def has_numpy(self) -> bool:
        """Whether the term can be assembled by NumPy (the Newton engine)."""
        return type(self).numpy is not Term.numpy

    # -- FiPy -------------------------------------------------------------------
    def fipy(self, f):
        """The term in FiPy form on the assembly ``f`` (built once), or None.

        Returns a FiPy term, a cell variable (a source, per unit volume), a
        sum of them or a tuple of them (whose sources and
        ``ImplicitSourceTerm`` parts the assembly merges with the other
        terms'); a constraint is applied to the variable here instead.
        """
        return None

    @property
    def has_fipy(self) -> bool:
        """Whether the term has a FiPy form (the FiPy engine refuses a term without one)."""
        return type(self).fipy is not Term.fipy

    def refresh(self, f) -> None:
        """Recompute the FiPy coefficients from the current FiPy variables (default: none).

        A term may also state the derivatives its FiPy form does not carry
        (:meth:`~.fipy_terms.FipyAssembly.add_flux_derivatives`,
        :meth:`~.fipy_terms.FipyAssembly.add_source_derivatives`); without
        them it is lagged by a sweep.
        """

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def split_terms(terms) -> dict[str, tuple[Term, ...]]:
    """Terms grouped by balance, in their order; a ValueError for anything else."""
    out = {b: [] for b in BALANCES}
    for t in terms:
        if not isinstance(t, Term):
            raise ValueError(f"terms must be granflow Term objects, got {type(t).__name__}")
        if t.balance not in out:
            raise ValueError(f"term {t.name!r}: balance = {t.balance!r} is not allowed: choose "
                             f"one of {BALANCES}")
        out[t.balance].append(t)
    return {b: tuple(v) for b, v in out.items()}
