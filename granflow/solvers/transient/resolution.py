"""How a fine transient mesh is reached from rest: mesh sequencing.

A fine mesh is not reached from rest directly -- the number of pseudo steps
grows with the resolution (1600 cells exhausted 400 steps) -- but by
sequencing: the state at a spacing four times coarser (itself reached the
same way) starts the solve (:func:`coarser_spacing`), with the fine zone
around the delta it found (:func:`fine_depth_for`).
"""

from __future__ import annotations

from ..options import DEFAULT_DX_FINE

__all__ = ["SEQUENCE_BELOW", "coarser_spacing", "fine_depth_for"]

#: Target spacings below this are reached from rest by mesh sequencing.
SEQUENCE_BELOW = DEFAULT_DX_FINE / 2.0


def coarser_spacing(dx: float) -> float:
    """The spacing of the previous level of a mesh sequence: four times coarser, at most the default."""
    return min(4.0 * dx, DEFAULT_DX_FINE)


def fine_depth_for(scene, delta: float) -> float:
    """Depth of the fine zone around a found interface: 1.3 delta + 3, at least 4, at most h."""
    return float(min(scene.h, max(delta * 1.3 + 3.0, 4.0)))
