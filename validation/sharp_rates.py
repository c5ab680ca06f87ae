"""Stored sharp-interface growth rates, and a check that the current code reproduces them.

Run::

    python validation/sharp_rates.py            # check against the stored rates (1e-8 relative)
    python validation/sharp_rates.py --record   # write the stored rates from the current code

The rates are those of a stability verdict (``sharp_stability`` at the
verdict's degree, n = 16 checked at 24; both rates are stored) at

* the acceptance points of the stability study, lower segment: planar
  (h = 70, g = 0.05) V = 0.42249, 0.42774, 0.43689 and annular (h = 50)
  V = 0.37803, 0.38101;
* upper-branch states at V = 0.45 and 1.0 of each scene, the state without
  fast flow at V = 0.05 (the bed up to the wall), and the Hopf points of
  ``validation/results/hopf_points.json``;

under both drives, in the default frame and with ``frame="dilatant"`` and
``bed_response="frozen"``, and at two points in the variants
``interface_L="bed"`` and ``correlation_length="floor"``. Each state is the
BVP with delta prescribed (tol 1e-10), so it does not depend on a branch
trace; the deltas are stored with the rates.

The check runs both ways of finding the finer degree's eigenvalues
(``check="dense"``, and ``"near"``: shift-invert next to the first degree's
leading eigenvalue, what a verdict uses). A change to the linearisation or
the eigen-solver of the sharp method (faster Jacobians, eigenvalues reused
between the two degrees) must leave
every rate unchanged to 1e-8 relative (absolute 1e-10 for rates near zero),
or, where the rate itself is not determined that well, within three times
its round-off floor: the largest change of the rate at n = 24 when every
entry of the Jacobian is multiplied by (1 + 1e-12 z), z standard normal
(four draws; 1e-12 is the entry-wise difference between two evaluation
orders of the same finite differences, measured). The floor is large where
the eigenproblem is ill-conditioned: the states without fast flow (entries
spanning twelve decades) and rates that cross zero. The script exits with
status 1 and lists the cases that moved more.
Writes (``--record``; ``--floors`` adds the floors to the stored rates) or
reads ``validation/results/sharp_rates.json``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

import granflow as gf
from granflow.physics.material import ModelOptions
from granflow.solvers.sharp import sharp_stability
from granflow.solvers.sharp.stability import CHECKS
from granflow.studies import states_at
from granflow.studies.stability.verdicts import SHARP_N

OUT = Path(__file__).resolve().parent / "results" / "sharp_rates.json"
HOPF = Path(__file__).resolve().parent / "results" / "hopf_points.json"
SCENES = {"planar": dict(h=70, g=0.05), "annular": dict(h=50)}
LOWER = {"planar": (0.42249, 0.42774, 0.43689), "annular": (0.37803, 0.38101)}
UPPER = (0.45, 1.0)
BED_V = 0.05
FRAMES = {"default": {}, "dilatant": dict(frame="dilatant"), "frozen": dict(bed_response="frozen")}
VARIANTS = {"interface_L=bed": dict(interface_L="bed"),
            "correlation_length=floor": dict(correlation_length="floor")}
RTOL, ATOL = 1e-8, 1e-10
BVP_TOL = 1e-10


def scene(kind, **options):
    cls = gf.Planar if kind == "planar" else gf.Annular
    return cls(**SCENES[kind], options=ModelOptions(**options))


def _delta_at(kind, V, segment):
    states = [s for s in states_at(scene(kind).with_V(V)) if s.delta > 0]
    lower = [s for s in states if s.info.get("segment") == "lower"]
    pick = min(lower or states, key=lambda s: s.delta) if segment == "lower" else \
        max(states, key=lambda s: s.delta)
    return float(pick.delta)


def points():
    """(scene kind, label, delta) of every state, deltas from the branches (record only)."""
    out = []
    for kind in SCENES:
        out += [(kind, f"lower V={V}", _delta_at(kind, V, "lower")) for V in LOWER[kind]]
        out += [(kind, f"upper V={V}", _delta_at(kind, V, "upper")) for V in UPPER]
        out.append((kind, f"bed V={BED_V}", 0.0))
    if HOPF.exists():
        hopf = json.loads(HOPF.read_text())["scenes"]
        for kind in SCENES:
            ref = hopf.get(kind, {}).get("hopf", {}).get("reference")
            if ref:
                out.append((kind, "hopf", float(ref["delta"])))
    return out


def _state(kind, label, delta, options):
    sc = scene(kind, **options)
    if delta == 0.0:
        return gf.solve_bvp(sc.with_V(BED_V))
    return gf.solve_bvp(sc, delta=delta, tol=BVP_TOL)


def rate(kind, label, delta, options, drive, check="dense"):
    """The verdict's two rates and the leading eigenvalue of one case."""
    st = _state(kind, label, delta, options)
    if not st.success:
        return dict(success=False, message=st.message)
    r = sharp_stability(st, drive=drive, n=SHARP_N, k=4, vectors=False, check=check)
    lead = r.leading_eigenvalue
    return dict(success=bool(r.success), growth_rate=r.growth_rate,
                growth_rate_coarse=r.growth_rate_coarse, rate_error=r.rate_error,
                frequency=None if lead is None else abs(lead.imag), verdict=r.verdict,
                seconds=r.seconds)


def roundoff_floor(kind, label, delta, options, drive, draws=4, size=1e-12):
    """Largest change of the leading rate (n = 24) under relative noise ``size`` on the Jacobian."""
    from granflow.solvers.linalg.eigen import rightmost_eigenvalues
    from granflow.solvers.sharp.stability import linearise

    lin = linearise(_state(kind, label, delta, options), int(round(1.5 * SHARP_N)), drive)
    if not lin["ok"]:
        return None
    rng = np.random.default_rng(0)
    J, M = lin["J"], lin["M"]

    def lead(A):
        e = rightmost_eigenvalues(A, M, k=1, method="dense", vectors=False)
        return float(e.eigenvalues[0].real)

    g0 = lead(J)
    return max(abs(lead(J * (1 + size * rng.standard_normal(J.shape))) - g0) for _ in range(draws))


def cases():
    pts = points()
    out = []
    for kind, label, delta in pts:
        for frame, options in FRAMES.items():
            if delta == 0.0 and frame == "dilatant":
                continue
            for drive in ("velocity", "stress"):
                out.append(dict(scene=kind, point=label, delta=delta, options=options,
                                frame=frame, drive=drive))
    for name, options in VARIANTS.items():
        for kind, label, delta in (pts[0], pts[len(LOWER["planar"]) + 1]):
            for drive in ("velocity", "stress"):
                out.append(dict(scene=kind, point=label, delta=delta, options=options,
                                frame=name, drive=drive))
    return out


def _allowed(row):
    return max(RTOL * abs(row["growth_rate"]), ATOL, 3.0 * (row.get("roundoff_floor") or 0.0))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="store_true", help="write the stored rates")
    ap.add_argument("--floors", action="store_true", help="add the round-off floors to them")
    ap.add_argument("--check", choices=CHECKS + ("both",), default="both",
                    help="how the finer degree's eigenvalues are found (sharp_stability's check)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    if args.floors:
        stored = json.loads(OUT.read_text())
        for c in stored["rows"]:
            c["roundoff_floor"] = roundoff_floor(c["scene"], c["point"], c["delta"], c["options"],
                                                 c["drive"])
        stored["floor_seconds"] = time.perf_counter() - t0
        OUT.write_text(json.dumps(stored, indent=1))
        print(f"round-off floors added in {stored['floor_seconds']:.1f} s")
        return 0
    if args.record:
        rows = []
        for c in cases():
            c.update(rate(c["scene"], c["point"], c["delta"], c["options"], c["drive"]))
            rows.append(c)
            print(f"{c['scene']:8s} {c['point']:14s} {c['frame']:25s} {c['drive']:8s} "
                  f"{c.get('growth_rate')!s:>22s}", file=sys.stderr, flush=True)
        out = dict(n=[SHARP_N, int(round(1.5 * SHARP_N))], rtol=RTOL, atol=ATOL, rows=rows,
                   seconds=time.perf_counter() - t0, load_average=[load0, os.getloadavg()[0]],
                   written_utc=datetime.datetime.now(datetime.UTC).isoformat(),
                   version=gf.__version__)
        OUT.write_text(json.dumps(out, indent=1))
        print(f"{len(rows)} rates written to {OUT.name} in {out['seconds']:.1f} s")
        return 0
    stored = json.loads(OUT.read_text())
    status = 0
    for check in (CHECKS if args.check == "both" else (args.check,)):
        status |= compare(stored, check, t0, load0)
    return status


def compare(stored, check, t0, load0):
    """Print how the current rates compare with the stored ones; 1 if any moved too much."""
    bad, worst, beyond = [], 0.0, []
    for c in stored["rows"]:
        if c.get("growth_rate") is None:
            continue
        now = rate(c["scene"], c["point"], c["delta"], c["options"], c["drive"], check)
        for key in ("growth_rate", "growth_rate_coarse"):
            a, b = now.get(key), c.get(key)
            if a is None or b is None:
                bad.append((c["scene"], c["point"], c["frame"], c["drive"], key, a, b))
                continue
            change = abs(a - b)
            if change <= max(RTOL * abs(b), ATOL):
                worst = max(worst, change / max(abs(b), ATOL / RTOL))
            elif change <= _allowed(c):
                beyond.append((c["scene"], c["point"], c["frame"], c["drive"], key,
                               change / abs(b), c["roundoff_floor"] / abs(b)))
            else:
                bad.append((c["scene"], c["point"], c["frame"], c["drive"], key, a, b))
    within = 2 * len(stored["rows"]) - len(bad) - len(beyond)
    print(f"check = {check!r}: {len(stored['rows'])} cases: {within} rates "
          f"within {RTOL:g} relative (largest change {worst:.2g}), {len(beyond)} beyond it but "
          f"within three times their round-off floor, {len(bad)} moved more; "
          f"{time.perf_counter() - t0:.1f} s, load {load0:.2f} to {os.getloadavg()[0]:.2f}")
    for b in beyond:
        print("  within the floor: {} {} {} {} {}: change {:.2g}, floor {:.2g} (relative)".format(*b))
    for b in bad:
        print("  moved:", *b)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
