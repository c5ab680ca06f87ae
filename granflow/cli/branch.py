"""``granflow branch``: every steady state over a range of V, with folds and the onset of fast flow.

Examples
--------
::

    granflow branch planar --V-min 0.3 --V-max 1            # a table of points and folds
    granflow branch annular --V-min 0.05 --V-max 6 --json   # one JSON object on stdout
    granflow branch planar --V-min 0.3 --V-max 1 --out b.csv  # rerun: resumes from b.csv

With ``--json`` the object holds ``points`` (each with ``V``, ``delta``, ``S``,
``branch``: 0 the state without fast flow, 1, 2, ... the fast-flow branches,
``segment`` ("bed", "lower": between the onset and the fold, delta below the
fold's, or "upper"), ``piece`` (the index of the monotone piece), ``kind``,
``stable``, ``growth_rate``, ``verdict`` and ``method``), ``folds`` (each with
``V``, ``delta``, ``S``), ``hopf_points`` (where the leading rate crosses
zero: a complex pair, or a real eigenvalue, with its accuracy), ``onset``,
``decreasing_segments`` and ``stability_ranges`` (the sliver between a fold
and its Hopf point is a range of its own). The verdicts are the linear stability under the
velocity-driven wall (``--drive stress``: a wall held at the state's S), by
the sharp-interface reference (``--method sharp``, the default: converged to
about 1e-6 and regular at folds) or the finite-volume model of the transient
solver (``--method fv``, on a mesh whose fine zone follows delta; ``--dx-fine``
bounds its spacing); ``stable`` is null where no verdict could be given or
with ``--no-stability``.

``granflow stability planar --V 0.43`` lists every steady state at one V
(here three: delta = 0 and two fast-flow states on both sides of the fold),
each with its segment, verdict and growth rate.

With ``--out`` each point goes to the file as it is found, and a rerun of the
same command after an interruption (Ctrl-C, kill -9) resumes from it: the
solves and verdicts logged in the file are read back, not computed again.
A file written by the command with other arguments is refused (exit 2). A
file written by granflow before file format 2 (no format in its log) with the
same arguments is read: its solves are read back, its verdicts computed again.

Exit codes: 0 the branch was traced over the range, 1 the trace stopped early
(the output says why), 2 bad input (also an ``--out`` that cannot be written,
found before any solve), 4 the ``--out`` file could not be written on the way (a
full disk, a file-size limit: one line says so; what was written before is
intact and a rerun resumes from it).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from .. import __version__
from ..physics.material import check_range
from ..solvers.result import STATUS_SUCCESS
from ..studies.stability.fv_states import fitted_mesh
from ..studies.stability.verdicts import METHODS as STABILITY_METHODS
from ..studies.stability.verdicts import SHARP_N
from .common import (
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    WALL_SCENES,
    UsageError,
    add_output_arguments,
    add_scene_arguments,
    number,
    positive_int,
    print_json,
    scene_from_args,
)

__all__ = ["add_parser", "run"]

log = logging.getLogger(__name__)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``branch`` command."""
    p = subparsers.add_parser(
        "branch", help="every steady state over a range of V, through folds",
        description="Trace the steady states of one scene over V_min <= V <= V_max: the "
                    "state without fast flow (delta = 0) and every fast-flow branch, with a "
                    "parametrisation that passes folds; report folds (where V turns back) "
                    "and the onset of the fast flow. Other parameters default to the paper's.",
        epilog="Exit codes: 0 traced, 1 the trace stopped early, 2 bad input, 4 --out "
               "could not be written (what was written before is intact).")
    add_scene_arguments(p, with_V=False, scenes=WALL_SCENES)
    rng = p.add_argument_group("range")
    rng.add_argument("--V-min", dest="V_min", type=number, required=True, metavar="A",
                     help="smallest wall velocity")
    rng.add_argument("--V-max", dest="V_max", type=number, required=True, metavar="B",
                     help="largest wall velocity")
    rng.add_argument("--drive", choices=("velocity", "stress"), default="velocity",
                     help="how the wall is driven in the stability analysis: at the state's V "
                          "(default) or at its wall stress S")
    add_output_arguments(p)
    p.add_argument("--out", metavar="FILE.csv",
                   help="write each point (V, delta, S, branch, segment, piece, kind, stable, "
                        "growth_rate, verdict) to this CSV file as it is found, flushed to disk; "
                        "at the end it holds the table with folds, Hopf points and onset as "
                        "comment lines, followed by '# log' lines. "
                        "Rerunning the same command resumes from the file: what its log holds "
                        "is read back, not computed again")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show each point as it is found on stderr (default: when stderr is a "
                        "terminal)")
    p.add_argument("--no-stability", dest="stability", action="store_false",
                   help="skip the linear stability verdicts (stable and growth_rate are then null)")
    _add_stability_arguments(p)
    adv = p.add_argument_group("advanced")
    adv.add_argument("--max-step", dest="max_step", type=number, default=None,
                     help="largest arclength step in (delta, V) (default 0.25)")
    adv.add_argument("--max-points", dest="max_points", type=positive_int, default=None,
                     help="bound on the traced points (default 2000)")

    q = subparsers.add_parser(
        "stability", help="every steady state at one V, with its stability verdict",
        description="List every steady state of one scene at the wall velocity --V: the state "
                    "without fast flow (when it exists) and each fast-flow state, on both "
                    "sides of any fold, each with its linear-stability verdict.",
        epilog="Exit codes: 0 at least one state found, 1 none converged, 2 bad input.")
    add_scene_arguments(q, scenes=WALL_SCENES)
    q.add_argument("--drive", choices=("velocity", "stress"), default="velocity",
                   help="how the wall is driven in the stability analysis: at the state's V "
                        "(default) or at its wall stress S")
    _add_stability_arguments(q)
    add_output_arguments(q)
    return p


def _add_stability_arguments(parser) -> None:
    """``--method``, ``--check-resolution``, ``--dx-fine``, ``--fine-depth``, ``--n``."""
    g = parser.add_argument_group("stability analysis")
    g.add_argument("--method", choices=STABILITY_METHODS, default="sharp",
                   help="sharp: the sharp-interface reference (default; Chebyshev collocation "
                        "about the BVP state, converged to about 1e-6, regular at folds); fv: "
                        "the finite-volume model of the transient solver, on a mesh whose fine "
                        "zone follows delta")
    g.add_argument("--check-resolution", action="store_true",
                   help="repeat each verdict at twice the resolution (fv: half the spacing, "
                        "sharp: twice the degree, 2 N with its own check at 3 N) and report "
                        "whether the rates agree within 10 %%")
    g.add_argument("--dx-fine", dest="dx_fine", type=number, default=None, metavar="DX",
                   help="fv: largest fine-zone spacing, in (0, 1] (default min(0.1, "
                        "max(delta/32, 0.001))); the spacing is fitted so that the interface "
                        "lies 3/4 down its cell")
    g.add_argument("--fine-depth", dest="fine_depth", type=number, default=None, metavar="D",
                   help="fv: depth of the fine zone below the moving wall (default delta + 24 "
                        "spacings)")
    g.add_argument("--n", dest="n", type=positive_int, default=None, metavar="N",
                   help=f"sharp: Chebyshev degree of each subdomain, in [8, 120] (default "
                        f"{SHARP_N}; each verdict's rate error compares N with 1.5 N, and "
                        "--check-resolution repeats the verdict at 2 N)")


def _stability_options(args) -> dict:
    """The options of point_stability from the flags (UsageError for a flag of the other method)."""
    opts = {}
    for flag, name, method in (("--dx-fine", "dx_fine", "fv"), ("--fine-depth", "fine_depth", "fv"),
                               ("--n", "n", "sharp")):
        value = getattr(args, name, None)
        if value is None:
            continue
        if args.method != method:
            raise UsageError(f"{flag} applies to --method {method}, not to --method {args.method}")
        opts[name] = value
    # the ranges, checked before any solve (ValueError naming the parameter)
    if "n" in opts:
        check_range("n", opts["n"], 8, 120, low_open=False, high_open=False)
    fitted_mesh(1.0, opts.get("dx_fine"), opts.get("fine_depth"))
    return opts


def run(args: argparse.Namespace) -> int:
    """Run ``branch`` or ``stability`` (dispatch on ``args.command``) and return the exit code."""
    if getattr(args, "command", "branch") == "stability":
        return run_stability(args)
    from ..studies.branches.branch import branch

    scene = scene_from_args(args)
    check_writable("--out", args.out)
    opts = _stability_options(args)
    kw = {k: getattr(args, k) for k in ("max_step", "max_points") if getattr(args, k) is not None}
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    progress = _Progress(sys.stderr) if show else None
    log.info("tracing %r over V in [%g, %g]", scene, args.V_min, args.V_max)
    try:
        res = branch(scene, args.V_min, args.V_max, parameter="V",
                     stability=args.method if args.stability else False,
                     check_resolution=args.check_resolution, drive=args.drive,
                     stability_options=opts, out=args.out, callback=progress, **kw)
    finally:
        if progress is not None:
            progress.close()
    if args.json:
        out = res.to_dict()
        out["version"] = __version__
        out["out"] = args.out
        out["read_back"] = int(res.info.get("replayed", 0))
        out["stability"] = (_describe(args) if args.stability else "not computed (--no-stability)")
        out["method"] = args.method if args.stability else None
        print_json(out)
    else:
        print(format_table(res, args.out))
    return EXIT_OK if res.status == STATUS_SUCCESS else EXIT_NOT_CONVERGED


def check_writable(flag: str, path: str | None) -> None:
    """Raise UsageError unless ``path`` can be opened for appending (before any solve).

    The file is opened, not merely checked with ``os.access`` (which is always
    true for root); one created by the check is removed again.
    """
    if path is None:
        return
    existed = os.path.exists(path)
    try:
        with open(path, "a", encoding="utf-8"):
            pass
    except OSError as exc:
        raise UsageError(f"{flag} = {path!r} cannot be written: "
                         f"{exc.strerror or type(exc).__name__}") from None
    if not existed:
        os.remove(path)


class _Progress:
    """One self-overwriting line on stderr per point found."""

    def __init__(self, stream):
        self.stream = stream
        self.points = self.read_back = 0

    def __call__(self, point: dict) -> None:
        self.points += 1
        self.read_back += bool(point.get("resumed"))
        verdict = f", {point['verdict']}" if point.get("verdict") else ""
        if point.get("kind", "point") != "point":
            verdict += f" ({point['kind']})"
        back = f" ({self.read_back} read back)" if self.read_back else ""
        self.stream.write(f"\rgranflow branch: {self.points} points{back}; V = {point['V']:.5g}, "
                          f"delta = {point['delta']:.4g}, branch {point['branch']}{verdict}   ")
        self.stream.flush()

    def close(self) -> None:
        if self.points:
            self.stream.write("\n")
            self.stream.flush()


def format_table(res, out: str | None = None) -> str:
    """A short human-readable account of a branch."""
    sc = res.scene
    lines = [f"scene    {sc.kind}: h = {sc.h:g}" + (f", g = {sc.g:g}" if sc.has_gravity else ""),
             f"outcome  {'traced' if res.success else 'STOPPED EARLY'}: {res.message}",
             f"points   {len(res)} ({res.info.get('solves', 0)} BVP solves, {res.seconds:.3g} s)",
             "", f"{'V':>10} {'delta':>10} {'S':>10} {'branch':>6} {'segment':>7} "
                 f"{'piece':>5} {'kind':>6} {'verdict':>13} {'growth':>10}"]
    verdicts = res.info.get("stability") or [{}] * len(res)
    labels = res.segment_labels()
    for i in range(len(res)):
        v = verdicts[i].get("verdict") or ("-" if not verdicts[i] else "none")
        g = res.growth_rate[i]
        lines.append(f"{res.V[i]:10.5g} {res.delta[i]:10.5g} {res.S[i]:10.5g} "
                     f"{res.branch[i]:6d} {labels[i]:>7} {res.piece[i]:5d} {res.kinds[i]:>6} "
                     f"{v:>13} " + (f"{g:10.4g}" if g == g else f"{'-':>10}"))
    lines.append("")
    for f in res.fold_points:
        lines.append(f"fold     V = {f.V:.7f} (V {f.extremum}), delta = {f.delta:.5g}, S = {f.S:.5g}, "
                     f"branch {f.branch}")
    for f in res.folds:
        if f.kind != "fold":
            lines.append(f"{f.kind:<8} V = {f.V:.7f}, delta = {f.delta:.5g}, S = {f.S:.5g}")
    if not res.fold_points:
        lines.append("fold     none in the range")
    for c in res.hopf_points:
        what = (f"hopf     V = {c.V:.7f}, delta = {c.delta:.5g}, frequency = {c.frequency:.4g}"
                if c.kind == "hopf" else f"crossing V = {c.V:.7f}, delta = {c.delta:.5g} (a real "
                "eigenvalue)")
        lines.append(f"{what}, branch {c.branch} ({c.segment}): the leading rate crosses zero, "
                     f"located to {c.accuracy:.1g} in V" + ("" if c.converged else " (NOT converged)"))
    o = res.onset
    if o is not None:
        lines.append(f"onset    fast branch reaches delta -> 0 at V = {o.fast_end:.6g} (S = "
                     f"{o.fast_end_S:.5g}); the state without fast flow ends at V = "
                     f"{o.no_fast_end:.6g} (S = {o.no_fast_S:.5g}); "
                     f"{'connected' if o.connected else 'not connected'}")
    dec = res.decreasing_segments()
    lines.append("delta falls as V grows on: " + (", ".join(f"[{a:.5g}, {b:.5g}]" for a, b in dec)
                                                  if dec else "nowhere in the range"))
    if res.info.get("stability") is None:
        lines.append("stability: not computed (--no-stability)")
    else:
        lines.append(f"stability: method {res.info.get('stability_method')}")
        if not res.hopf_points:
            lines.append("hopf     no crossing of zero by the leading rate in the range")
        for r in res.stability_ranges():
            lines.append(f"branch {r['branch']} {r['segment']}: {r['verdict'] or 'no verdict'} for "
                         f"V in [{r['from']:.7g}, {r['to']:.7g}] ({r['points']} points; from "
                         f"{r['ends'][0]} to {r['ends'][1]})")
    if out:
        lines.append(f"written  {out}")
    return "\n".join(lines)


def _describe(args) -> str:
    what = ("the sharp-interface reference" if args.method == "sharp"
            else "the finite-volume model of the transient solver")
    return f"linear stability by {what} ({args.drive}-driven wall)"


def run_stability(args: argparse.Namespace) -> int:
    """``granflow stability``: every steady state at one V, with its segment and verdict."""
    from ..studies.branches.branch import states_at
    from ..studies.stability.verdicts import point_stability

    scene = scene_from_args(args)
    opts = _stability_options(args)
    states = states_at(scene)
    rows = []
    for r in states:
        try:
            v = point_stability(r, method=args.method, check_resolution=args.check_resolution,
                                drive=args.drive, **opts)
        except ValueError as exc:       # a state this method does not take: its reason
            v = dict(method=args.method, drive=args.drive, message=str(exc))
        row = dict(V=r.scene.V, delta=r.delta, S=r.S, segment=r.info.get("segment"),
                   regime=r.info.get("regime", "bed"),
                   fast_flow=bool(r.delta > 0), u_slip=r.u_slip, T_wall=r.T_wall,
                   stable=v.get("stable"), growth_rate=v.get("growth_rate"),
                   verdict=v.get("verdict"), method=v.get("method"), drive=v.get("drive"),
                   rate_error=v.get("rate_error"), rate_uncertainty=v.get("rate_uncertainty"),
                   frequency=v.get("frequency"), eigenvalues=v.get("eigenvalues"),
                   seconds=v.get("seconds"), note=v.get("message"))
        if "rates_seen" in v:
            row["rates_seen"] = v["rates_seen"]
        if args.method == "fv":
            row.update({k: v.get(k) for k in ("delta_discrete", "S_discrete", "n", "dx_fine",
                                              "fine_depth", "eigen_method")})
        if args.check_resolution:
            row.update({k: v.get(k) for k in ("growth_rate_2x", "verdict_2x", "rate_difference",
                                              "resolution_converged")})
        rows.append(row)
    why = None
    if not rows:                        # the reason: what the cold solve at V said
        from ..solvers.bvp.solve import solve_bvp
        why = f"no steady state converged at V = {scene.V:g}: {solve_bvp(scene).message}"
    if args.json:
        print_json(dict(scene=scene.describe(), version=__version__, method=args.method,
                        drive=args.drive, states=rows, stability=_describe(args),
                        **({"message": why} if why else {})))
    else:
        sc = scene
        print(f"scene    {sc.kind}: h = {sc.h:g}, V = {sc.V:g}"
              + (f", g = {sc.g:g}" if sc.has_gravity else ""))
        print(f"states   {len(rows)}; {_describe(args)}" + (f"; {why}" if why else ""))
        print(f"{'delta':>10} {'S':>10} {'segment':>8} {'u_slip':>10} {'T_wall':>11} "
              f"{'verdict':>13} {'growth':>10} {'+-':>8}")
        for r in rows:
            g, u = r["growth_rate"], r["rate_uncertainty"]
            note = ("" if r["verdict"] in ("stable", "unstable", "marginal")
                    else f"  ({r['note']})")
            print(f"{r['delta']:10.5g} {r['S']:10.5g} {r['segment'] or '-':>8} {r['u_slip']:10.4g} "
                  f"{r['T_wall']:11.4g} {r['verdict'] or 'none':>13} "
                  + (f"{g:10.4g}" if g is not None else f"{'-':>10}")
                  + (f" {u:8.2g}" if u is not None else f" {'-':>8}") + note)
    return EXIT_OK if rows else EXIT_NOT_CONVERGED
