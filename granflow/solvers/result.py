"""The result object shared by every solver (modelled on SciPy's OptimizeResult)."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenes.base import Scene

__all__ = ["SteadyState", "STATUS_SUCCESS", "STATUS_NOT_CONVERGED", "STATUS_FAILED", "time_frame",
           "NEUTRAL_MODE_REMOVED"]

#: The solver converged.
STATUS_SUCCESS = 0
#: The iteration budget (steps, nodes, time) ran out before convergence.
STATUS_NOT_CONVERGED = 1
#: The solver stopped for another reason (singular system, non-finite values...).
STATUS_FAILED = 2


#: How the stability methods treat the dilatant frame's neutral mode (said in every result).
NEUTRAL_MODE_REMOVED = ("removed: the mass is held, the fixed wall's position is an algebraic "
                        "unknown of the eigenproblem")


def time_frame(scene: Scene) -> dict[str, str]:
    """The time-dependent frame of a rate: frame, bed_response and how a neutral mode is treated.

    A frame changes no steady state; it is recorded with every growth rate
    (docs/guide/time-dependent-frames.md).
    """
    opt = scene.options
    return dict(frame=opt.frame,
                bed_response="no effect (kinetic bed: local)" if opt.bed_is_local
                else opt.bed_response,
                neutral_mode=NEUTRAL_MODE_REMOVED if opt.frame == "dilatant" else "none")


@dataclass
class SteadyState:
    """A steady state of a scene, with its profiles over the whole gap [0, h].

    Attributes
    ----------
    success : bool
        True when the solver converged; profiles are then finite.
    status : int
        0 converged, 1 budget exhausted, 2 other failure.
    message : str
        What happened, in words.
    method : str
        ``"bvp"`` or ``"transient"``.
    scene : Scene
        The scene solved.
    delta : float
        Thickness of the fast flow (0 when nu >= nu_E everywhere).
    S : float
        Shear stress at the moving wall.
    u_slip : float
        Wall slip u_B of Eq. (11), V - u(h).
    y, u, nu, T, Q : ndarray
        Profiles over [0, h], bed included, y increasing. Deep in a thick bed
        T underflows to 0 in floating point: ``log_T`` keeps it.
    p : ndarray
        The pressure profile (the scene's, or the solved one with the
        centrifugal pressure); filled from the scene when not given.
    log_T : ndarray
        ln T, finite everywhere (filled from T when not given).
    seconds : float
        Wall time of the solve itself.
    info : dict
        Solver-specific diagnostics (iterations, residuals, mesh size...).
    """

    success: bool
    status: int
    message: str
    method: str
    scene: Scene
    delta: float = math.nan
    S: float = math.nan
    u_slip: float = math.nan
    y: np.ndarray = field(default_factory=lambda: np.empty(0))
    u: np.ndarray = field(default_factory=lambda: np.empty(0))
    nu: np.ndarray = field(default_factory=lambda: np.empty(0))
    T: np.ndarray = field(default_factory=lambda: np.empty(0))
    Q: np.ndarray = field(default_factory=lambda: np.empty(0))
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    p: np.ndarray = field(default_factory=lambda: np.empty(0))
    log_T: np.ndarray = field(default_factory=lambda: np.empty(0))

    def __post_init__(self) -> None:
        y = np.asarray(self.y, dtype=float)
        if y.size and np.size(self.p) == 0 and self.scene.pressure_is_known:
            self.p = np.asarray(self.scene.pressure(y), dtype=float)
        if np.size(self.T) and np.size(self.log_T) == 0:
            with np.errstate(divide="ignore", invalid="ignore"):
                self.log_T = np.log(np.asarray(self.T, dtype=float))
        if self.success:
            arrays = (self.y, self.u, self.nu, self.T, self.Q, self.p, self.log_T)
            scalars = (self.delta, self.S, self.u_slip)
            if not (all(np.all(np.isfinite(a)) for a in arrays)
                    and all(math.isfinite(s) for s in scalars)):
                # Never pass non-finite values off as an answer.
                self.success = False
                self.status = STATUS_FAILED
                self.message = "non-finite values in the solution: " + self.message

    # -- wall values ---------------------------------------------------------------
    @property
    def u_wall(self) -> float:
        """Velocity of the grains at the moving wall, u(h) = V - u_B."""
        return float(self.u[-1]) if self.u.size else math.nan

    @property
    def nu_wall(self) -> float:
        """Volume fraction at the moving wall."""
        return float(self.nu[-1]) if self.nu.size else math.nan

    @property
    def T_wall(self) -> float:
        """Granular temperature at the moving wall."""
        return float(self.T[-1]) if self.T.size else math.nan

    @property
    def V(self) -> float:
        return self.scene.V

    @property
    def nu_gap(self) -> np.ndarray:
        """nu_c - nu at every point, from p and ln T without cancellation.

        Deep in the bed ``nu`` equals ``nu_c`` in floating point; this stays
        accurate and positive there, down to where it underflows with T
        (below about 1e-308: :attr:`log_nu_gap` is finite everywhere). Under
        the Carnahan-Starling g0 a cold bed is jammed at nu_c, and it is 0 there.
        """
        return np.exp(self.log_nu_gap)

    @property
    def log_nu_gap(self) -> np.ndarray:
        """ln(nu_c - nu) at every point, finite however small T is (-inf where nu is jammed at nu_c)."""
        from ..physics.closures import nu_from_log_temperature
        with np.errstate(under="ignore"):
            return nu_from_log_temperature(self.p, self.log_T, self.scene.material)[2]

    @property
    def T_underflow(self) -> float:
        """Height below which T underflows to 0 (-inf when it does nowhere)."""
        zero = np.nonzero(np.asarray(self.T) == 0.0)[0]
        return float(self.y[zero[-1]]) if zero.size else -math.inf

    def summary(self) -> dict[str, Any]:
        """The scalar outcome as a JSON-ready dict (the CLI's ``--json`` keys).

        When the solver did not converge the state values are None: the last
        iterate of a failed run is not an answer (it stays in the attributes).
        ``regime`` is the kind of state (``info["regime"]``: "bed", "no-bed",
        "no-fast-flow"), None when the solver does not say. A scene may add
        its own scalars (:meth:`Scene.outcomes`: the incline's u_surface,
        u_mean, mass_flux, hold_up, froude), None as well when not converged.
        """
        d = self.scene.describe()
        ok = bool(self.success)
        d.update(
            success=ok, status=int(self.status), message=self.message,
            method=self.method, delta=_num(self.delta) if ok else None,
            S=_num(self.S) if ok else None, u_slip=_num(self.u_slip) if ok else None,
            u_wall=_num(self.u_wall) if ok else None, nu_wall=_num(self.nu_wall) if ok else None,
            T_wall=_num(self.T_wall) if ok else None, seconds=float(self.seconds),
            g=getattr(self.scene, "g", 0.0), regime=self.info.get("regime") if ok else None,
        )
        extra = self.scene.outcomes(self) if ok else dict.fromkeys(self.scene.outcome_keys)
        d.update({k: _num(v) if ok else None for k, v in extra.items()})
        return d

    def to_csv(self, path) -> None:
        """Write the profiles y, u, nu, T, Q, one row per point, with a header (:meth:`csv_text`)."""
        with open(path, "w", newline="") as fh:
            fh.write(self.csv_text())

    def csv_text(self) -> str:
        """The text of :meth:`to_csv`: a ``#`` line with the summary, then y, u, nu, T, Q."""
        fh = io.StringIO()
        fh.write("# granflow steady state: " + ", ".join(
            f"{k}={v}" for k, v in self.summary().items() if k != "message") + "\n")
        w = csv.writer(fh, lineterminator="\r\n")
        w.writerow(["y", "u", "nu", "T", "Q"])
        for row in zip(self.y, self.u, self.nu, self.T, self.Q):
            w.writerow([repr(float(v)) for v in row])
        return fh.getvalue()

    def __repr__(self) -> str:
        return (f"SteadyState(success={self.success}, method={self.method!r}, "
                f"delta={self.delta:.6g}, S={self.S:.6g}, message={self.message!r})")


def _num(x):
    """A float for JSON, or None when it is not finite."""
    x = float(x)
    return x if math.isfinite(x) else None
