"""Shared fixtures: BVP steady states computed once per test session.

Each state is solved cold (no warm start) so that tests of different cases stay
independent of each other; together they take about a second.
"""

import numpy as np
import pytest

import granflow


def _solve(scene, **kw):
    return granflow.solve(scene, method="bvp", **kw)


@pytest.fixture(scope="session")
def bvp_states():
    """Cold BVP solutions keyed by a short name; computed lazily and cached."""
    cases = {
        "planar": lambda: granflow.Planar(),                    # V = 2, g = 0.05, h = 70
        "planar_V1": lambda: granflow.Planar(V=1.0),
        "planar_V1.5": lambda: granflow.Planar(V=1.5),
        "planar_V3": lambda: granflow.Planar(V=3.0),
        "planar_g0.02": lambda: granflow.Planar(g=0.02),
        "planar_g0.5": lambda: granflow.Planar(g=0.5),
        "planar_V0.2": lambda: granflow.Planar(V=0.2),           # no fast flow
        "annular": lambda: granflow.Annular(),                  # V = 2.5, h = 50
        "annular_V1": lambda: granflow.Annular(V=1.0),
        "annular_V2": lambda: granflow.Annular(V=2.0),
        "annular_h100": lambda: granflow.Annular(h=100.0),
        "annular_h200": lambda: granflow.Annular(h=200.0),
        "annular_V0.2": lambda: granflow.Annular(V=0.2),         # no fast flow
    }
    cache = {}

    class States(dict):
        def __missing__(self, key):
            cache[key] = _solve(cases[key]())
            self[key] = cache[key]
            return cache[key]

        @staticmethod
        def names():
            return list(cases)

    return States()


@pytest.fixture
def fp_raise():
    """Run a test with every NumPy floating-point error raised (overflow, invalid, divide, underflow
    excepted: gradual underflow to 0 deep in a bed is expected and harmless)."""
    with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
        yield
