"""The iterative ensemble smoother (``method="ies"``, :mod:`inference.estimation.ies`):

* its first iteration is seed 000's single update (the same arrays to rounding);
* on a linear-Gaussian problem whose members carry their own modelling-error realisation
  (as the propagated process noise does) it recovers the closed-form posterior with the
  modelling error in the noise, ``(P0^-1 + H^T (I + C_n)^-1 H)^-1``;
* on a nonlinear problem with a posterior 13x narrower than the prior, where the single update
  is off by 3 sigma in a mean and 4x in a sigma, it matches the Laplace posterior at the
  maximum a posteriori point (what the linearised fit computes) to 0.1 sigma and 3 %;
* a tenth of the members decides convergence after a step above the tolerance, without
  another full propagation;
* on the short brahe arc it runs the compiled dynamics with process noise, converges, and says
  so, and an iteration limit it cannot converge within is reported (stderr, extra, verdict).
"""

import numpy as np
import pytest

from inference.estimation import enkf
from inference.estimation.ies import central_sensitivity, ies_iterate


def _linear(seed=0, p=4, d=30, N=4000):
    rng = np.random.default_rng(seed)
    H = rng.normal(size=(d, p))
    m0 = rng.normal(size=p)
    P0 = np.diag([25.0, 16.0, 9.0, 4.0])
    L = rng.normal(size=(d, 4))
    Cn = L @ L.T + 0.5 * np.eye(d)  # the modelling error, larger than the whitened noise
    C = Cn + np.eye(d)
    y = H @ rng.multivariate_normal(m0, P0) + rng.multivariate_normal(np.zeros(d), C)
    P = np.linalg.inv(np.linalg.inv(P0) + H.T @ np.linalg.solve(C, H))
    m = P @ (np.linalg.solve(P0, m0) + H.T @ np.linalg.solve(C, y))
    X0 = rng.multivariate_normal(m0, P0, size=N)
    B = rng.multivariate_normal(np.zeros(d), Cn, size=N)  # each member's own modelling error
    E = rng.normal(size=(N, d))  # the measurement perturbations
    return H, y, m, P, X0, B, E


def test_first_iteration_is_the_single_update():
    H, y, _, _, X0, B, E = _linear(N=500)
    Y0 = X0 @ H.T + B
    res = ies_iterate(X0, Y0, y - E, lambda X, it: X @ H.T + B, max_iter=1)
    single = enkf.enkf_update(X0, Y0 + E, y, noise_sigma_m=1.0, predicted=Y0, method="svd")
    assert np.allclose(res.ensemble, single, rtol=0, atol=1e-9 * np.abs(single).max())
    assert not res.converged and "iteration limit" in res.status


@pytest.mark.parametrize("sensitivity", ["secant", "central"])
def test_linear_gaussian_with_member_noise_matches_closed_form(sensitivity):
    H, y, m, P, X0, B, E = _linear()
    s = np.sqrt(np.diag(P))
    # noise-free central differences, as the scenario path takes them
    sens = None if sensitivity == "secant" else (lambda X, it: central_sensitivity(lambda Q: Q @ H.T, X, None))
    res = ies_iterate(X0, X0 @ H.T + B, y - E, lambda X, it: X @ H.T + B, max_iter=6, sensitivity=sens)
    assert res.converged and len(res.history) <= 3, res.history
    mean, sigma = res.ensemble.mean(axis=0), res.ensemble.std(axis=0, ddof=1)
    # Monte Carlo error at N = 4000: 0.016 sigma on a mean, 1.1 % on a sigma
    assert np.all(np.abs(mean - m) / s < 0.08), (mean - m) / s
    assert np.all(np.abs(sigma / s - 1.0) < 0.04), sigma / s
    assert np.allclose(np.cov(res.ensemble, rowvar=False), P, rtol=0.0, atol=0.06 * np.outer(s, s).max())


def test_a_tenth_of_the_members_decides_convergence_without_a_full_iteration():
    g, y, x_map, P, X0, B, E = _nonlinear(beta=0.01)  # mildly nonlinear: iteration 2 steps 0.4 sigma
    calls = []

    def forward(X, it):
        calls.append(X.shape[0])
        return g(X) + B[:X.shape[0]]  # members 0..n-1 keep their own modelling error

    res = ies_iterate(X0, g(X0) + B, y - E, forward, max_iter=6, check=forward, check_members=200)
    assert res.converged and calls == [2000, 200], (calls, res.history)
    assert max(res.history[-1]["step_sigma"].values()) > 0.1  # the full step alone would not have stopped
    assert res.history[-1]["check"]["members"] == 200 and max(res.history[-1]["check"]["step_sigma"].values()) < 0.1
    s = np.sqrt(np.diag(P))
    assert np.all(np.abs(res.ensemble.mean(axis=0) - x_map) / s < 0.1)
    assert np.all(np.abs(res.ensemble.std(axis=0, ddof=1) / s - 1.0) < 0.03)


def _nonlinear(seed=0, N=2000, beta=0.15):
    """``g(x) = z + beta z^2``, ``z = H x`` (a quadratic trend in a 3-parameter polynomial)."""
    rng = np.random.default_rng(seed)
    d = 40
    t = np.linspace(0.0, 1.0, d)
    H = 3.0 * np.stack([np.ones(d), t, t**2], axis=1)
    m0, P0 = np.array([1.0, 0.5, -0.5]), np.eye(3)

    def g(X):
        Z = np.atleast_2d(X) @ H.T
        return Z + beta * Z**2

    L = rng.normal(size=(d, 5))
    Cn = 0.1 * L @ L.T + 0.5 * np.eye(d)
    C = Cn + np.eye(d)
    y = g(np.array([1.3, 0.2, -0.1]))[0] + rng.multivariate_normal(np.zeros(d), C)
    x = m0.copy()  # the maximum a posteriori point by Gauss-Newton with the exact Jacobian
    for _ in range(50):
        J = (1.0 + 2.0 * beta * (H @ x))[:, None] * H
        A = np.linalg.inv(P0) + J.T @ np.linalg.solve(C, J)
        x = x + np.linalg.solve(A, J.T @ np.linalg.solve(C, y - g(x)[0]) - np.linalg.solve(P0, x - m0))
    J = (1.0 + 2.0 * beta * (H @ x))[:, None] * H
    P = np.linalg.inv(np.linalg.inv(P0) + J.T @ np.linalg.solve(C, J))
    X0 = rng.multivariate_normal(m0, P0, size=N)
    B = rng.multivariate_normal(np.zeros(d), Cn, size=N)
    E = rng.normal(size=(N, d))
    return g, y, x, P, X0, B, E


def test_nonlinear_case_the_single_update_error_is_removed():
    g, y, x_map, P, X0, B, E = _nonlinear()
    s = np.sqrt(np.diag(P))
    Y0 = g(X0) + B
    single = enkf.enkf_update(X0, Y0 + E, y, noise_sigma_m=1.0, predicted=Y0, method="svd")
    res = ies_iterate(X0, Y0, y - E, lambda X, it: g(X) + B, max_iter=8)
    assert res.converged, res.status

    def errors(ens):
        return (np.abs(ens.mean(axis=0) - x_map) / s).max(), np.abs(ens.std(axis=0, ddof=1) / s - 1.0).max()

    single_mean, single_sigma = errors(single)
    ies_mean, ies_sigma = errors(res.ensemble)
    assert single_mean > 1.0 and single_sigma > 0.5  # the single linear step across the prior fails here
    assert ies_mean < 0.1 and ies_sigma < 0.03, (ies_mean, ies_sigma)


def test_on_the_short_arc_with_process_noise(simulated_arc, capsys):
    from inference.estimation.methods import METHOD_ALIASES, estimate, method_name
    from inference.estimation.settings import EstimationSettings

    sc, truth = simulated_arc
    assert method_name("SIES") == "ies" and METHOD_ALIASES["iterative"] == "ies"
    settings = EstimationSettings(ensemble_size=400, progress=False, residuals=False)
    post = estimate(sc, truth.measurements(), "ies", settings)
    lin = estimate(sc, truth.measurements(), "linearized", EstimationSettings(progress=False))
    assert post.method == "ies" and post.extra["converged"] and post.extra["process_noise"]
    assert 2 <= post.extra["iterations"] == len(post.history) <= settings.iterations
    assert post.history[0]["propagated"] is False and all(h["propagated"] for h in post.history[1:])
    assert post.nis is not None and post.verdict["level"] != "FAILED"
    for name in ("a1", "drag"):  # 400 members: 3.5 % sampling error on a sigma
        (m, sd), (ml, sl) = post.estimate(name), lin.estimate(name)
        assert abs(m - ml) < 0.35 * sl and abs(sd / sl - 1.0) < 0.15, (name, m, sd, ml, sl)
    capsys.readouterr()
    stuck = estimate(sc, truth.measurements(), "ies",
                     EstimationSettings(ensemble_size=400, progress=False, residuals=False, iterations=1))
    assert stuck.extra["converged"] is False and "iteration limit" in stuck.extra["ies_status"]
    assert stuck.verdict["level"] == "FAILED" and "did not converge" in " ".join(stuck.verdict["failures"])
    assert "ies did not converge" in capsys.readouterr().err
