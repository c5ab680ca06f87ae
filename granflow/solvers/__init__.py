"""Solvers: the paper's BVP (reference) and the finite-volume transient solver."""

from __future__ import annotations

from ..scenes.base import Scene
from .result import SteadyState
from .bvp import solve_bvp

__all__ = ["solve", "solve_bvp", "SteadyState", "METHODS"]

METHODS = ("bvp", "transient")


def solve(scene: Scene, method: str = "bvp", **options) -> SteadyState:
    """Steady state of a scene.

    Parameters
    ----------
    scene : Scene
        A :class:`~granflow.Planar` or :class:`~granflow.Annular` scene.
    method : {"bvp", "transient"}
        ``"bvp"``: the paper's method, the fast flow as a boundary-value
        problem matched to the analytic bed (:func:`granflow.solve_bvp`).
        ``"transient"``: granflow's finite-volume solver relaxing to steady
        state (:func:`granflow.solve_transient`).
    **options
        Passed to the chosen solver.

    Returns
    -------
    SteadyState
    """
    if method == "bvp":
        return solve_bvp(scene, **options)
    if method == "transient":
        from .transient import solve_transient
        return solve_transient(scene, **options)
    raise ValueError(f"method = {method!r} is not allowed: choose one of {', '.join(map(repr, METHODS))}")
