"""How fine the transient mesh must be, and how a fine mesh is reached from rest.

The default spacing of the fine zone (0.1 grain diameter) resolves the
paper's fast layers (delta of a few diameters) to delta within 1e-3 and S
within 1e-4 of the BVP. Under a steep pressure at the moving wall (large
gravity) the fast layer is thin and T and nu vary over the pressure scale
height H_p = p / |dp/dy| at the wall (1/(0.6 g) in the planar scene): the
spacing is then at most H_p / :data:`CELLS_PER_PRESSURE_HEIGHT`, down to
:data:`DX_FLOOR`, when the user sets neither ``dx_fine`` nor ``n_cells``.
Known before the solve, this keeps delta within max(1e-3 delta, 0.01) and S
within 1e-3 of the BVP up to g = 100 (validation/bench_transient.py). The
delta-following spacing of issue 9 (delta/8 at most) does not: at g = 50 it
leaves S 2 % off. A thin gap gets at least :data:`CELLS_PER_GAP` cells
across it (h < 6.4): at h ~ 3 the default spacing left the energy budget of
the profiles, or the crossing of nu_E read from them, outside the
invariants' tolerances (check_invariants).

A fine mesh is not reached from rest directly -- the number of pseudo steps
grows with the resolution (1600 cells exhausted 400 steps) -- but by
sequencing: the state at a spacing four times coarser (itself reached the
same way) starts the solve (:func:`coarser_spacing`), with the fine zone
around the delta it found (:func:`fine_depth_for`). Nor is a fine zone of
more than :data:`MAX_FINE_CELLS` cells: the default depth, 4 V + 6 before
delta is known, is thousands of diameters at a fast wall in a wide gap
(V = 999, h = 10000: 40000 cells did not converge in 400 steps), so the
state at a spacing that puts at most that many cells in it finds delta
first (:func:`sequence_spacing`).
"""

from __future__ import annotations

import math

import numpy as np

from ..options import DEFAULT_DX_FINE

__all__ = ["CELLS_PER_PRESSURE_HEIGHT", "CELLS_PER_GAP", "DX_FLOOR", "SEQUENCE_BELOW",
           "MAX_FINE_CELLS", "pressure_height", "spacing", "coarser_spacing", "sequence_spacing",
           "fine_depth_for"]

#: Cells per pressure scale height at the moving wall.
CELLS_PER_PRESSURE_HEIGHT = 6.0
#: Cells across the gap at least (thin gaps, h < 6.4).
CELLS_PER_GAP = 64.0
#: Smallest spacing the rule asks for.
DX_FLOOR = 0.0025
#: Target spacings below this are reached from rest by mesh sequencing.
SEQUENCE_BELOW = DEFAULT_DX_FINE / 2.0
#: A fine zone of more cells than this, delta unknown, is reached by sequencing.
MAX_FINE_CELLS = 2500
#: The coarsest spacing of a level (the mesh's largest dx_fine).
_DX_COARSEST = 1.0


def pressure_height(scene) -> float:
    """H_p = p / |dp/dy| at the moving wall (inf for a uniform pressure)."""
    h = scene.h
    if not scene.pressure_is_known:          # the centrifugal pressure: p ~ 1 over the gap
        return math.inf
    dp = abs(float(np.asarray(scene.pressure_gradient(h))))
    return math.inf if dp == 0.0 else float(np.asarray(scene.pressure(h))) / dp


def spacing(scene) -> float:
    """The fine-zone spacing for a scene: the default, finer in a thin gap or under a steep pressure."""
    return min(DEFAULT_DX_FINE, scene.h / CELLS_PER_GAP,
               max(pressure_height(scene) / CELLS_PER_PRESSURE_HEIGHT, DX_FLOOR))


def coarser_spacing(dx: float) -> float:
    """The spacing of the previous level of a mesh sequence: four times coarser, at most the default."""
    return min(4.0 * dx, DEFAULT_DX_FINE)


def sequence_spacing(target: float, fine_depth: float, delta_known: bool = False) -> float | None:
    """The spacing of the level that starts a solve from rest at ``target``, or None for none.

    A target below :data:`SEQUENCE_BELOW` starts from a level four times
    coarser (:func:`coarser_spacing`); a fine zone of ``fine_depth`` that
    would hold more than :data:`MAX_FINE_CELLS` cells while delta is not
    known (``delta_known`` False) from a level with at most that many, where
    delta is found. None when no coarser level exists.
    """
    levels = []
    if target < SEQUENCE_BELOW:
        levels.append(coarser_spacing(target))
    if not delta_known and fine_depth / target > MAX_FINE_CELLS:
        levels.append(min(fine_depth / MAX_FINE_CELLS, _DX_COARSEST))
    coarse = max(levels, default=None)
    return coarse if coarse is not None and coarse > target * (1 + 1e-9) else None


def fine_depth_for(scene, delta: float) -> float:
    """Depth of the fine zone around a found interface: 1.3 delta + 3, at least 4, at most h."""
    return float(min(scene.h, max(delta * 1.3 + 3.0, 4.0)))
