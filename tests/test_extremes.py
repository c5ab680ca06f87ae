"""Extreme but valid input (issue 6): each method converges or fails cleanly, in bounded time.

The corners of the box g in [1e-6, 2], h in [2, 500], V in [1e-4, 30],
e in [0.5, 0.99], eps in [0.3, 0.95], psi in [pi/12, pi/3], one at a time from
the paper's sets. A successful result holds no NaN or inf and satisfies the
invariants; an unsuccessful one has a status and a message.
"""

import math

import numpy as np
import pytest

import granflow
from granflow.solvers.diagnostics import check_invariants

CORNERS = [("g", 1e-6), ("g", 2.0), ("h", 2.0), ("h", 500.0), ("V", 1e-4), ("V", 30.0),
           ("e", 0.5), ("e", 0.99), ("eps", 0.3), ("eps", 0.95),
           ("psi", math.pi / 12), ("psi", math.pi / 3)]


def _scene(kind, name, value):
    if kind == "annular" and name == "g":
        pytest.skip("the annular scene has no gravity")
    cls = granflow.Planar if kind == "planar" else granflow.Annular
    base = cls()
    if name in ("e", "eps", "psi"):
        return base.replace(material=base.material.replace(**{name: value}))
    return base.replace(**{name: value})


@pytest.mark.parametrize("method", ["bvp", "transient"])
@pytest.mark.parametrize("kind", ["planar", "annular"])
@pytest.mark.parametrize("name,value", CORNERS)
def test_extreme_input_converges_or_fails_cleanly(kind, name, value, method):
    sc = _scene(kind, name, value)
    with np.errstate(all="raise"):
        res = granflow.solve(sc, method=method)
    if res.success:
        for a in (res.y, res.u, res.nu, res.T, res.Q):
            assert np.all(np.isfinite(a))
        assert math.isfinite(res.delta) and math.isfinite(res.S)
        if res.delta < sc.h - 1e-6:      # a fast flow filling the gap has no bed to check
            assert check_invariants(res) == []
    else:
        assert res.status in (1, 2) and res.message
    if method == "transient":                 # bounded by its step budget, not by a clock
        assert res.info["steps"] <= max(granflow.TransientOptions.MAX_STEPS.values())
