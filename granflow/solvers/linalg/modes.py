"""From eigenvalues to a verdict: the leading mode, neutral modes, and how sure the sign is.

One rule, used by both stability methods (the sharp-interface reference and
the finite-volume model) and by the crossings of a branch, whatever the
time-dependent frame of the model:

* **Neutral modes.** A model may know directions along which its steady
  states form a family (with a plate under a fixed load and the mass
  conserved, a rigid translation of the layer with the plate): an
  eigenvalue there is zero by construction and says nothing about
  stability. A model declares them with a method ``neutral_modes(x)``
  returning an (n, k) array whose columns span them (or None). The
  eigenvalues whose eigenvectors lie in that span (:func:`neutral_mask`) are
  reported, but the leading rate, the verdict and the crossing detection of
  a branch leave them out (:func:`leading_index`).
* **The verdict** (:func:`rate_verdict`) of a leading rate ``rate`` with its
  uncertainty: ``"stable"`` or ``"unstable"`` when |rate| exceeds the
  uncertainty (and ``tol``); within it, ``"marginal"`` when the rate is
  converged (its discretisation error is below the method's resolution:
  the rate is zero as far as it can be told), and ``"not converged"`` when
  the discretisation error itself is as large as the rate (no verdict can be
  given at that resolution). ``None`` without a rate.

The uncertainty of a rate is its discretisation error (two resolutions) and,
for a state that stands for a point known only within a bracket (a refined
fold or extremum of S), the change of the rate over that bracket.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["VERDICTS", "NEUTRAL_ALIGNMENT", "neutral_mask", "declared_neutral_modes",
           "leading_index", "LeadingMode", "rate_verdict", "is_converged"]

#: The verdicts a rate can get (``None``: no rate).
VERDICTS = ("stable", "unstable", "marginal", "not converged")
#: An eigenvector counts as a declared neutral mode when this fraction of its norm lies in
#: the span of the declared directions.
NEUTRAL_ALIGNMENT = 0.99


def declared_neutral_modes(model, x) -> np.ndarray | None:
    """The neutral directions a model declares at the state ``x`` (columns), or None.

    ``model.neutral_modes(x)`` when the model has that method and it returns
    something; a 1-D array is one direction.
    """
    fn = getattr(model, "neutral_modes", None)
    if fn is None:
        return None
    d = fn(x)
    if d is None:
        return None
    d = np.asarray(d, dtype=float)
    if d.ndim == 1:
        d = d[:, None]
    if d.ndim != 2 or d.shape[1] == 0:
        return None
    if not np.all(np.isfinite(d)):
        raise ValueError("neutral_modes(x) returned non-finite directions")
    return d


def neutral_mask(eigenvalues, eigenvectors, directions, *,
                 alignment: float = NEUTRAL_ALIGNMENT) -> np.ndarray:
    """Which eigenvalues belong to the declared neutral directions.

    Parameters
    ----------
    eigenvalues : array of complex, (m,)
    eigenvectors : array, (n, m) or None
        The matching eigenvectors (columns).
    directions : array, (n, k) or None
        The declared neutral directions (:func:`declared_neutral_modes`).
    alignment : float
        Least fraction ||P v|| / ||v|| of an eigenvector in the span of the
        directions (P the orthogonal projector onto it).

    Returns
    -------
    ndarray of bool, (m,)
        At most rank(directions) eigenvalues are marked: the best aligned
        ones above ``alignment``. All False without directions or vectors.
    """
    w = np.asarray(eigenvalues)
    mask = np.zeros(w.size, dtype=bool)
    if directions is None or eigenvectors is None or w.size == 0:
        return mask
    v = np.asarray(eigenvectors)
    d = np.asarray(directions, dtype=float)
    if d.shape[0] != v.shape[0]:
        raise ValueError(f"neutral directions have {d.shape[0]} rows, the eigenvectors "
                         f"{v.shape[0]}")
    q, r = np.linalg.qr(d)
    rank = int(np.sum(np.abs(np.diag(r)) > 1e-12 * max(np.abs(r).max(), 1e-300)))
    if rank == 0:
        return mask
    q = q[:, :rank]
    norms = np.linalg.norm(v, axis=0)
    frac = np.linalg.norm(q.T @ v, axis=0) / np.maximum(norms, 1e-300)
    for i in np.argsort(-frac)[:rank]:
        if frac[i] >= alignment:
            mask[i] = True
    return mask


def leading_index(eigenvalues, neutral=None) -> int | None:
    """Index of the eigenvalue with the largest real part that is not neutral (None: none)."""
    w = np.asarray(eigenvalues)
    if w.size == 0:
        return None
    keep = np.ones(w.size, dtype=bool) if neutral is None else ~np.asarray(neutral, dtype=bool)
    keep &= np.isfinite(w)
    if not np.any(keep):
        return None
    idx = np.flatnonzero(keep)
    return int(idx[np.argmax(w[idx].real)])


class LeadingMode:
    """The leading mode of a stability result: the rightmost eigenvalue that is not neutral.

    Mixed into the results of both stability methods, which carry
    ``eigenvalues`` (by decreasing real part), ``eigenvectors`` (columns, or
    None) and ``neutral`` (a mask of the eigenvalues, or empty).
    """

    def _leading(self) -> int | None:
        return leading_index(self.eigenvalues, self.neutral if self.neutral.size else None)

    @property
    def leading_eigenvalue(self) -> complex | None:
        """The eigenvalue of the growth rate: the rightmost one that is not neutral."""
        i = self._leading()
        return None if i is None else complex(self.eigenvalues[i])

    @property
    def leading_eigenvector(self) -> np.ndarray | None:
        """Its eigenvector (None without eigenvectors or without a leading eigenvalue)."""
        i = self._leading()
        return None if self.eigenvectors is None or i is None else self.eigenvectors[:, i]


def is_converged(rate, rate_error, *, rtol: float, atol: float) -> bool | None:
    """Whether a rate's discretisation error is within max(rtol |rate|, atol) (None: not estimated)."""
    if rate is None or rate_error is None or not math.isfinite(rate_error):
        return None
    return bool(rate_error <= max(rtol * abs(rate), atol))


def rate_verdict(rate, uncertainty=None, *, tol: float = 0.0,
                 converged: bool | None = None) -> str | None:
    """The verdict of a leading rate (see the module docstring).

    Parameters
    ----------
    rate : float or None
        The leading growth rate (neutral modes left out).
    uncertainty : float or None
        Its uncertainty (discretisation error, plus any error of where the
        state lies); None when not estimated.
    tol : float
        Rates within +-tol are never given a sign, >= 0.
    converged : bool or None
        Whether the discretisation error is below the method's resolution
        (:func:`is_converged`); None (not estimated) counts as converged.

    Returns
    -------
    str or None
        One of :data:`VERDICTS`, or None when there is no rate.
    """
    if rate is None or not math.isfinite(rate):
        return None
    u = 0.0 if uncertainty is None or not math.isfinite(uncertainty) else float(uncertainty)
    margin = max(float(tol), u)
    if abs(rate) > margin:
        return "stable" if rate < 0 else "unstable"
    return "not converged" if converged is False else "marginal"
