"""Solvers: the paper's BVP (reference) and the finite-volume transient solver.

:data:`METHODS` maps each method name to its solver function and its options
class (as :func:`scipy.integrate.solve_ivp` looks up its methods); adding a
method means one entry here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from ..scenes.base import Scene
from .bvp.solve import solve_bvp
from .options import BVPOptions, SolverOptions, TransientOptions
from .result import SteadyState

__all__ = ["solve", "solve_bvp", "SteadyState", "METHODS", "Method", "BVPOptions",
           "TransientOptions"]


class Method(NamedTuple):
    """A solution method: its solver function, its options class and what it is."""

    solver: Callable[..., SteadyState]
    options: type[SolverOptions]
    summary: str


def _solve_transient(scene: Scene, **options) -> SteadyState:
    """:func:`granflow.solve_transient`, imported on first use (FiPy takes about a second to load)."""
    from .transient import solve_transient
    return solve_transient(scene, **options)


#: Method name -> (solver function, options class, summary).
METHODS: dict[str, Method] = {
    "bvp": Method(solve_bvp, BVPOptions,
                  "the paper's method: the fast flow as a boundary-value problem matched to "
                  "the analytic bed"),
    "transient": Method(_solve_transient, TransientOptions,
                        "finite volumes over the whole gap relaxing to steady state"),
}


def solve(scene: Scene, method: str = "bvp", **options) -> SteadyState:
    """Steady state of a scene.

    Parameters
    ----------
    scene : Scene
        A scene, e.g. :class:`~granflow.Planar` or :class:`~granflow.Annular`.
    method : {"bvp", "transient"}
        A name of :data:`METHODS`. ``"bvp"``: the paper's method, the fast
        flow as a boundary-value problem matched to the analytic bed
        (:func:`granflow.solve_bvp`). ``"transient"``: granflow's
        finite-volume solver relaxing to steady state
        (:func:`granflow.solve_transient`).
    **options
        Passed to the chosen solver; see its options class
        (``METHODS[method].options``).

    Returns
    -------
    SteadyState
    """
    entry = METHODS.get(method) if isinstance(method, str) else None
    if entry is None:
        raise ValueError(f"method = {method!r} is not allowed: choose one of "
                         f"{', '.join(map(repr, METHODS))}")
    return entry.solver(scene, **options)
