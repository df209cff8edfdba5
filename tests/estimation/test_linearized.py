"""Linearised posterior and batch least squares: exact on a linear-Gaussian toy problem,
equal to the ensemble posterior on a weakly nonlinear short arc of brahe data, and the batch
fit's over-confidence shows."""

import numpy as np
import pytest

from inference.estimation.gauss_newton import damped_gauss_newton
from inference.estimation.methods import infer
from inference.truth.simulate import simulate_truth


def test_gauss_newton_is_the_exact_kalman_posterior_on_a_linear_model():
    rng = np.random.default_rng(4)
    p, d = 5, 40
    H = rng.standard_normal((d, p))
    R = np.diag(rng.uniform(0.5, 2.0, d))
    mu0 = rng.standard_normal(p)
    P0 = np.diag(rng.uniform(0.5, 3.0, p))
    x_true = rng.multivariate_normal(mu0, P0)
    y = H @ x_true + rng.multivariate_normal(np.zeros(d), R)
    Lr = np.linalg.cholesky(R)
    sp = np.sqrt(np.diag(P0))

    def assemble(x):
        zw = np.linalg.solve(Lr, y - H @ x)
        zp = (mu0 - x) / sp
        Ja = np.vstack([np.linalg.solve(Lr, H), np.diag(1 / sp)])
        z = np.concatenate([zw, zp])
        return z, Ja, float(z @ z), None

    res = damped_gauss_newton(assemble, lambda x, dlt: x + dlt, mu0.copy())
    # closed-form Kalman update
    K = P0 @ H.T @ np.linalg.inv(H @ P0 @ H.T + R)
    mean_k = mu0 + K @ (y - H @ mu0)
    cov_k = (np.eye(p) - K @ H) @ P0
    np.testing.assert_allclose(res.x, mean_k, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(np.linalg.inv(res.Ja.T @ res.Ja), cov_k, rtol=1e-8, atol=1e-12)
    assert res.converged and res.iterations <= 3


@pytest.fixture(scope="module")
def arc(make_scenario, short_arc):
    """The 3 h short arc measured every 5 min (37 times, no minimum spacing), no [prior]."""
    sc = make_scenario(short_arc, prior=None,
                       **{"measurements.interval_min": 5.0, "measurements.min_spacing_min": None})
    return sc, simulate_truth(sc, seed=5).measurements()


def test_linearized_equals_ensemble_on_short_arc(arc):
    sc, meas = arc
    lin = infer(sc, meas, method="linearized")
    ens = infer(sc, meas, ensemble_size=4000, seed=2, progress=False, residuals=False)
    for p in ("a1", "drag"):
        ml, sl = lin.estimate(p)
        me, se = ens.estimate(p)
        # Monte Carlo error of a 4000-member sigma ~1.1 %, of its mean ~0.1 sigma
        assert abs(sl / se - 1) < 0.06, (p, sl, se)
        assert abs(ml - me) < 0.3 * se, (p, ml, me, se)
    assert lin.extra["converged"]
    assert abs(lin.estimate("a1")[0] - 25.0) < 3 * lin.estimate("a1")[1]


@pytest.fixture(scope="module")
def empirical_arc(arc, make_scenario, tmp_path_factory):
    """The same arc and data with an empirical modelling-error covariance: two 6 h synthetic
    error arcs (0.3-2 cpr sinusoids of 0.3-1.5 um/s^2, radial and along-track correlated)."""
    from conftest import synthetic_error_arcs

    sc, meas = arc
    path = synthetic_error_arcs(8, along_from_radial=0.5).save(tmp_path_factory.mktemp("emp") / "arcs.npz")
    return make_scenario(sc, **{"inference.error_series": str(path)}), meas


def test_linearized_equals_ensemble_with_the_empirical_covariance(empirical_arc, arc):
    sc, meas = empirical_arc
    lin = infer(sc, meas, method="linearized")
    ens = infer(sc, meas, ensemble_size=4000, seed=2, progress=False, residuals=False)
    kernel = infer(arc[0], meas, method="linearized")
    assert abs(lin.estimate("a1")[1] / kernel.estimate("a1")[1] - 1) > 0.05  # the covariance matters here
    for p in ("a1", "drag"):
        ml, sl = lin.estimate(p)
        me, se = ens.estimate(p)
        assert abs(sl / se - 1) < 0.06, (p, sl, se)
        assert abs(ml - me) < 0.3 * se, (p, ml, me, se)


def test_batch_fit_is_over_confident(arc):
    sc, meas = arc
    lin = infer(sc, meas, method="linearized")
    bat = infer(sc, meas, method="batch")
    assert bat.method == "batch" and lin.method == "linearized"
    assert bat.estimate("a1")[1] < 0.5 * lin.estimate("a1")[1]
    # on 3 h the truncation error hides in the noise (both fits look consistent), yet the
    # batch sigma ignores it: the over-confidence only shows against the truth (Monte Carlo)
    assert lin.fit["chi2_per_dof"] < lin.fit["chi2_per_dof_bounds_95"][1]
