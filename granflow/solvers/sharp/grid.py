"""Chebyshev collocation on subdomains whose ends move with the interface y_I.

Each subdomain [a, b] has a = a0 + a1 y_I and b = b0 + b1 y_I, so a node at
the fixed coordinate xi in [0, 1] sits at y = a + (b - a) xi, an affine
function of y_I: y = alpha + beta y_I. The fast flow is cut into equal
fractions of [y_I, h]; the bed into layers at fixed depths below y_I (the
profiles vary on the decay length lambda from the interface down), the
deepest layer stretching to y = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...physics.material import check_range

__all__ = ["chebyshev", "chebyshev_integral", "Domain", "Layout", "build_layout"]

#: Depths of the bed layer boundaries below y_I, in decay lengths lambda.
_BED_DEPTHS = (2.0, 6.0, 14.0, 30.0, 62.0, 126.0, 254.0, 510.0, 1022.0, 2046.0, 4094.0)
#: Largest fast subdomain, in grain diameters.
_FAST_SPAN = 4.0
#: A bed layer thinner than this (in lambda) is merged into the one above it.
_MIN_LAYER = 1.0


def chebyshev(N: int):
    """Gauss-Lobatto nodes xi_j = (1 - cos(pi j / N)) / 2 on [0, 1] and d/dxi.

    The differentiation matrix is Trefethen's, with the diagonal from the
    negative row sums (exact for constants).
    """
    j = np.arange(N + 1)
    x = -np.cos(np.pi * j / N)
    c = np.where((j == 0) | (j == N), 2.0, 1.0) * (-1.0) ** j
    X = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (X + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return 0.5 * (x + 1.0), 2.0 * D


def chebyshev_integral(N: int) -> np.ndarray:
    """C with (C f)_j = the integral of f from xi_j to 1, f interpolated at the nodes of :func:`chebyshev`.

    The interpolant's Chebyshev coefficients are integrated exactly
    (numpy.polynomial.chebyshev); row 0 holds the Clenshaw-Curtis weights on [0, 1].
    """
    from numpy.polynomial import chebyshev as C

    x = -np.cos(np.pi * np.arange(N + 1) / N)
    V = C.chebvander(x, N)
    anti = np.empty((N + 1, N + 1))
    for k in range(N + 1):
        P = C.chebint(np.eye(N + 1)[k])
        anti[:, k] = C.chebval(1.0, P) - C.chebval(x, P)
    return 0.5 * np.linalg.solve(V.T, anti.T).T


@dataclass
class Domain:
    """One subdomain: its kind ("bed" or "fast"), its ends as affine functions of y_I, N."""

    kind: str
    a0: float
    a1: float
    b0: float
    b1: float
    N: int

    def __post_init__(self):
        self.xi, self.Dxi = chebyshev(self.N)
        self.D2xi = self.Dxi @ self.Dxi
        self.alpha = self.a0 + (self.b0 - self.a0) * self.xi
        self.beta = self.a1 + (self.b1 - self.a1) * self.xi

    @property
    def size(self) -> int:
        return self.N + 1

    def ends(self, yI):
        """(a, b) for interface positions yI (scalar or array)."""
        return self.a0 + self.a1 * yI, self.b0 + self.b1 * yI

    def nodes(self, yI):
        """Node heights, shape (N + 1,) + shape(yI)."""
        yI = np.asarray(yI, dtype=float)
        return self.alpha.reshape((-1,) + (1,) * yI.ndim) + np.multiply.outer(self.beta, yI)


@dataclass
class Layout:
    """The subdomains of a state, bottom to top, and where each one's unknowns sit.

    Unknowns: for each domain its u at the N + 1 nodes, then its phi = ln T
    at the nodes; then, if the state has fast flow, one extra unknown (y_I,
    or V when y_I is held).
    """

    domains: list
    h: float
    yI0: float
    has_interface: bool

    def __post_init__(self):
        self.offsets = []
        o = 0
        for d in self.domains:
            self.offsets.append(o)
            o += 2 * d.size
        self.n_nodes = o
        self.size = o + (1 if self.has_interface else 0)

    def u_slice(self, i) -> slice:
        """The unknowns u of domain i in the state vector."""
        o, n = self.offsets[i], self.domains[i].size
        return slice(o, o + n)

    def phi_slice(self, i) -> slice:
        """The unknowns ln T of domain i in the state vector."""
        o, n = self.offsets[i], self.domains[i].size
        return slice(o + n, o + 2 * n)

    @property
    def first_fast(self) -> int | None:
        """Index of the lowest fast domain (None without fast flow)."""
        for i, d in enumerate(self.domains):
            if d.kind == "fast":
                return i
        return None

    def node_heights(self, yI=None) -> np.ndarray:
        """Heights y of every node, domain by domain, for the interface at yI (default: the base state's)."""
        yI = self.yI0 if yI is None else yI
        return np.concatenate([d.nodes(yI) for d in self.domains])

    def dy_dyI(self) -> np.ndarray:
        """d y / d y_I at every node unknown (u and phi), in the unknowns' order."""
        out = np.zeros(self.n_nodes)
        for i, d in enumerate(self.domains):
            out[self.u_slice(i)] = d.beta
            out[self.phi_slice(i)] = d.beta
        return out

    def describe(self) -> list:
        """Each domain: its kind, its ends and its Chebyshev degree N."""
        return [dict(kind=d.kind, a=float(d.ends(self.yI0)[0]), b=float(d.ends(self.yI0)[1]), N=d.N)
                for d in self.domains]


def build_layout(h: float, delta: float, lam: float, n: int, n_bed: int | None = None,
                 fast_span: float = _FAST_SPAN) -> Layout:
    """Subdomains for a state with fast-flow thickness ``delta`` (0: bed up to the wall).

    Parameters
    ----------
    h, delta, lam : float
        Gap, fast-flow thickness, decay length.
    n : int
        Chebyshev degree of each fast subdomain, in [6, 200].
    n_bed : int, optional
        Degree of each bed layer (default n).
    fast_span : float
        Largest fast subdomain; the fast flow is cut into ceil(delta/fast_span) parts.
    """
    n = int(check_range("n", n, 6, 200, low_open=False, high_open=False))
    n_bed = n if n_bed is None else int(check_range("n_bed", n_bed, 6, 200, low_open=False,
                                                    high_open=False))
    yI = h - delta
    has_interface = delta > 0
    depths = [dk * lam for dk in _BED_DEPTHS if yI - dk * lam >= _MIN_LAYER * lam]

    def at_depth(d):
        # a layer boundary d below y_I: it moves with y_I when there is an interface
        return (-d, 1.0) if has_interface else (yI - d, 0.0)

    bounds = [(0.0, 0.0)] + [at_depth(d) for d in reversed(depths)] + [at_depth(0.0)]
    domains = [Domain("bed", lo[0], lo[1], hi[0], hi[1], n_bed)
               for lo, hi in zip(bounds[:-1], bounds[1:])]
    if has_interface:
        parts = max(1, int(math.ceil(delta / fast_span - 1e-9)))
        for k in range(parts):
            f0, f1 = k / parts, (k + 1) / parts
            # y = y_I + (h - y_I) f = h f + (1 - f) y_I
            domains.append(Domain("fast", h * f0, 1.0 - f0, h * f1, 1.0 - f1, n))
    return Layout(domains=domains, h=float(h), yI0=float(yI), has_interface=has_interface)
