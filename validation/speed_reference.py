"""Results unchanged by the speed work: stored reference values, and a check against them.

Run::

    python validation/speed_reference.py            # check the current code
    python validation/speed_reference.py --record   # store the current values

Stored in ``validation/results/speed_reference.json``:

* delta, S and the pseudo steps of the transient solver (NumPy engine,
  default resolution, from rest) for every case of the accuracy sweep of
  ``bench_transient.py`` (:func:`transient_cases.sweep_cases`);
* the finite-volume growth rates (``point_stability``, method "fv", default
  settings) at the acceptance points of the stability study (planar
  V = 0.42249, 0.42774, 0.43689; annular V = 0.37803, 0.38101), velocity-
  and stress-driven.

The check passes when delta and S agree to 1e-8 relative (delta absolutely
to 1e-8 max(delta, 1), as delta can be 0) and every rate to 1e-8 relative or
to its own reproducibility where that is larger: ``--record`` also stores
each rate with its steady state solved to 1e-10, 1e-11 and 1e-12 instead
of 1e-9, and the largest relative difference (``spread``, up to a few 1e-6
near the fold, where the two leading eigenvalues are close) is what any
change of the solver's path can be held to: a rate may move by twice the
largest spread of its drive's rates.
The steps are reported (a faster schedule may change them), not checked. Exit status 1 when a value moved.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

from transient_cases import ACCEPTANCE, acceptance_state, sweep_cases  # noqa: E402

from granflow.solvers.transient import solve_transient  # noqa: E402
from granflow.studies.stability.verdicts import point_stability  # noqa: E402

RESULTS = os.path.join(HERE, "results", "speed_reference.json")
#: Relative agreement asked of delta, S and the rates.
RTOL = 1e-8
#: The steady tolerances of the rates' reproducibility (the default is 1e-9).
OTHER_TOLS = (1e-10, 1e-11, 1e-12)
#: A rate may move by this multiple of its reproducibility (where that exceeds RTOL).
SPREAD_FACTOR = 2.0


def transient_values():
    rows = []
    for label, sc in sweep_cases(False):
        r = solve_transient(sc)
        rows.append(dict(set=label, scene=sc.kind, h=sc.h, V=sc.V, g=getattr(sc, "g", 0.0),
                         success=bool(r.success), delta=float(r.delta), S=float(r.S),
                         steps=int(r.info["steps"])))
        print(f"  transient {label:17s} {sc.kind:8s} h={sc.h:<7g} V={sc.V:<6g} delta={r.delta:.10g} "
              f"S={r.S:.10g} steps={r.info['steps']}", flush=True)
    return rows


@contextlib.contextmanager
def steady_tol(tol):
    """The finite-volume steady solves of the verdicts at tolerance ``tol``."""
    import granflow.solvers.transient as transient
    orig = transient.solve_transient

    def solve(*args, **kw):
        kw.setdefault("tol", tol)
        return orig(*args, **kw)
    transient.solve_transient = solve
    try:
        yield
    finally:
        transient.solve_transient = orig


def rate_values(floor: bool):
    """The fv rates; with ``floor`` also at the steady tolerances OTHER_TOLS (their reproducibility)."""
    rows = []
    for kind, Vs in ACCEPTANCE.items():
        for V in Vs:
            st = acceptance_state(kind, V)
            for drive in ("velocity", "stress"):
                v = point_stability(st, method="fv", drive=drive)
                row = dict(scene=kind, V=V, drive=drive, delta_bvp=float(st.delta),
                           growth_rate=v["growth_rate"], verdict=v["verdict"])
                if floor:
                    others = []
                    for tol in OTHER_TOLS:
                        with steady_tol(tol):
                            others.append(point_stability(st, method="fv", drive=drive)["growth_rate"])
                    row["growth_rate_other_tols"] = dict(zip(map(str, OTHER_TOLS), others))
                    row["spread"] = max(_rel(w, v["growth_rate"]) for w in others)
                rows.append(row)
                print(f"  fv rate {kind:8s} V={V:<8g} {drive:8s} {v['growth_rate']:.12g}"
                      + (f" (spread over steady tolerances {row['spread']:.1e})" if floor else ""),
                      flush=True)
    return rows


def _rel(a, b, floor=0.0):
    if a is None or b is None:
        return 0.0 if a is b else math.inf
    return abs(a - b) / max(abs(b), floor, 1e-300)


def _rate_tol(o, rows):
    """A rate's allowed change: RTOL, or twice the reproducibility of its drive's rates.

    The stored spread is how far the unchanged code's rate moves when its
    steady state is solved to 1e-10, 1e-11 or 1e-12 instead of 1e-9: round-off
    in the state and in the central-difference Jacobian (about 1e-9 of its
    entries), amplified by the close pair of leading eigenvalues near the
    fold. Three samples per point estimate it only roughly, so the largest
    spread over the points of the same drive is taken. A change of the
    solver's path cannot be held to less.
    """
    spread = max(r.get("spread", 0.0) for r in rows if r["drive"] == o["drive"])
    return max(RTOL, SPREAD_FACTOR * spread)


def compare(old, new):
    """Rows that moved, as messages (empty: unchanged)."""
    bad = []
    for o, n in zip(old["transient"], new["transient"]):
        dd = _rel(n["delta"], o["delta"], 1.0)
        dS = _rel(n["S"], o["S"])
        if n["success"] != o["success"] or dd > RTOL or dS > RTOL:
            bad.append(f"transient {o['set']} {o['scene']} h={o['h']:g} V={o['V']:g}: delta "
                       f"{o['delta']!r} -> {n['delta']!r}, S {o['S']!r} -> {n['S']!r}, "
                       f"success {o['success']} -> {n['success']}")
    for o, n in zip(old["rates"], new["rates"]):
        tol = _rate_tol(o, old["rates"])
        if _rel(n["growth_rate"], o["growth_rate"]) > tol:
            bad.append(f"fv rate {o['scene']} V={o['V']:g} {o['drive']}: {o['growth_rate']!r} -> "
                       f"{n['growth_rate']!r} (allowed {tol:.1e})")
    return bad


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="store_true", help="store the current values")
    args = ap.parse_args(argv)
    new = dict(transient=transient_values(), rates=rate_values(args.record))
    if args.record:
        with open(RESULTS, "w") as fh:
            json.dump(new, fh, indent=1)
        print(f"stored {len(new['transient'])} transient cases and {len(new['rates'])} rates")
        return 0
    with open(RESULTS) as fh:
        old = json.load(fh)
    bad = compare(old, new)
    pairs = list(zip(old["transient"], new["transient"]))
    worst_d = max(_rel(n["delta"], o["delta"], 1.0) for o, n in pairs)
    worst_S = max(_rel(n["S"], o["S"]) for o, n in pairs)
    worst = {d: max(_rel(n["growth_rate"], o["growth_rate"]) for o, n in zip(old["rates"], new["rates"])
                    if o["drive"] == d) for d in ("velocity", "stress")}
    allowed = {d: _rate_tol(dict(drive=d), old["rates"]) for d in worst}
    steps_old = sum(o["steps"] for o in old["transient"])
    steps_new = sum(n["steps"] for n in new["transient"])
    print(f"largest relative change: delta {worst_d:.1e}, S {worst_S:.1e} (allowed {RTOL:g}); "
          + "; ".join(f"{d}-driven fv rates {worst[d]:.1e} (allowed {allowed[d]:.1e})" for d in worst)
          + f"; pseudo steps {steps_old} -> {steps_new} over {len(pairs)} cases")
    for b in bad:
        print("  MOVED: " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
