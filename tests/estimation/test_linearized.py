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


def test_a_stall_with_a_large_decrement_is_not_converged():
    """Levenberg-Marquardt whose Jacobian points the wrong way can lower the cost by no damping:
    that stall is reported as such, not as an optimum (the decrement says 50 chi^2 is left)."""
    y = np.array([10.0, -4.0])

    def assemble(x):  # cost |y - x|^2, Jacobian of the wrong sign
        z = y - x
        return z, -np.eye(2), float(z @ z), None

    res = damped_gauss_newton(assemble, lambda x, d: x + d, np.zeros(2))
    assert res.status == "stalled" and not res.converged
    assert res.decrement == pytest.approx(float(y @ y))  # g^T H^-1 g of the first step
    good = damped_gauss_newton(lambda x: (y - x, np.eye(2), float((y - x) @ (y - x)), None),
                               lambda x, d: x + d, np.zeros(2))
    assert good.status == "converged" and good.converged
    np.testing.assert_allclose(good.x, y)


def test_continuation_prefix_covariance_is_the_prefix_arcs_own(make_scenario):
    """The continuation fits a prefix of the fixes with the prefix rows and columns of the whole
    arc's R: the modelling error of a later step moves no earlier position, so that block equals
    the R of a linearization built for the prefix alone (checked here on a 6 h arc, degree 4)."""
    from inference.dynamics.linearization import Linearization
    from inference.estimation.continuation import continuation_stages
    from oed.measurements import vector_rows

    sc = make_scenario("seed000-example", **{"maneuver.duration_h": 6.0, "maneuver.segments_h": [[0.5, 2.0]]})
    t = np.arange(0.0, 6 * 3600.0 + 1.0, 900.0)
    full = Linearization(sc, t, degree=4, compiled=False)
    psi = full.nominal_psi()
    k = 13  # the fixes up to 3 h
    part = Linearization(sc, t[:k], degree=4, compiled=False)
    rows = vector_rows(t.size, np.arange(k))
    R_full = full.noise_covariance(psi)
    np.testing.assert_allclose(R_full[np.ix_(rows, rows)], part.noise_covariance(psi), rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(full.evaluate(psi)[1][rows], part.evaluate(psi)[1], rtol=1e-10, atol=1e-9)
    # the stages: 16 h, doubled, the last one every fix; arcs up to 20 h have one stage
    assert continuation_stages(t) == [t.size]
    week = np.arange(0.0, 7 * 86400.0 + 1.0, 60.0)
    counts = continuation_stages(week)
    assert [round(week[c - 1] / 3600.0) for c in counts] == [16, 32, 64, 128, 168]
    assert counts[-1] == week.size
    with pytest.raises(ValueError, match="growth"):
        continuation_stages(week, growth=1.0)
