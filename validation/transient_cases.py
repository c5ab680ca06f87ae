"""The cases of the transient benchmarks and of the stored reference values.

:func:`sweep_cases` is the accuracy sweep of ``bench_transient.py`` (both
paper sets, large gravity, deep gaps, the delta = 0 states);
:data:`SPEED_CASES` the two cases its speed is measured on (the paper's
planar and annular flows at the default resolution, with the neighbouring
V of the warm start); :data:`ACCEPTANCE` the lower-segment states of the
stability study whose finite-volume verdicts the speed work must leave
unchanged, and :func:`acceptance_state` the BVP state at each.
"""

from __future__ import annotations

from granflow.scenes import Annular, Planar

__all__ = ["sweep_cases", "SPEED_CASES", "ACCEPTANCE", "STABILITY_SCENES", "acceptance_state"]

#: The paper's two cases at the default resolution, and the V of the warm start.
SPEED_CASES = ((Planar(h=70, V=2.0, g=0.05), 1.9), (Annular(h=50, V=2.5), 2.4))

#: Lower-segment acceptance points of the stability study (V per scene).
ACCEPTANCE = {"planar": (0.42249, 0.42774, 0.43689), "annular": (0.37803, 0.38101)}

#: The scenes of the stability study.
STABILITY_SCENES = {"planar": Planar(h=70, g=0.05), "annular": Annular(h=50)}


def acceptance_state(kind: str, V: float):
    """The lower-segment BVP state (the smallest delta > 0) of a scene at V."""
    from granflow.studies import states_at
    states = [s for s in states_at(STABILITY_SCENES[kind].with_V(V)) if s.delta > 0]
    return min(states, key=lambda s: s.delta)


def sweep_cases(quick: bool):
    """(label, scene) of the accuracy sweep; ``quick`` keeps a subset."""
    cases = []
    Vs = (0.7, 2.0, 5.0) if quick else (0.7, 1.0, 2.0, 3.0, 5.0)
    for V in Vs:
        cases.append(("planar", Planar(h=70, V=V, g=0.05)))
    for g in ((0.5,) if quick else (0.1, 0.2, 0.5)):
        for V in ((2.0,) if quick else (0.7, 2.0, 5.0)):
            cases.append(("planar", Planar(h=70, V=V, g=g)))
    for h in ((30, 200) if quick else (30, 50, 100, 200)):
        cases.append(("planar", Planar(h=h, V=2.0, g=0.05)))
    for V in ((0.7, 2.5, 5.0) if quick else (0.7, 1.0, 2.5, 3.5, 5.0)):
        cases.append(("annular", Annular(h=50, V=V)))
    for h in ((30, 200) if quick else (30, 100, 200)):
        cases.append(("annular", Annular(h=h, V=2.5)))
    if not quick:
        cases.append(("annular", Annular(h=200, V=5.0)))
        cases.append(("planar", Planar(h=200, V=5.0, g=0.05)))
    for g in ((50.0,) if quick else (5.0, 20.0, 50.0, 100.0)):
        cases.append(("high g", Planar(h=70, V=2.0, g=g)))
    for h in ((2000.0,) if quick else (1000.0, 1300.0, 2000.0, 1.0e4)):
        cases.append(("deep gap", Planar(h=h, V=2.0, g=0.05)))
        cases.append(("deep gap", Annular(h=h, V=2.5)))
    cases.append(("delta=0", Planar(h=70, V=0.2, g=0.05)))
    for h in (4, 7, 10):
        cases.append(("delta=0 (Fig. 7)", Planar(h=h, V=0.0015, g=0.24)))
    return cases
