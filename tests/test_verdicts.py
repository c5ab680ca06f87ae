"""Verdicts: the rule (stable, unstable, marginal, not converged), neutral modes, and the cases
where a verdict was wrong or missing (a badly scaled eigenproblem, a state without bed, a V far
above the fold)."""

import contextlib
import io
import json

import numpy as np
import pytest
import scipy.linalg

import granflow as gf
from granflow.solvers.linalg.eigen import rightmost_eigenvalues
from granflow.solvers.linalg.modes import neutral_mask, rate_verdict
from granflow.studies.stability.linear import linear_stability
from granflow.studies.stability.verdicts import point_stability


def _cli(argv):
    from granflow.cli import branch as cli_branch
    from granflow.cli.common import ArgumentParser
    parser = ArgumentParser(prog="granflow")
    sub = parser.add_subparsers(dest="command", parser_class=ArgumentParser)
    cli_branch.add_parser(sub)
    args = parser.parse_args(argv)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli_branch.run(args)
    return rc, buf.getvalue()


@pytest.mark.parametrize("rate, unc, conv, verdict", [
    (1.0, 1e-3, True, "unstable"), (-1.0, 1e-3, True, "stable"),
    (1.9e-7, 1e-5, True, "marginal"),          # within its uncertainty, converged
    (0.73, 4.5e4, False, "not converged"),     # the uncertainty is the rate's size
    (5.0, 0.01, False, "unstable"),            # not converged, but the sign is certain
    (1e-9, None, None, "marginal"),            # within tol, no estimate
    (None, 1.0, True, None)])
def test_rate_verdict(rate, unc, conv, verdict):
    assert rate_verdict(rate, unc, tol=1e-8, converged=conv) == verdict


class _Linear:
    """J v = sigma v with a known spectrum; optionally one declared neutral direction."""

    def __init__(self, sigmas, neutral=None):
        rng = np.random.default_rng(3)
        self.P = np.linalg.qr(rng.normal(size=(len(sigmas), len(sigmas))))[0]
        self.J = self.P @ np.diag(sigmas) @ self.P.T
        self.neutral = neutral

    def residual(self, x):
        return self.J @ x

    def mass(self, x):
        return np.ones_like(x)

    def jacobian(self, x):
        return self.J

    def neutral_modes(self, x):
        return None if self.neutral is None else self.P[:, self.neutral]


def test_a_declared_neutral_mode_is_left_out_of_the_rate_and_the_verdict():
    sig = [1e-9, -0.5, -2.0, -3.0]                  # a translation (zero up to round-off)
    plain = linear_stability(_Linear(sig), np.zeros(4), n_eigs=2)
    assert plain.verdict == "marginal" and plain.growth_rate == pytest.approx(1e-9)
    res = linear_stability(_Linear(sig, neutral=0), np.zeros(4), n_eigs=2)
    assert res.verdict == "stable" and res.growth_rate == pytest.approx(-0.5)
    assert res.neutral.sum() == 1 and res.eigenvalues[res.neutral][0] == pytest.approx(1e-9)
    assert res.leading_eigenvalue == pytest.approx(-0.5)
    assert "neutral" in res.message
    # a direction that no eigenvector follows marks nothing
    w, v = np.array([1.0, -1.0]), np.eye(2)
    assert not neutral_mask(w, v, np.array([[1.0], [1.0]])).any()


def test_sharp_method_leaves_out_a_mode_its_model_declares_neutral(monkeypatch):
    """Declare the leading mode of a lower-segment state neutral: the rate becomes the next one."""
    from granflow.solvers.sharp import SharpModel, sharp_stability
    st = gf.solve_bvp(gf.Planar(), delta=0.15)
    ref = sharp_stability(st, n=12, k=4)
    assert ref.verdict == "unstable" and not ref.neutral.any()
    lead = {}

    def neutral_modes(self, x):      # the leading eigenvector at this resolution
        from granflow.solvers.linalg.eigen import rightmost_eigenvalues as eig
        key = self.layout.size
        if key not in lead:
            r = eig(self.eulerian_jacobian(x), self.mass(x), k=1, method="dense")
            lead[key] = r.eigenvectors[:, 0].real
        return lead[key]
    monkeypatch.setattr(SharpModel, "neutral_modes", neutral_modes, raising=False)
    res = sharp_stability(st, n=12, k=4)
    assert res.neutral.sum() == 1
    assert res.eigenvalues[res.neutral][0].real == pytest.approx(ref.growth_rate, rel=1e-8)
    assert res.growth_rate == pytest.approx(ref.eigenvalues[1].real, rel=1e-6)
    assert res.to_dict()["neutral_eigenvalues"][0][0] == pytest.approx(ref.growth_rate, rel=1e-8)


def test_graded_algebraic_rows_keep_the_schur_path():
    """A stress row scaled by a viscosity e^40 beside O(1) rows: the algebraic block is fine once
    equilibrated. Unscaled it looked singular, and unbalanced QZ was off by 6 %."""
    N = 40
    y = np.linspace(0, 1, N + 1)
    h = y[1]
    kf = np.exp(40 * (1 - 0.5 * (y[1:] + y[:-1])))
    J = np.zeros((N + 1, N + 1))
    m = np.ones(N + 1)
    m[0] = m[-1] = 0
    for i in range(1, N):
        J[i, i - 1], J[i, i + 1], J[i, i] = kf[i - 1] / h**2, kf[i] / h**2, -(kf[i - 1] + kf[i]) / h**2
    J[0, 0] = kf[0] / h
    J[-1, -1], J[-1, -2] = kf[-1] / h, -kf[-1] / h
    res = rightmost_eigenvalues(J, m, k=3)
    d = 1 / np.abs(J).max(axis=1)        # independent: QZ on the row-scaled pencil
    w = scipy.linalg.eig(J * d[:, None], np.diag(m * d), right=False)
    ref = np.sort(w[np.isfinite(w)].real)[::-1][:3]
    assert res.method == "dense-schur"
    np.testing.assert_allclose(res.eigenvalues.real, ref, rtol=1e-8)


def test_strongly_inelastic_stress_driven_verdict_agrees_with_finite_volumes():
    """planar V = 1, e = 0.3 (a bed 72 decay lengths deep): the sharp rate converges and the
    finite-volume model agrees. It was 'unstable' at 508002 +- 508001 (spurious eigenvalues of
    the unscaled QZ)."""
    rc, text = _cli(["stability", "planar", "--V", "1", "--e", "0.3", "--drive", "stress",
                     "--json"])
    assert rc == 0
    (s,) = json.loads(text)["states"]
    assert s["verdict"] == "stable" and s["rate_error"] < 1e-6
    st = gf.solve_bvp(gf.Planar(V=1, material=gf.Planar().material.replace(e=0.3)))
    fv = point_stability(st, method="fv", drive="stress")
    assert fv["verdict"] == "stable"
    assert fv["growth_rate"] == pytest.approx(s["growth_rate"], rel=0.03)
    # converged: the same rate at another pair of degrees (12 and 18 against 16 and 24)
    assert point_stability(st, drive="stress", n=12)["growth_rate"] == pytest.approx(
        s["growth_rate"], rel=1e-6)


def test_a_verdict_not_converged_raises_the_degree_then_says_so(monkeypatch):
    """Bounded: n = 16, 24, 36, 54 (the next, 81, is above the bound of 80); the rates listed."""
    import granflow.studies.stability.verdicts as vd
    from granflow.solvers.sharp import SharpStabilityResult
    calls = []

    def fake(state, *, n, **kw):
        calls.append(n)
        return SharpStabilityResult(success=False, status=1, message="x", drive="velocity",
                                    growth_rate=0.7 / n, growth_rate_coarse=50.0, rate_error=50.0,
                                    converged=False, verdict="not converged", n=(n, round(1.5 * n)),
                                    eigenvalues=np.array([0.7 / n + 0j]))
    monkeypatch.setattr(vd, "state_stability", fake)
    st = gf.solve_bvp(gf.Planar(V=0.2))
    v = point_stability(st)
    assert calls == [16, 24, 36, 54]
    assert max(calls) <= vd.SHARP_N_MAX
    assert v["verdict"] == "not converged" and v["stable"] is None
    assert [q["n"][0] for q in v["rates_seen"]] == calls
    assert "not converged" in v["message"] and "n = 16/24" in v["message"]


def test_every_state_that_solve_finds_gets_a_verdict_or_a_reason():
    """annular h = 2, V = 2.5: the fast flow fills the gap (no bed); planar V = 999: far above
    the fold. Both exited 1 with no state."""
    for method, verdict in (("sharp", None), ("fv", "stable")):
        rc, text = _cli(["stability", "annular", "--h", "2", "--V", "2.5", "--method", method,
                         "--json"])
        assert rc == 0
        (s,) = json.loads(text)["states"]
        assert s["regime"] == "no-bed" and s["delta"] == pytest.approx(2.0)
        assert s["verdict"] == verdict
        if verdict is None:
            assert "no bed" in s["note"] and "'fv'" in s["note"]
    ss = gf.states_at(gf.Planar(V=999))
    direct = gf.solve_bvp(gf.Planar(V=999))
    assert len(ss) == 1 and ss[0].delta == pytest.approx(direct.delta, rel=1e-6)
    assert ss[0].info["segment"] == "upper"
