"""Options of the solvers: validated, frozen dataclasses, one per method.

Each class is the single table of its method's options: the names (its
fields), the defaults (the field defaults, :meth:`SolverOptions.defaults`),
the allowed ranges (``RANGES``) and choices (``CHOICES``). The solvers build
them from their keyword arguments with :meth:`SolverOptions.from_kwargs`, and
the command line derives its flags' help from them.

This module imports no FiPy, so the table of methods can name the transient
solver's options without loading it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from ..physics.material import Range
from ..scenes.boundaries import DRIVES, S_RANGE, THERMAL_CONDITIONS

__all__ = ["SolverOptions", "BVPOptions", "TransientOptions", "MODES", "ENGINES",
           "BOTTOM_CONDITIONS", "DEFAULT_DX_FINE", "DEFAULT_GROWTH"]

#: Time-stepping modes of the transient solver.
MODES = ("pseudo", "physical")
#: Engines of the transient solver: the NumPy Newton steps, or FiPy's sweeps of the FiPy terms.
ENGINES = ("numpy", "fipy")
#: Conditions on T at the fixed wall where the bed reaches it.
BOTTOM_CONDITIONS = THERMAL_CONDITIONS
#: Default spacing of the fine zone of the transient mesh, in grain diameters.
DEFAULT_DX_FINE = 0.1
#: Default ratio of neighbouring cell sizes in the coarse bed of the transient mesh.
DEFAULT_GROWTH = 1.12


@dataclass(frozen=True)
class SolverOptions:
    """Base of the options classes: fields checked against ``RANGES`` and ``CHOICES``.

    A field whose value is None means "the solver's own choice" and is not
    checked. Fields named in ``INTEGERS`` are stored as int.
    """

    #: Name of the method in messages.
    LABEL: ClassVar[str] = "solver"
    RANGES: ClassVar[dict[str, Range]] = {}
    CHOICES: ClassVar[dict[str, tuple]] = {}
    INTEGERS: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            if f.name in self.CHOICES:
                allowed = self.CHOICES[f.name]
                if value not in allowed:
                    raise ValueError(f"{f.name} = {value!r} is not allowed: choose one of {allowed}")
            elif f.name in self.RANGES:
                value = self.RANGES[f.name].check(f.name, value)
                object.__setattr__(self, f.name, int(value) if f.name in self.INTEGERS else value)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names, in the order of the fields."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """The default of every option (None: chosen by the solver, see the class docstring)."""
        return {f.name: f.default for f in fields(cls)}

    @classmethod
    def from_kwargs(cls, **options) -> SolverOptions:
        """The options from keyword arguments; an unknown name raises a ValueError listing the allowed."""
        unknown = set(options) - set(cls.names())
        if unknown:
            raise ValueError(f"unknown {cls.LABEL} option(s) {sorted(unknown)}: allowed "
                             f"{', '.join(cls.names())}")
        return cls(**options)


@dataclass(frozen=True)
class BVPOptions(SolverOptions):
    """Options of the BVP solver (:func:`granflow.solve_bvp`).

    Attributes
    ----------
    tol : float
        Residual tolerance of solve_bvp (delta and S then agree with
        tol = 1e-10 to ~2e-9), in (1e-13, 1e-2).
    max_nodes : int
        Node budget of solve_bvp, in [50, 1e6].
    bed_points : int
        Number of output points in the bed, in [2, 1e6].
    regime : {"bed", "no-bed"} or None
        The state with fast flow to seek, also below the onset: above a bed,
        or filling the gap (a thin gap) with Richman's conditions at both
        walls; None: the rule of :mod:`granflow.solvers.bvp.solve` (no fast flow up
        to the onset, then a bed wherever the branch with one has not reached
        the fixed wall).
    """

    tol: float = 1e-6
    max_nodes: int = 20000
    bed_points: int = 400
    regime: str | None = None

    LABEL: ClassVar[str] = "BVP"
    CHOICES: ClassVar[dict[str, tuple]] = {"regime": ("bed", "no-bed")}
    RANGES: ClassVar[dict[str, Range]] = {
        "tol": Range(1e-13, 1e-2),
        "max_nodes": Range(50, 1e6, False, False),
        "bed_points": Range(2, 1e6, False, False),
    }
    INTEGERS: ClassVar[tuple[str, ...]] = ("max_nodes", "bed_points")


@dataclass(frozen=True)
class TransientOptions(SolverOptions):
    """Options of the finite-volume solver (:func:`granflow.solve_transient`).

    Attributes
    ----------
    engine : {"numpy", "fipy"}
        ``"numpy"``: implicit pseudo steps solved by Newton with the coloured
        finite-difference Jacobian of the NumPy assembly of the terms (fast,
        the default). ``"fipy"``: the FiPy equations of the same terms
        stepped by FiPy's sweeps and linear solver (it carries terms given
        only in FiPy form; pseudo mode only).
    mode : {"pseudo", "physical"}
        Pseudo-transient continuation with local time steps, or time-accurate
        physical steps (the true start-up, in the scene's time-dependent
        frame: ``ModelOptions.frame``, ``bed_response``) followed by continuation.
    bottom : {"bed", "adiabatic"} or None
        Condition on T at the fixed wall: T' = T/lambda or no flux (None: the
        one the scene's fixed wall states, ``"bed"`` in the paper's scenes).
    drive : {"velocity", "stress"}
        The moving wall at the scene's V with the slip (11), or pulled by the
        wall stress ``S`` (then V is an outcome).
    S : float or None
        Wall stress of ``drive="stress"``, in (0, 10).
    tol : float
        Convergence on the largest relative residual of the cell balances, in
        (1e-14, 1e-2).
    max_steps : int or None
        Budget of time steps, in [1, 1e6] (None: ``MAX_STEPS`` of the mode,
        ``FIPY_MAX_STEPS`` for the FiPy engine).
    sweeps : int
        FiPy engine: sweeps per pseudo step (coupled sweeps of all balances,
        or rounds of segregated sweeps in the fall-back), in [1, 100].
    max_seconds : float or None
        Wall-time budget of the stepping in seconds, in (0, inf) (None: none for the
        NumPy engine, ``FIPY_MAX_SECONDS`` = 120 s for the FiPy engine, which then
        returns a failed result with the reason).
    n_cells : int or None
        Cells of the fine zone, in [4, 1e6] (None: spacing ``dx_fine``).
    fine_depth, dx_fine, growth, dx_max : float or None
        Mesh: depth of the uniform zone at the moving wall (None: from V, or
        from the delta of a warm start), its spacing in (0, 1] (None: 0.1),
        the growth of the bed cells in [1, 2] (None: 1.12) and the largest
        bed cell in (0, h] (None: lambda).
    dt0 : float or None
        First pseudo step (None: 10 from rest, 1e3 from a warm start), or
        first physical step (None: 1e-3).
    remesh : bool
        Rebuild the mesh around the interface when it leaves the fine zone.
    rtol : float
        Physical mode: local error per step, in (0, 1).
    physical_until : float
        Physical mode: relative residual at which time stepping hands over to
        continuation, in (0, 1).
    t_end : float
        Physical mode: time budget, in units d (rho_p/P)^1/2.
    """

    engine: str = "numpy"
    mode: str = "pseudo"
    bottom: str | None = None
    drive: str = "velocity"
    S: float | None = None
    tol: float = 1e-9
    max_steps: int | None = None
    sweeps: int = 1
    max_seconds: float | None = None
    n_cells: int | None = None
    fine_depth: float | None = None
    dx_fine: float | None = None
    growth: float | None = None
    dx_max: float | None = None
    dt0: float | None = None
    remesh: bool = True
    rtol: float = 1e-2
    physical_until: float = 1e-4
    t_end: float = 1e6

    LABEL: ClassVar[str] = "transient"
    #: Default budget of time steps by mode.
    MAX_STEPS: ClassVar[dict[str, int]] = {"pseudo": 400, "physical": 3000}
    #: Default budget of pseudo steps and of wall time of the FiPy engine.
    FIPY_MAX_STEPS: ClassVar[int] = 2000
    FIPY_MAX_SECONDS: ClassVar[float] = 120.0
    CHOICES: ClassVar[dict[str, tuple]] = {"engine": ENGINES, "mode": MODES,
                                           "bottom": BOTTOM_CONDITIONS, "drive": DRIVES}
    RANGES: ClassVar[dict[str, Range]] = {
        "S": Range(*S_RANGE),
        "tol": Range(1e-14, 1e-2),
        "max_steps": Range(1, 1e6, False, False),
        "sweeps": Range(1, 100, False, False),
        "max_seconds": Range(0.0, math.inf),
        "n_cells": Range(4, 1e6, False, False),
        "fine_depth": Range(0.0, math.inf),
        "dx_fine": Range(0.0, 1.0, high_open=False),
        "growth": Range(1.0, 2.0, False, False),
        "dx_max": Range(0.0, math.inf),
        "dt0": Range(0.0, math.inf),
        "rtol": Range(0.0, 1.0),
        "physical_until": Range(0.0, 1.0),
        "t_end": Range(0.0, math.inf),
    }
    INTEGERS: ClassVar[tuple[str, ...]] = ("max_steps", "n_cells", "sweeps")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.drive == "stress" and self.S is None:
            raise ValueError("drive = 'stress' needs the wall stress S")
        if self.engine == "fipy" and self.mode != "pseudo":
            raise ValueError(f"mode = {self.mode!r} is not allowed with engine = 'fipy': the FiPy "
                             "engine steps in pseudo time only (mode = 'pseudo')")
        if self.max_steps is None:
            steps = self.FIPY_MAX_STEPS if self.engine == "fipy" else self.MAX_STEPS[self.mode]
            object.__setattr__(self, "max_steps", steps)
        if self.max_seconds is None:
            limit = self.FIPY_MAX_SECONDS if self.engine == "fipy" else math.inf
            object.__setattr__(self, "max_seconds", limit)
        object.__setattr__(self, "remesh", bool(self.remesh))
