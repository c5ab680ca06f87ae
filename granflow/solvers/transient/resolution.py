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
around the delta it found (:func:`fine_depth_for`).
"""

from __future__ import annotations

import math

import numpy as np

from ..options import DEFAULT_DX_FINE

__all__ = ["CELLS_PER_PRESSURE_HEIGHT", "CELLS_PER_GAP", "DX_FLOOR", "SEQUENCE_BELOW",
           "pressure_height", "spacing", "coarser_spacing", "fine_depth_for"]

#: Cells per pressure scale height at the moving wall.
CELLS_PER_PRESSURE_HEIGHT = 6.0
#: Cells across the gap at least (thin gaps, h < 6.4).
CELLS_PER_GAP = 64.0
#: Smallest spacing the rule asks for.
DX_FLOOR = 0.0025
#: Target spacings below this are reached from rest by mesh sequencing.
SEQUENCE_BELOW = DEFAULT_DX_FINE / 2.0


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


def fine_depth_for(scene, delta: float) -> float:
    """Depth of the fine zone around a found interface: 1.3 delta + 3, at least 4, at most h."""
    return float(min(scene.h, max(delta * 1.3 + 3.0, 4.0)))
