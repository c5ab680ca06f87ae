"""The finite-volume mesh on [0, h]: a FiPy ``Grid1D`` with a non-uniform ``dx``.

The mesh is uniform (spacing ``dx_fine``) over a *fine zone* that reaches from
the moving wall y = h down to y = h - fine_depth, which must contain the
interface where nu crosses nu_E, and coarsens geometrically (ratio
``growth``, spacing capped at ``dx_max``) down to the fixed wall y = 0, or to
:data:`BED_DEPTH` decay lengths below the fine zone in a deep gap.
Deep in the bed ln T is linear in y, and the discrete bed operator is exact
for that profile (see :mod:`~granflow.solvers.transient.model`), so coarse bed cells cost no accuracy.

granflow leaves FiPy's configuration to FiPy: it sets nothing in the
environment, so FiPy picks its solver suite as it documents (a user's
``FIPY_SOLVERS`` first); the FiPy engine then uses that suite's LU solver
(:func:`.fipy_terms.linear_solver`).
"""

from __future__ import annotations

import math

import numpy as np
from fipy import Grid1D

from ...physics.material import check_range
from ..options import DEFAULT_DX_FINE, DEFAULT_GROWTH, TransientOptions

__all__ = ["TransientMesh", "build_mesh", "default_mesh", "default_fine_depth",
           "DEFAULT_DX_FINE", "DEFAULT_GROWTH", "BED_DEPTH"]

_RANGES = TransientOptions.RANGES

#: Depth of bed below the fine zone that the default mesh resolves, in decay
#: lengths lambda. Deeper, T has fallen by e^-250 and u ~ T^1/2 by e^-125: the
#: bed is at rest to double precision (and T would soon underflow), so the
#: mesh stops there and the fixed wall's conditions apply at its bottom face
#: (u = 0 and T' = T/lambda, the decay (17) continued; or no flux); the
#: profiles continue the decay down to y = 0.
BED_DEPTH = 250.0



class TransientMesh:
    """A FiPy ``Grid1D`` and the NumPy geometry the discrete operators use.

    Attributes
    ----------
    fipy_mesh : fipy.Grid1D
        The FiPy mesh (cells from its bottom upward).
    yc, yf, dx : ndarray
        Cell centres (n), face positions (n + 1), cell sizes (n).
    fine_depth, dx_fine : float
        Depth and spacing of the uniform zone at the moving wall.
    bottom : float
        Height of the lowest face: 0, or above it in a deep bed
        (:data:`BED_DEPTH`), where the fixed wall's conditions then apply.
    """

    def __init__(self, dx, fine_depth: float, dx_fine: float, bottom: float = 0.0):
        self._dx_given = np.asarray(dx, dtype=float).copy()
        self._fipy_mesh = None
        self.bottom = float(bottom)
        # the geometry of FiPy's Grid1D, computed as FiPy does (faces the running sum of the
        # cell sizes, centres their midpoints, volumes their differences: the same doubles),
        # so that the NumPy engine never builds the FiPy mesh
        self.yf = np.concatenate(([0.0], np.cumsum(self._dx_given))) + self.bottom
        self.yc = 0.5 * (self.yf[:-1] + self.yf[1:])
        self.dx = np.diff(self.yf)
        self.h = float(self.yf[-1])
        self.fine_depth = float(fine_depth)
        self.dx_fine = float(dx_fine)

    @property
    def fipy_mesh(self) -> Grid1D:
        """The FiPy mesh, built when first asked for (by the FiPy engine)."""
        if self._fipy_mesh is None:
            dx = self._dx_given
            self._fipy_mesh = (Grid1D(dx=dx) if self.bottom == 0.0
                               else Grid1D(dx=dx) + [[self.bottom]])
        return self._fipy_mesh

    @property
    def n_cells(self) -> int:
        return int(self.dx.size)

    def in_fine_zone(self, y, margin: float = 0.0) -> bool:
        """Whether height y lies in the uniform zone, at least ``margin`` inside it."""
        return bool(y >= self.h - self.fine_depth + margin or self.fine_depth >= self.h * (1 - 1e-9))

    def __repr__(self) -> str:
        return (f"TransientMesh(n_cells={self.n_cells}, h={self.h:g}, fine_depth={self.fine_depth:g}, "
                f"dx_fine={self.dx_fine:g}, dx_min={self.dx.min():.3g}, dx_max={self.dx.max():.3g})")


def build_mesh(h: float, fine_depth: float, dx_fine: float = DEFAULT_DX_FINE,
               growth: float = DEFAULT_GROWTH, dx_max: float = 2.0,
               bottom: float = 0.0) -> TransientMesh:
    """Uniform cells of size ``dx_fine`` over [h - fine_depth, h], geometric below down to ``bottom``.

    Parameters
    ----------
    h : float
        Gap.
    fine_depth : float
        Depth of the uniform zone below the moving wall, in (0, h] (clipped to h).
    dx_fine : float
        Spacing of the uniform zone, in (0, 1].
    growth : float
        Ratio of neighbouring cells in the coarse zone, in [1, 2].
    dx_max : float
        Largest cell of the coarse zone, >= dx_fine.
    bottom : float
        Height of the mesh's lowest face, in [0, h - fine_depth).
    """
    check_range("h", h, 0.0, math.inf)
    for name, value in (("dx_fine", dx_fine), ("growth", growth), ("fine_depth", fine_depth)):
        _RANGES[name].check(name, value)
    dx_max = max(float(dx_max), dx_fine)
    fine_depth = min(float(fine_depth), h)
    n_fine = max(int(math.ceil(fine_depth / dx_fine - 1e-9)), 2)
    if n_fine * dx_fine >= h:
        n = max(int(round(h / dx_fine)), 4)
        return TransientMesh(np.full(n, h / n), h, h / n)
    fine_depth = n_fine * dx_fine
    bottom = min(max(float(bottom), 0.0), h - fine_depth)
    rest = h - fine_depth - bottom
    coarse = []
    d = dx_fine
    total = 0.0
    for _ in range(100000):                 # bounded: the cells grow geometrically
        d = min(d * growth, dx_max)
        if total + d >= rest:
            break
        coarse.append(d)
        total += d
    # distribute the remainder: the last (deepest) cell absorbs it, split if too big
    rem = rest - total
    if coarse and rem < 0.5 * coarse[-1]:
        coarse[-1] += rem
    else:
        coarse.append(rem)
    dx = np.concatenate((np.array(coarse[::-1]), np.full(n_fine, dx_fine)))
    return TransientMesh(dx, fine_depth, dx_fine, bottom)


def default_fine_depth(scene) -> float:
    """Depth of the fine zone when no estimate of delta is known (covers the paper's ranges).

    The whole gap without a bed (a layer with a free surface: a uniform mesh).
    """
    if scene.interface is None:
        return float(scene.h)
    return float(min(scene.h, max(8.0, 4.0 * scene.V + 6.0)))


def default_mesh(scene, n_cells: int | None = None, fine_depth: float | None = None,
                 dx_fine: float | None = None, growth: float = DEFAULT_GROWTH,
                 dx_max: float | None = None) -> TransientMesh:
    """The default mesh of a scene.

    ``n_cells`` (if given) sets ``dx_fine`` so that the fine zone alone holds
    about ``n_cells`` cells (the coarse bed adds a few dozen); ``dx_max``
    defaults to the bed's decay length lambda. The mesh reaches down to the
    fixed wall, or to :data:`BED_DEPTH` decay lengths below the fine zone in
    a deeper gap.
    """
    depth = default_fine_depth(scene) if fine_depth is None else float(fine_depth)
    depth = min(depth, scene.h)
    if dx_fine is None:
        if n_cells is not None:
            n = int(_RANGES["n_cells"].check("n_cells", n_cells))
            dx_fine = min(depth / n, 1.0)
        else:
            dx_fine = DEFAULT_DX_FINE
    lam = scene.decay_length
    return build_mesh(scene.h, depth, dx_fine=dx_fine, growth=growth,
                      dx_max=lam if dx_max is None else dx_max,
                      bottom=scene.h - depth - BED_DEPTH * lam)
