"""Ensemble Kalman update (seed 000, Algorithm 1, Eqs. 7-8) against the closed-form Kalman
posterior of a linear-Gaussian problem."""

import numpy as np
import pytest

from inference.estimation import enkf as enku


def _problem(seed=0, p=4, d=12, sigma=0.5):
    rng = np.random.default_rng(seed)
    H = rng.normal(size=(d, p))
    m0 = rng.normal(size=p) * 3.0
    L = rng.normal(size=(p, p)) * 0.6 + np.eye(p)
    P0 = L @ L.T
    truth = rng.multivariate_normal(m0, P0)
    y = H @ truth + rng.normal(0.0, sigma, size=d)
    Rinv = np.eye(d) / sigma**2
    P = np.linalg.inv(np.linalg.inv(P0) + H.T @ Rinv @ H)
    m = P @ (np.linalg.solve(P0, m0) + H.T @ Rinv @ y)
    return H, m0, P0, y, sigma, m, P


def _run(H, m0, P0, y, sigma, N, seed, method="cholesky"):
    rng = np.random.default_rng(seed)
    Psi = rng.multivariate_normal(m0, P0, size=N)
    F = Psi @ H.T
    Lam = enku.perturb(F, sigma, rng)
    return enku.enkf_update(Psi, Lam, y, noise_sigma_m=sigma, predicted=F, method=method)


@pytest.mark.parametrize("method", ["cholesky", "svd"])
def test_matches_closed_form_kalman_within_mc_error(method):
    H, m0, P0, y, sigma, m, P = _problem()
    N, R = 20000, 12
    means, covs = [], []
    for r in range(R):
        post = _run(H, m0, P0, y, sigma, N, seed=100 + r, method=method)
        s = enku.summarize(post)
        means.append(s.mean)
        covs.append(s.covariance)
    means, covs = np.array(means), np.array(covs)
    # Monte Carlo error of one run, measured from the spread of the replicates
    mean_err = means.std(axis=0, ddof=1)
    cov_err = covs.std(axis=0, ddof=1)
    # each run is within 5 MC sigma of the exact posterior ...
    assert np.all(np.abs(means - m) <= 5 * mean_err + 1e-12)
    assert np.all(np.abs(covs - P) <= 5 * cov_err + 1e-12)
    # ... the average of R runs within 4 MC sigma / sqrt(R) (no bias at this resolution)
    assert np.all(np.abs(means.mean(0) - m) <= 4 * mean_err / np.sqrt(R) + 1e-12)
    assert np.all(np.abs(covs.mean(0) - P) <= 4 * cov_err / np.sqrt(R) + 1e-12)
    # and the MC error itself is small: the posterior sigma is recovered to ~1 %
    assert np.allclose(np.sqrt(np.diag(covs.mean(0))), np.sqrt(np.diag(P)), rtol=0.02)


def test_reproducible_with_seed():
    H, m0, P0, y, sigma, *_ = _problem()
    a = _run(H, m0, P0, y, sigma, 500, seed=7)
    b = _run(H, m0, P0, y, sigma, 500, seed=7)
    c = _run(H, m0, P0, y, sigma, 500, seed=8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_gain_equals_explicit_formula():
    rng = np.random.default_rng(3)
    Psi = rng.normal(size=(300, 5))
    Lam = Psi @ rng.normal(size=(5, 40)) + rng.normal(size=(300, 40))
    Cpl, Sl = enku.sample_covariances(Psi, Lam)
    assert np.allclose(Cpl, np.cov(Psi.T, Lam.T)[:5, 5:])
    K = enku.kalman_gain(Psi, Lam, method="cholesky")
    assert np.allclose(K, Cpl @ np.linalg.inv(Sl), rtol=1e-8, atol=1e-10)
    # svd formulation with the exact noise covariance
    F = Lam - rng.normal(size=Lam.shape) * 0.0
    Ks = enku.kalman_gain(Psi, Lam, noise_sigma_m=0.7, predicted=F, method="svd")
    Cf = np.cov(F, rowvar=False)
    assert np.allclose(Ks, Cpl @ np.linalg.inv(Cf + 0.49 * np.eye(40)), rtol=1e-8, atol=1e-10)


def test_svd_handles_more_measurements_than_members():
    H, m0, P0, y, sigma, m, P = _problem(p=3, d=400, sigma=2.0, seed=5)
    post = _run(H, m0, P0, y, sigma, 200, seed=1, method="svd")
    s = enku.summarize(post)
    assert np.all(np.abs(s.mean - m) < 6 * np.sqrt(np.diag(P)))
    with pytest.raises(ValueError, match="singular"):
        rng = np.random.default_rng(0)
        Psi = rng.normal(size=(50, 3))
        enku.kalman_gain(Psi, Psi @ H.T[:, :100], method="cholesky")


def test_nis_is_chi2_distributed_for_consistent_model():
    H, m0, P0, _, sigma, *_ = _problem(d=12)
    rng = np.random.default_rng(11)
    vals = []
    for r in range(60):
        truth = rng.multivariate_normal(m0, P0)
        y = H @ truth + rng.normal(0.0, sigma, size=H.shape[0])
        Psi = rng.multivariate_normal(m0, P0, size=400)
        Lam = enku.perturb(Psi @ H.T, sigma, rng)
        res = enku.nis(Lam, y)
        vals.append(res.value)
    vals = np.array(vals)
    assert res.dof == 12 and res.lower < 12 < res.upper
    # mean of chi2(12) is 12 with sd sqrt(24)/sqrt(60) = 0.63 for the average
    assert abs(vals.mean() - 12) < 4 * np.sqrt(24 / 60) + 0.5
    # a biased model is flagged
    Lam_bad = enku.perturb(Psi @ H.T + 20.0, sigma, rng)
    assert not enku.nis(Lam_bad, y).consistent


def test_summary_quantiles_and_correlation():
    rng = np.random.default_rng(2)
    Psi = rng.multivariate_normal([1.0, -2.0], [[4.0, 1.2], [1.2, 1.0]], size=40000)
    s = enku.summarize(Psi)
    assert s.quantile_levels == enku.QUANTILE_LEVELS
    assert np.allclose(s.quantiles[2], [1.0, -2.0], atol=0.05)
    assert np.allclose(s.quantiles[[1, 3]], [[-1.0, -3.0], [3.0, -1.0]], atol=0.06)
    assert np.allclose(s.sigma, [2.0, 1.0], rtol=0.02)
    assert abs(s.correlation[0, 1] - 0.6) < 0.02


def test_bad_inputs_name_the_input():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="Psi: an ensemble needs at least 2 members"):
        enku.enkf_update(np.zeros((1, 3)), np.zeros((1, 4)), np.zeros(4))
    with pytest.raises(ValueError, match="member counts differ"):
        enku.enkf_update(rng.normal(size=(5, 3)), rng.normal(size=(6, 4)), np.zeros(4))
    with pytest.raises(ValueError, match="observed: expected 4"):
        enku.enkf_update(rng.normal(size=(6, 3)), rng.normal(size=(6, 4)), np.zeros(5))
    with pytest.raises(ValueError, match="method"):
        enku.kalman_gain(rng.normal(size=(6, 3)), rng.normal(size=(6, 4)), method="inverse")
    with pytest.raises(ValueError, match="Lam: non-finite"):
        lam = rng.normal(size=(6, 4))
        lam[2, 1] = np.nan
        enku.enkf_update(rng.normal(size=(6, 3)), lam, np.zeros(4))
