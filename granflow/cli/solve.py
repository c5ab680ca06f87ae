"""``granflow solve``: the steady state of one scene.

Examples
--------
::

    granflow solve planar                          # the paper's planar case, BVP
    granflow solve annular --V 1 --json            # one JSON object on stdout
    granflow solve planar --g 0.5 --profile p.csv  # profiles y, u, nu, T, Q to a CSV file
    granflow solve annular --method transient      # the finite-volume solver
    granflow solve annular --method transient --engine fipy   # stepped by FiPy's sweeps
    granflow solve inclined --theta 24 --H 20 --json # flow down an incline (theta in degrees)

Exit codes: 0 converged, 1 the solver did not converge (the output says why),
2 bad input (one line on stderr naming the parameter), 4 the ``--profile``
could not be written (a full disk, a file-size limit, a read-only directory:
the result is printed all the same, one line on stderr says so, and a file of
that name before is as it was).
"""

from __future__ import annotations

import argparse
import logging
import sys
from dataclasses import fields

from .. import __version__, solvers
from ..solvers.options import DEFAULT_DX_FINE, TransientOptions
from ..solvers.result import SteadyState
from ..studies.sweeps.io import replace_file, write_error
from .common import (
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    UsageError,
    add_output_arguments,
    add_scene_arguments,
    check_output_path,
    number,
    positive_int,
    print_json,
    scalar_items,
    scene_from_args,
)

__all__ = ["add_parser", "run"]

log = logging.getLogger(__name__)

#: Advanced solver flags: (flag, solver option, type, help). The methods a flag
#: applies to, its choices and its defaults come from the options classes of
#: :data:`granflow.solvers.METHODS`.
SOLVER_FLAGS = (
    ("--tol", "tol", number,
     "convergence tolerance: residual of solve_bvp (bvp) or largest relative residual of "
     "the cell balances (transient)"),
    ("--max-nodes", "max_nodes", positive_int, "node budget of solve_bvp"),
    ("--bed-points", "bed_points", positive_int, "number of output points in the bed"),
    ("--max-steps", "max_steps", positive_int, "budget of time steps"),
    ("--n-cells", "n_cells", positive_int, "number of cells of the fine zone"),
    ("--mode", "mode", str,
     "pseudo (pseudo-transient continuation) or physical (true start-up dynamics first)"),
    ("--regime", "regime", str,
     "the state with fast flow to seek: above a bed, or filling a thin gap (no-bed); "
     "unset: a bed wherever the branch with one has not reached the fixed wall"),
    ("--engine", "engine", str,
     "numpy (Newton steps on the NumPy assembly of the terms) or fipy (FiPy's coupled sweeps "
     "of the FiPy terms, pseudo mode only)"),
    ("--max-seconds", "max_seconds", number,
     "wall-time budget of the stepping in seconds; the run then ends with its reason"),
)

#: Default of an option that its class leaves to the solver, in words.
_SOLVER_CHOICE = {"max_steps": ", ".join(f"{n} {m}" for m, n in TransientOptions.MAX_STEPS.items())
                  + f"; {TransientOptions.FIPY_MAX_STEPS} with --engine fipy",
                  "max_seconds": f"none for numpy, {TransientOptions.FIPY_MAX_SECONDS:g} for fipy",
                  "n_cells": f"spacing {DEFAULT_DX_FINE:g}, finer in a thin gap or under strong gravity",
                  "regime": "by the rule"}


def _methods_of(dest: str) -> tuple[str, ...]:
    """The methods whose options class has the option ``dest``."""
    return tuple(name for name, m in solvers.METHODS.items() if dest in m.options.names())


def _flag_help(dest: str, text: str) -> str:
    """The help of a solver flag: the methods it applies to and their defaults."""
    methods = _methods_of(dest)
    shown = []
    for name in methods:
        default = solvers.METHODS[name].options.defaults()[dest]
        value = _SOLVER_CHOICE.get(dest, "") if default is None else (
            f"{default:g}" if isinstance(default, float) else str(default))
        shown.append(f"{name} default {value}" if len(methods) > 1 else f"default {value}")
    return f"{' or '.join(methods)}: {text} ({'; '.join(shown)})"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``solve`` command."""
    p = subparsers.add_parser(
        "solve", help="steady state of one scene",
        description="Steady state (profiles u, nu, T, Q; delta; S) of one scene. Every "
                    "parameter defaults to the paper's value for the scene.",
        epilog="Exit codes: 0 converged, 1 not converged (the output says why), "
               "2 bad input, 4 the --profile could not be written (the result is printed).")
    add_scene_arguments(p)
    p.add_argument("--method", choices=tuple(solvers.METHODS), default="bvp",
                   help="; ".join(f"{name}: {m.summary}" for name, m in solvers.METHODS.items())
                        + " (default bvp)")
    add_output_arguments(p)
    p.add_argument("--profile", metavar="FILE.csv",
                   help="write the profiles y, u, nu, T, Q over [0, h] to this CSV file "
                        "(only when the solver converged)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show the progress of a transient run on stderr (default: when "
                        "stderr is a terminal)")
    adv = p.add_argument_group("advanced solver options (each names the methods it applies to)")
    for flag, dest, typ, text in SOLVER_FLAGS:
        choices = {m.options.CHOICES[dest] for m in solvers.METHODS.values()
                   if dest in m.options.CHOICES}
        kw = dict(choices=choices.pop()) if choices else {}
        adv.add_argument(flag, dest=dest, type=typ, default=None, help=_flag_help(dest, text), **kw)
    return p


def _solver_options(args: argparse.Namespace) -> dict:
    given = [(flag, dest, _methods_of(dest)) for flag, dest, _, _ in SOLVER_FLAGS
             if getattr(args, dest, None) is not None]
    wrong = [f"{flag} applies to --method {' or '.join(methods)} only"
             for flag, _, methods in given if args.method not in methods]
    if wrong:
        raise UsageError("; ".join(wrong) + f", not to --method {args.method}")
    return {dest: getattr(args, dest) for _, dest, _ in given}


class _Progress:
    """One self-overwriting status line on stderr for a transient run."""

    def __init__(self, stream):
        self.stream = stream
        self.shown = False

    def __call__(self, report) -> None:
        try:
            parts = [f"step {int(report['step'])}"]
            for key, fmt in (("residual", ".2e"), ("delta", ".4g"), ("S", ".5g")):
                value = report.get(key)
                if value is not None:
                    parts.append(f"{key} {float(value):{fmt}}")
        except (KeyError, TypeError, ValueError):
            return  # a report without the expected fields: show nothing rather than fail
        self.stream.write("\rgranflow solve: " + "  ".join(parts) + "   ")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def run(args: argparse.Namespace) -> int:
    """Solve, print the outcome and return the exit code."""
    scene = scene_from_args(args)
    check_output_path("--profile", args.profile)
    options = _solver_options(args)
    progress = None
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    if args.method == "transient" and show:
        progress = options["callback"] = _Progress(sys.stderr)
    log.info("solving %r with method %s", scene, args.method)
    try:
        result = solvers.solve(scene, method=args.method, **options)
    finally:
        if progress is not None:
            progress.close()

    written = failed = None
    if args.profile is not None:
        if result.success:
            try:             # atomic: a file of that name before is intact if this fails
                replace_file(args.profile, [result.csv_text()])
                written = args.profile
            except OSError as exc:
                failed = write_error(args.profile, "the profile", exc,
                                     "a file of that name before is as it was")
        else:
            print(f"granflow solve: profile not written to {args.profile!r}: the solver did "
                  "not converge", file=sys.stderr)

    if args.json:
        out = result.summary()
        out["version"] = __version__
        out["profile"] = written
        out["info"] = scalar_items(result.info)
        print_json(out)
    else:
        print(format_table(result, written))
    if failed is not None:       # the result is printed; the profile's failure is the exit code
        raise failed
    return EXIT_OK if result.success else EXIT_NOT_CONVERGED


def format_table(result: SteadyState, profile: str | None = None) -> str:
    """A short human-readable account of a result."""
    s = result.summary()
    sc = result.scene
    m = sc.material
    state = "converged" if result.success else f"NOT CONVERGED (status {result.status})"
    outcome = (result.message if result.message.lower().startswith(state.lower())
               else f"{state}: {result.message}")
    geometry = ", ".join(f"{k} = {v:g}" for k, v in sc._args().items()
                         if isinstance(v, (int, float)) and not isinstance(v, bool))
    if sc.outcome_keys:
        lo, hi = s["theta_min"], s["theta_max"]
        geometry += f" (window of steady flow {lo:.4g} to {hi:.4g} deg; units d, (g d)^1/2, rho_p g d)"
    rows = [
        ("scene", f"{sc.kind}: {geometry}"),
        ("material", f"e = {m.e:g}, eps = {m.eps:.6g}, nu_c = {m.nu_c:g}, nu_E = {m.nu_E:g}, "
                     f"psi = {m.psi:.6g}, B = {m.B:.6g}, g0 = {m.g0}"
                     + (f", mu = {m.mu:g}" if m.mu is not None else "")),
        ("g0", s["g0_source"]),
        ("eps", s["eps_source"]),
        ("options", ", ".join(f"{f.name} = {s[f.name]}" for f in fields(sc.options))),
        ("method", result.method),
        ("outcome", outcome),
    ]
    if result.success and sc.outcome_keys:
        what = dict(u_surface="velocity at the free surface", u_mean="depth average (1/H) int u dy",
                    u_slip="slip at the base, Eq. (11)", mass_flux="int nu u dy",
                    hold_up="int nu dy", froude="u_mean / (H cos theta)^1/2")
        rows += [(k, f"{s[k]:.6g}   ({what.get(k, k)})") for k in sc.outcome_keys]
        rows.append(("S", f"{result.S:.6g}   (shear stress on the base, p(0) tan theta)"))
    elif result.success:
        rows += [
            ("delta", f"{result.delta:.6g}   (thickness of the fast flow)"),
            ("S", f"{result.S:.6g}   (shear stress at the moving wall)"),
            ("u_slip", f"{result.u_slip:.6g}   (wall slip, V - u_wall)"),
            ("u_wall", f"{result.u_wall:.6g}"),
            ("nu_wall", f"{result.nu_wall:.6g}"),
            ("T_wall", f"{result.T_wall:.6g}"),
        ]
    rows.append(("seconds", f"{result.seconds:.3g}"))
    if profile is not None:
        rows.append(("profile", f"{profile} ({result.y.size} points: y, u, nu, T, Q)"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
