"""The chained covariance of long arcs: its Kalman-filter whitening is exactly the dense
Cholesky whitening of ``R = R_meas + J_n Sigma_n J_n^T`` when ``Sigma_n`` is block diagonal over
the chunks (a NumPy re-derivation on a 6 h arc cut into 2 h chunks), for the whole arc and for
a prefix, and its marginal blocks are the dense R's."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from inference.dynamics.linearization import Linearization
from inference.estimation.chained import ChainedWhitener, chunk_bounds
from oed.measurements import vector_rows


@pytest.fixture(scope="module")
def six_hours(make_scenario):
    sc = make_scenario("seed000-example", **{"maneuver.duration_h": 6.0, "maneuver.segments_h": [[0.5, 2.5]]})
    t = np.arange(0.0, 6 * 3600.0 + 1.0, 600.0)
    lin = Linearization(sc, t, degree=4, compiled=False)
    return sc, t, lin


def test_chained_whitening_is_the_dense_one_for_independent_chunks(six_hours):
    sc, t, lin = six_hours
    psi = lin.nominal_psi()
    m, K = t.size, lin.grid.n_steps
    rng = np.random.default_rng(3)
    cov = np.array([np.diag(rng.uniform(4.0, 16.0, 3)) for _ in range(m)])
    w = ChainedWhitener(lin, psi, lin.step_covariance, cov, chunk_h=2.0)
    assert len(w.bounds) == 4 and [int(lin.grid.nodes_s[b]) for b in w.bounds] == [0, 7200, 14400, 21600]
    # the dense reference: Sigma_n block diagonal over the same chunks, each the chunk's own
    nodes = lin.grid.nodes_s
    S = np.zeros((3 * K, 3 * K))
    for b0, b1 in zip(w.bounds[:-1], w.bounds[1:]):
        S[3 * b0:3 * b1, 3 * b0:3 * b1] = lin.step_covariance(nodes[b0:b1 + 1] - nodes[b0])
    Jn = lin.noise_jacobian(psi)
    R_meas = np.zeros((3, m, 3, m))
    R_meas[:, np.arange(m), :, np.arange(m)] = cov
    R = Jn @ S @ Jn.T + R_meas.reshape(3 * m, 3 * m)
    _, Jp, _ = lin.evaluate(psi)
    X = np.column_stack([rng.standard_normal(3 * m) * 30.0, Jp])
    L = np.linalg.cholesky(R)
    Zd = scipy.linalg.solve_triangular(L, X, lower=True)
    Zc = w.whiten(X)
    np.testing.assert_allclose(Zc.T @ Zc, Zd.T @ Zd, rtol=1e-8, atol=1e-10 * np.abs(Zd.T @ Zd).max())
    # a prefix of 20 fixes (it ends inside the second chunk)
    k = 20
    rows = (np.arange(3)[:, None] * m + np.arange(k)[None, :]).reshape(-1)
    Zd_k = scipy.linalg.solve_triangular(np.linalg.cholesky(R[np.ix_(rows, rows)]), X[rows], lower=True)
    Zc_k = w.whiten(X[rows], k)
    np.testing.assert_allclose(Zc_k.T @ Zc_k, Zd_k.T @ Zd_k, rtol=1e-8, atol=1e-10 * np.abs(Zd_k.T @ Zd_k).max())
    # the marginal blocks of every fix
    blocks = R.reshape(3, m, 3, m)[:, np.arange(m), :, np.arange(m)]
    np.testing.assert_allclose(w.marginal_blocks(), blocks, rtol=1e-9, atol=1e-9)
    # and dropping the join correlations matters on this arc: the whole-arc Sigma_n differs
    R_whole = Jn @ lin.step_covariance(nodes) @ Jn.T + R_meas.reshape(3 * m, 3 * m)
    assert not np.allclose(R_whole, R, rtol=1e-3)


def test_chunk_bounds_and_rows():
    nodes = np.arange(0.0, 100 * 3600.0 + 1.0, 60.0)
    b = chunk_bounds(nodes, 24.0)
    assert [nodes[i] / 3600.0 for i in b] == [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]  # equal, none above 24 h
    assert len(chunk_bounds(np.arange(0.0, 30 * 3600.0 + 1.0, 60.0), 24.0)) == 2  # up to 1.25 chunks: one
    assert chunk_bounds(np.arange(0.0, 16 * 3600.0 + 1.0, 60.0), 24.0) == [0, 960]
    assert vector_rows(2, [1], fix_major=True).tolist() == [1, 3, 5]
