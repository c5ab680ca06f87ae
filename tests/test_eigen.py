"""Rightmost eigenvalues at any size, on sparse stiff models whose spectrum is known exactly."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg  # noqa: F401  (sp.linalg)

from granflow.solvers.linalg.eigen import blas_threads, rightmost_eigenvalues
from granflow.solvers.linalg.eigen_near import nearest_eigenvalues
from granflow.studies.stability.verdicts import linear_stability


def _toeplitz(n, D, b, c):
    """D u'' + b u' + c u on (0, 1), u = 0 at both ends, central differences.

    A tridiagonal Toeplitz matrix (sub lo, diagonal di, super up) has the
    eigenvalues di + 2 sqrt(lo up) cos(k pi / (n + 1)), k = 1..n.
    """
    h = 1.0 / (n + 1)
    lo, di, up = D / h ** 2 - b / (2 * h), -2 * D / h ** 2 + c, D / h ** 2 + b / (2 * h)
    A = sp.diags([np.full(n - 1, lo), np.full(n, di), np.full(n - 1, up)], [-1, 0, 1])
    k = np.arange(1, n + 1)
    return A, di + 2 * np.sqrt(lo * up) * np.cos(k * np.pi / (n + 1))


def known_model(n1=1300, n2=600, n3=100, n_alg=4, seed=0):
    """A sparse, stiff pencil (J, M) with a known spectrum.

    Blocks: an advection-diffusion-reaction operator with two unstable real
    modes; a rotating pair of such operators (eigenvalues lambda_k +- 40 i,
    one unstable complex pair); a cluster of slow stable modes at -1, -1.01, ...
    (nearest zero, so that shift-invert at 0 finds them); ``n_alg`` algebraic
    unknowns (zero mass) that the dynamic rows see but whose own rows pin them
    at zero. M is a random positive diagonal (J = M A), and the unknowns are
    permuted. Stiffness: |sigma| reaches about 1e7.
    """
    rng = np.random.default_rng(seed)
    A1, e1 = _toeplitz(n1, 1.0, 3.0, 90.0)
    A2, e2 = _toeplitz(n2, 1.0, -2.0, 40.0)
    w = 40.0
    I2 = sp.identity(n2)
    B2 = sp.bmat([[A2, -w * I2], [w * I2, A2]])
    e3 = -1.0 - 0.01 * np.arange(n3)
    A = sp.block_diag([A1, B2, sp.diags(e3)]).tocsr()
    ev = np.concatenate((e1, e2 + 1j * w, e2 - 1j * w, e3))
    n = A.shape[0]
    m = rng.uniform(0.5, 2.0, n)
    J = sp.diags(m) @ A
    if n_alg:
        C = sp.random(n, n_alg, density=0.01, random_state=seed)
        J = sp.bmat([[J, C], [None, sp.identity(n_alg)]])
        m = np.concatenate((m, np.zeros(n_alg)))
    p = rng.permutation(J.shape[0])
    P = sp.identity(J.shape[0]).tocsr()[p]
    return (P @ J @ P.T).tocsr(), m[p], ev


def _rightmost(ev, k):
    return ev[np.lexsort((-np.abs(ev.imag), -ev.real))][:k]


@pytest.fixture(scope="module")
def big():
    J, m, ev = known_model()
    return J, m, ev, rightmost_eigenvalues(J, m, k=4, method="sparse")


def test_sparse_finds_the_rightmost_eigenvalues_of_a_large_stiff_model(big):
    J, m, ev, res = big
    assert J.shape[0] > 2500
    assert res.method == "sparse" and res.success, res.message
    exact = _rightmost(ev, 4)             # 77.88, 48.27, 29.13 +- 40 i
    assert exact[0].real > 70 and exact[2].imag != 0
    got = res.eigenvalues
    assert np.allclose(np.sort_complex(got), np.sort_complex(exact), rtol=1e-9, atol=0)
    cc = res.info["cross_check"]
    assert cc["agree"] and cc["count_cayley"] == cc["count_ladder"] == 4
    assert cc["max_difference"] < 1e-8
    # the eigenvector of the leading mode satisfies J v = sigma M v
    v = res.eigenvectors[:, 0]
    r = J @ v - got[0] * (m * v)
    assert np.linalg.norm(r) < 1e-6 * np.linalg.norm(J @ v)


def test_linear_stability_finds_the_rightmost_rate_above_the_dense_limit(big):
    """Shift-invert at 0 finds the slow cluster at -1; linear_stability finds the rightmost."""
    J, m, ev, res = big
    dyn = m > 0
    Jd, md = J[dyn][:, dyn], m[dyn]     # the same model without its algebraic unknowns
    assert md.size > 2500

    class Linear:                        # a model in the form linear_stability takes
        def residual(self, x):
            return Jd @ x

        def mass(self, x):
            return md

        def jacobian(self, x):
            return Jd

    A = sp.diags(1.0 / md) @ Jd
    near_zero = sp.linalg.eigs(A.tocsc(), k=4, sigma=0.0, which="LM", return_eigenvectors=False)
    assert np.max(near_zero.real) == pytest.approx(-1.0, abs=1e-6)     # the slow cluster
    lin = linear_stability(Linear(), np.zeros(md.size), n_eigs=4)
    assert lin.info["eigen_method"] == "sparse" and lin.success, lin.message
    assert lin.verdict == "unstable"
    assert lin.growth_rate == pytest.approx(_rightmost(ev, 1)[0].real, rel=1e-10)
    assert np.allclose(np.sort_complex(lin.eigenvalues), np.sort_complex(_rightmost(ev, 4)),
                       rtol=1e-9)


def test_dense_and_sparse_agree_with_singular_mass():
    J, m, ev = known_model(n1=120, n2=60, n3=20, n_alg=3, seed=3)
    exact = _rightmost(ev, 4)
    dense = rightmost_eigenvalues(J, m, k=4, method="dense")
    sparse = rightmost_eigenvalues(J, m, k=4, method="sparse")
    assert dense.method == "dense-schur" and dense.success
    assert sparse.success, sparse.message
    for res in (dense, sparse):
        assert np.allclose(np.sort_complex(res.eigenvalues), np.sort_complex(exact), rtol=1e-8)
    # a non-diagonal mass (the dilatant frame's) has its zero rows eliminated the same way,
    # the full mass of the dynamic unknowns inverted, and gives the same eigenvalues
    Mfull = sp.diags(m).toarray()
    Mfull[0, 1] = 1e-300            # not diagonal in form, the same pencil in value
    full = rightmost_eigenvalues(J.toarray(), Mfull, k=4, method="dense")
    assert full.method == "dense-schur"
    assert np.allclose(np.sort_complex(full.eigenvalues), np.sort_complex(exact), rtol=1e-8)
    # with a mass that couples a dynamic row to an algebraic unknown as well
    alg = np.flatnonzero(m == 0)
    dyn = np.flatnonzero(m > 0)
    Mc = sp.diags(m).toarray()
    Mc[dyn[0], alg[0]] = 0.3 * m[dyn[0]]
    Jd = J.toarray()
    X = np.linalg.solve(Jd[np.ix_(alg, alg)], Jd[np.ix_(alg, dyn)])
    A = np.linalg.solve(Mc[np.ix_(dyn, dyn)] - Mc[np.ix_(dyn, alg)] @ X,
                        Jd[np.ix_(dyn, dyn)] - Jd[np.ix_(dyn, alg)] @ X)
    coupled = rightmost_eigenvalues(Jd, Mc, k=4, method="dense")
    assert coupled.method == "dense-schur"
    assert np.allclose(np.sort_complex(coupled.eigenvalues),
                       np.sort_complex(_rightmost(np.linalg.eigvals(A), 4)), rtol=1e-8)
    v = coupled.eigenvectors[:, 0]
    assert np.max(np.abs(Jd @ v - coupled.eigenvalues[0] * (Mc @ v))) < 1e-8 * np.max(np.abs(Jd))


def test_stable_model_is_reported_stable_with_its_rate():
    A, e = _toeplitz(3000, 1.0, 0.5, 5.0)     # all modes stable: 5 - pi^2 (1 - ...) < 0
    res = rightmost_eigenvalues(A.tocsr(), None, k=2, method="auto", dense_limit=2000)
    assert res.method == "sparse" and res.success
    assert res.growth_rate == pytest.approx(np.max(e.real), rel=1e-9)
    assert res.growth_rate < 0


def test_bad_input_is_rejected():
    J = sp.identity(10).tocsr()
    with pytest.raises(ValueError, match="method"):
        rightmost_eigenvalues(J, method="fast")
    with pytest.raises(ValueError, match="k = 20"):
        rightmost_eigenvalues(J, k=20)
    with pytest.raises(ValueError, match="square"):
        rightmost_eigenvalues(np.ones((3, 4)))
    with pytest.raises(ValueError, match="non-negative"):
        rightmost_eigenvalues(J, -np.ones(10))
    with pytest.raises(TypeError, match="J must be"):
        rightmost_eigenvalues([[1.0, 0.0], [0.0, 1.0]])


def test_blas_threads_is_a_context_manager():
    with blas_threads(1):
        w = rightmost_eigenvalues(np.diag([1.0, -2.0, -3.0, 0.5]), k=2).eigenvalues
    assert np.allclose(w, [1.0, 0.5])


def test_nearest_eigenvalues_are_those_next_to_the_shift():
    """A real pencil with an algebraic row: the k eigenvalues nearest a shift, complex or real."""
    rng = np.random.default_rng(3)
    n = 40
    J = rng.standard_normal((n, n)) - 4 * np.eye(n)
    m = np.ones(n)
    m[-1] = 0.0                                  # one algebraic unknown
    ref = rightmost_eigenvalues(J, m, k=n - 1, method="dense", vectors=False).eigenvalues
    pair = ref[np.argmin(np.where(ref.imag > 0, ref.imag, np.inf))]     # the flattest pair
    for shift in (pair + 1e-3, complex(ref[0].real + 0.1)):
        out = nearest_eigenvalues(J, m, shift, k=4)
        assert out.success and out.method == "shift-invert"
        want = ref[np.argsort(np.abs(ref - shift))[:4]]
        for z in want:                           # the same four, to round-off
            assert np.min(np.abs(out.eigenvalues - z)) < 1e-10 * max(abs(z), 1)
        assert out.info["radius"] == pytest.approx(np.max(np.abs(want - shift)), rel=1e-9)
    # the conjugate of the pair is the exact conjugate of the one found next to the shift
    out = nearest_eigenvalues(J, m, pair + 1e-3, k=8)
    shift, w = pair + 1e-3, out.eigenvalues
    for z in w[np.abs(w.imag) > 0]:
        if abs(np.conj(z) - shift) < out.info["radius"]:
            assert np.conj(z) in w
    # a sparse J and a full M give the same eigenvalues
    sparse = nearest_eigenvalues(sp.csr_matrix(J), np.diag(m), pair + 1e-3, k=4)
    dense = nearest_eigenvalues(J, m, pair + 1e-3, k=4)
    assert sparse.success and np.allclose(np.sort_complex(sparse.eigenvalues),
                                          np.sort_complex(dense.eigenvalues), rtol=1e-10)
    with pytest.raises(ValueError, match="k"):
        nearest_eigenvalues(J, m, 0.5, k=0)
