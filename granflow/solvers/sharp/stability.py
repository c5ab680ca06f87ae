"""sharp_stability: growth rates of a BVP steady state in the sharp-interface model.

For each of two resolutions (Chebyshev degree n and about 1.5 n) the BVP
state is taken onto the collocation grid and polished by Newton's method with
delta held (regular at folds of V and at extrema of S), the model is
linearised there with the interface position free and the wall held at the
polished state's V or S, and the rightmost eigenvalues of J v = sigma M v
(physical masses; the algebraic rows carry none) are computed densely
(at the finer degree, with ``check="near"``, only those next to the first
degree's leading eigenvalue, by shift-invert). The difference of the two
leading rates is the convergence estimate that the result carries.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...physics import boundary
from ...physics.material import check_range
from ...scenes.boundaries import DRIVES, check_layout
from ..linalg.modes import (
    LeadingMode,
    declared_neutral_modes,
    is_converged,
    leading_index,
    neutral_mask,
    rate_verdict,
)
from ..result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS, SteadyState, time_frame
from .frames import dilatant_operators, freeze_bed
from .grid import build_layout
from .model import BOTTOM_CONDITIONS, SharpModel
from .steady import initial_state, newton, wall_values

log = logging.getLogger(__name__)

__all__ = ["SharpStabilityResult", "sharp_stability", "linearise", "CHECKS"]

#: How the finer degree's eigenvalues are found (:func:`sharp_stability`, ``check``).
CHECKS = ("dense", "near")
#: With ``check="near"``, the first degree's eigenvalues within this fraction of the leading
#: one's modulus (at least 1) are looked for at the finer degree too.
_CLOSE = 1e-2


@dataclass
class SharpStabilityResult(LeadingMode):
    """Leading eigenvalues of a steady state in the sharp-interface model.

    Attributes
    ----------
    success : bool
        True when the steady state was polished at both resolutions, the
        eigenvalues were found and the leading rate agrees between them to
        ``rtol`` (or ``atol``).
    status : int
        0 success, 1 the leading rate is not converged to the tolerance,
        2 failure (Newton or the eigen-solver failed; no rate).
    message : str
        What happened.
    method : str
        "sharp".
    drive : str
        "velocity" or "stress".
    growth_rate : float or None
        Leading rate max Re(sigma) at the finer resolution (None on failure).
    growth_rate_coarse : float or None
        The same at the coarser resolution.
    rate_error : float or None
        |growth_rate - growth_rate_coarse|, the convergence estimate.
    converged : bool
        rate_error <= max(rtol |growth_rate|, atol).
    verdict : str or None
        "unstable", "stable", or, when |growth_rate| <= max(tol, rate_error),
        "marginal" (the rate converged: zero as far as it can be told) or
        "not converged" (:func:`granflow.solvers.linalg.modes.rate_verdict`).
    stable : bool or None
        True for "stable", False for "unstable", None otherwise.
    eigenvalues : ndarray
        Leading eigenvalues (finer resolution), by decreasing real part.
    eigenvectors : ndarray or None
        Their eigenvectors on the finer grid (unknowns of :class:`SharpModel`).
    neutral : ndarray of bool
        Which of ``eigenvalues`` are neutral modes declared by the model
        (``SharpModel.neutral_modes``; none in the default frame): the
        growth rate and the verdict leave them out.
    residual_norm : float
        Largest relative row residual of the polished steady state (finer grid).
    delta, V, S : float
        The polished steady state (finer grid).
    n : tuple of int
        The two Chebyshev degrees.
    seconds : float
        Wall time.
    info : dict
        Per resolution: unknowns, layout, Newton report, eigen method, the
        steady-state check against the BVP (dV, dS), all eigenvalues kept.
    """

    success: bool
    status: int
    message: str
    drive: str
    growth_rate: float | None = None
    growth_rate_coarse: float | None = None
    rate_error: float | None = None
    converged: bool = False
    verdict: str | None = None
    stable: bool | None = None
    eigenvalues: np.ndarray = field(default_factory=lambda: np.empty(0, complex))
    eigenvectors: np.ndarray | None = None
    neutral: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    residual_norm: float = math.nan
    delta: float = math.nan
    V: float = math.nan
    S: float = math.nan
    n: tuple = ()
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    method: str = "sharp"


    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no arrays but the eigenvalues as [re, im] pairs)."""
        def num(x):
            return None if x is None or not math.isfinite(x) else float(x)
        return dict(success=bool(self.success), status=int(self.status), message=self.message,
                    method=self.method, drive=self.drive, growth_rate=num(self.growth_rate),
                    growth_rate_coarse=num(self.growth_rate_coarse),
                    rate_error=num(self.rate_error), converged=bool(self.converged),
                    verdict=self.verdict, stable=self.stable,
                    eigenvalues=[[float(z.real), float(z.imag)] for z in self.eigenvalues],
                    neutral_eigenvalues=[[float(z.real), float(z.imag)]
                                         for z in self.eigenvalues[self.neutral]]
                    if self.neutral.size == self.eigenvalues.size else [],
                    delta=num(self.delta), V=num(self.V), S=num(self.S), n=list(self.n),
                    seconds=float(self.seconds), frame=self.info.get("frame"))


def _q_scale(scene, delta) -> float:
    """|Q| of the bed flux (13)/(25) at the interface (the unit of the flux conditions)."""
    yI = scene.h - delta
    return abs(float(boundary.bed_energy_flux(scene.pressure(yI), scene.switch_temperature(yI),
                                               scene.bed_L, scene.material)))


def linearise(state: SteadyState, n: int, drive: str = "velocity", bottom: str = "bed"):
    """The sharp model of ``state`` at Chebyshev degree ``n``, polished and linearised.

    The scene's frame (``options.frame``, ``options.bed_response``) is that
    of the linearisation (:mod:`~granflow.solvers.sharp.frames`); the steady state is the same in
    every frame.

    Returns
    -------
    dict with model (the linearised :class:`SharpModel`), x (its steady
    state), J (Eulerian Jacobian), M (mass diagonal; in the dilatant frame J
    and M are matrices with the fixed wall's position as one more, algebraic
    unknown), newton (report), wall (V, S, delta... of the polished state),
    ok (bool), message.
    """
    sc = state.scene
    lay = build_layout(sc.h, float(state.delta), sc.decay_length, n)
    scales = dict(u=float(state.V), S=float(state.S), Q=_q_scale(sc, float(state.delta)))
    polish = SharpModel(sc, lay, drive="velocity", free="V", V=float(state.V), bottom=bottom,
                        scales=scales)
    x, rep = newton(polish, initial_state(state, lay))
    out = dict(layout=lay, newton=rep, ok=bool(rep["converged"]), message=rep["message"])
    if not rep["converged"]:
        return out
    wall = wall_values(polish, x)
    if lay.has_interface:
        x[-1] = lay.yI0
    model = SharpModel(sc, lay, drive=drive, free="y_I", V=wall["V"], S=wall["S"], bottom=bottom,
                       scales=scales)
    opt = sc.options
    if opt.bed_response == "frozen" and not opt.bed_is_local:
        freeze_bed(model, x)
    with np.errstate(all="ignore"):
        J = model.eulerian_jacobian(x)
        M = model.mass(x)
        if opt.frame == "dilatant":
            J, M = dilatant_operators(model, x, J)
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(M))):
        out.update(ok=False, message="the Jacobian or the mass is not finite at the steady state")
        return out
    out.update(model=model, x=x, J=J, M=M, wall=wall)
    return out


def _check_state(state):
    if not isinstance(state, SteadyState):
        raise TypeError(f"state must be a granflow SteadyState, got {type(state).__name__}")
    if not state.success:
        raise ValueError(f"state must be a converged steady state (success=True); its message: "
                         f"{state.message}")
    if state.method != "bvp":
        raise ValueError(f"state must come from method='bvp' (the sharp model is linearised about "
                         f"the BVP state), got method={state.method!r}")
    if state.info.get("regime") == "no-bed":
        raise ValueError("state has no bed (the fast flow fills the gap): the sharp model joins a "
                         "fast flow to a bed and does not describe it")
    check_layout(state.scene, "sharp")
    if state.delta > 0 and "fast_layer" not in state.info:
        raise ValueError("state has fast flow but no fast_layer solution in its info")


def sharp_stability(state: SteadyState, *, drive: str = "velocity", n: int = 24,
                    n_check: int | None = None, k: int = 6, rtol: float = 1e-4,
                    atol: float = 1e-6, tol: float = 1e-8, bottom: str = "bed",
                    vectors: bool = True, check: str = "dense") -> SharpStabilityResult:
    """Linear stability of a BVP steady state in the sharp-interface model.

    Parameters
    ----------
    state : SteadyState
        A converged ``method="bvp"`` state (with or without fast flow).
    drive : {"velocity", "stress"}
        Wall held at the state's V (the paper's case) or at its S.
    n : int
        Chebyshev degree of each subdomain, in [8, 120].
    n_check : int, optional
        Second degree for the convergence estimate, in [8, 160], != n
        (default round(1.5 n)).
    k : int
        Leading eigenvalues returned, >= 1.
    rtol, atol : float
        The leading rate counts as converged when the two resolutions agree
        to max(rtol |rate|, atol); rtol in (0, 1), atol >= 0.
    tol : float
        Rates within +-max(tol, rate_error) of zero are "marginal", >= 0.
    bottom : {"bed", "adiabatic"}
        Condition at y = 0.
    vectors : bool
        Return the eigenvectors (finer grid).
    check : {"dense", "near"}
        How the finer degree's eigenvalues are found. "dense" (default): all
        of them, as at the first degree. "near" (what a verdict uses): the
        counterparts of the first degree's k leading eigenvalues, each one
        by shift-invert next to it
        (:func:`~granflow.solvers.linalg.eigen_near.nearest_eigenvalues`;
        about a seventh of the time of the dense solve at n_check = 1.5 n
        per eigenvalue, a conjugate pair counting once); the dense solve
        is done instead when the leading rate found so does not agree with
        the first degree's to ``rtol`` (so a rate that is not converged is
        judged exactly as with "dense"), when Arnoldi fails, when vectors are
        asked for, when the model declares neutral modes or when
        n_check < n. What "near" cannot see is a mode of the finer degree
        alone, far from the first degree's leading eigenvalues (farther than
        ``info["runs"][1]["eigen"]["radius"]`` from each); "dense" would
        report it as a rate that is not converged.

    Returns
    -------
    SharpStabilityResult
        It never raises for non-convergence: ``success``/``status``/``message``
        say what happened, and a failed analysis has ``growth_rate`` None.
    """
    t0 = time.perf_counter()
    _check_state(state)
    if drive not in DRIVES:
        raise ValueError(f"drive = {drive!r} is not allowed: choose one of {DRIVES}")
    if bottom not in BOTTOM_CONDITIONS:
        raise ValueError(f"bottom = {bottom!r} is not allowed: choose one of {BOTTOM_CONDITIONS}")
    n = int(check_range("n", n, 8, 120, low_open=False, high_open=False))
    n2 = int(round(1.5 * n)) if n_check is None else int(
        check_range("n_check", n_check, 8, 160, low_open=False, high_open=False))
    if n2 == n:
        raise ValueError(f"n_check = {n2} must differ from n = {n}")
    k = int(check_range("k", k, 1, 1000, low_open=False, high_open=False))
    rtol = check_range("rtol", rtol, 0.0, 1.0)
    atol = check_range("atol", atol, 0.0, math.inf, low_open=False)
    tol = check_range("tol", tol, 0.0, math.inf, low_open=False)
    if check not in CHECKS:
        raise ValueError(f"check = {check!r} is not allowed: choose one of {CHECKS}")
    from ..linalg.eigen import blas_threads, rightmost_eigenvalues

    runs = []
    for N in (n, n2):
        # one BLAS thread: the dense solves of a few hundred unknowns gain nothing from more,
        # and on a loaded machine the default threads made each verdict 2.5 times slower
        with blas_threads(1):
            lin = linearise(state, N, drive, bottom)
        run = dict(n=N, unknowns=lin["layout"].size, layout=lin["layout"].describe(),
                   newton=lin["newton"])
        runs.append(run)
        if not lin["ok"]:
            return _failed(state, drive, (n, n2), runs, t0,
                           f"steady state not polished at n = {N}: {lin['message']}")
        w = lin["wall"]
        run["steady_check"] = dict(dV=w["V"] - float(state.V), dS=w["S"] - float(state.S))
        directions = declared_neutral_modes(lin["model"], lin["x"])
        extra = 0 if directions is None else directions.shape[1]
        kk = min(k + extra, lin["layout"].size - 2)
        eig = None
        if (check == "near" and N == n2 and n2 > n and not vectors and directions is None):
            eig = _near(lin, runs[0], kk, rtol, atol)
            run["eigen_near"] = eig[1]
            eig = eig[0]
        if eig is None:
            eig = rightmost_eigenvalues(lin["J"], lin["M"], k=kk, method="dense",
                                        vectors=(vectors and N == n2) or directions is not None)
        run["eigen"] = dict(method=eig.method, success=eig.success, message=eig.message)
        if eig.method == "shift-invert":
            run["eigen"]["radius"] = eig.info["radius"]
        if not eig.success:
            return _failed(state, drive, (n, n2), runs, t0,
                           f"eigenvalues failed at n = {N}: {eig.message}")
        neutral = neutral_mask(eig.eigenvalues, eig.eigenvectors, directions)
        lead = leading_index(eig.eigenvalues, neutral)
        if lead is None:
            return _failed(state, drive, (n, n2), runs, t0,
                           f"no eigenvalue but the neutral ones at n = {N}")
        run.update(eigenvalues=eig.eigenvalues, vectors=eig.eigenvectors, wall=w,
                   neutral=neutral, lead=lead)
    g1 = float(runs[0]["eigenvalues"][runs[0]["lead"]].real)
    g2 = float(runs[1]["eigenvalues"][runs[1]["lead"]].real)
    err = abs(g2 - g1)
    converged = bool(is_converged(g2, err, rtol=rtol, atol=atol))
    verdict = rate_verdict(g2, err, tol=tol, converged=converged)
    w = runs[1]["wall"]
    status = STATUS_SUCCESS if converged else STATUS_NOT_CONVERGED
    msg = (f"leading rate {g2:.8g} converged: n = {n} and {n2} differ by {err:.2g}" if converged else
           f"leading rate not converged: {g1:.8g} at n = {n} against {g2:.8g} at n = {n2}")
    neutral = runs[1]["neutral"]
    if np.any(neutral):
        msg += ("; left out as neutral (declared by the model): " +
                ", ".join(f"{z:.3g}" for z in runs[1]["eigenvalues"][neutral]))
    vectors_out = runs[1].pop("vectors", None)
    if vectors_out is not None:               # the state's unknowns (not the dilatant frame's b)
        vectors_out = vectors_out[:runs[1]["unknowns"]]
    for r in runs:
        r["neutral"] = [bool(b) for b in r["neutral"]]
        r["eigenvalues"] = [[float(z.real), float(z.imag)] for z in r["eigenvalues"]]
        r.pop("vectors", None)
        r.pop("wall", None)
    res = SharpStabilityResult(
        success=bool(converged), status=status, message=msg, drive=drive, growth_rate=g2,
        growth_rate_coarse=g1, rate_error=err, converged=bool(converged), verdict=verdict,
        stable=None if verdict not in ("stable", "unstable") else verdict == "stable",
        eigenvalues=np.array([complex(*z) for z in runs[1]["eigenvalues"]]),
        eigenvectors=vectors_out if vectors else None, neutral=np.array(neutral, dtype=bool),
        residual_norm=float(runs[1]["newton"]["residual"]), delta=w["delta"], V=w["V"], S=w["S"],
        n=(n, n2), seconds=time.perf_counter() - t0,
        info=dict(runs=runs, bottom=bottom, frame=time_frame(state.scene)))
    log.info("sharp stability (%s): rate %.6g +- %.2g, %s", drive, g2, err, verdict)
    return res


def _near(lin, first, k, rtol, atol):
    """The finer degree's counterparts of the first degree's k leading eigenvalues, or None.

    One shift-invert per eigenvalue (a conjugate pair is one), each asking for
    the eigenvalue nearest it and for one more per eigenvalue of the first
    degree within ``_CLOSE`` of it (one close enough to overtake it): Arnoldi
    converges the one next to its shift at once, and each one farther away
    costs about ten times as much. None (then the dense solve) when a shift
    fails or the leading rate does not agree with the first degree's to ``rtol``.

    Returns (EigenResult or None, a note of what was tried).
    """
    from ..linalg.eigen import blas_threads
    from ..linalg.eigen_near import nearest_eigenvalues

    w1 = np.asarray(first["eigenvalues"])
    upper = w1[w1.imag >= 0]                 # a pair is looked for once, by its upper member
    shifts = [z for z in w1[:k] if z.imag >= 0 or np.conj(z) not in w1[:k]]
    found, solves, radius, eig = [], 0, 0.0, None
    with blas_threads(1):
        for z in shifts:
            close = int(np.sum(np.abs(upper - z) <= _CLOSE * max(abs(z), 1.0)))
            eig = nearest_eigenvalues(lin["J"], lin["M"], z,
                                      k=int(min(max(close, 1), lin["layout"].size - 2)))
            if not eig.success:
                return None, dict(shift=[z.real, z.imag], success=False, message=eig.message)
            solves += eig.info["linear_solves"]
            radius = max(radius, eig.info["radius"])
            for w in eig.eigenvalues:
                if not any(abs(w - f) <= 1e-10 * max(abs(f), 1.0) for f in found):
                    found.append(complex(w))
    found.sort(key=lambda w: (-w.real, -abs(w.imag)))
    note = dict(shifts=[[z.real, z.imag] for z in shifts], success=True, message="converged")
    g1, g2 = float(w1[first["lead"]].real), found[0].real
    if not is_converged(g2, abs(g2 - g1), rtol=rtol, atol=atol):
        note["message"] = (f"leading rate {g2:.8g} next to the shifts differs from {g1:.8g}: "
                           "the dense solve decides")
        return None, note
    eig.eigenvalues = np.array(found[:k])
    eig.info = dict(eig.info, radius=radius, linear_solves=solves, shifts=note["shifts"])
    return eig, note


def _failed(state, drive, ns, runs, t0, message):
    return SharpStabilityResult(success=False, status=STATUS_FAILED, message=message, drive=drive,
                                delta=float(state.delta), V=float(state.V), S=float(state.S),
                                n=ns, seconds=time.perf_counter() - t0, info=dict(runs=runs))
