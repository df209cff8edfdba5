"""A fit over more than a day: arc continuation and the chained covariance end to end on brahe
data, against the dense covariance of the same arc (with seed 000's kernels, whose correlations
are tens of seconds long, dropping them across a join changes nothing measurable)."""

from __future__ import annotations

import numpy as np
import pytest

import inference.estimation.linearized as linearized
from inference.estimation.methods import infer
from inference.truth.simulate import simulate_truth


@pytest.fixture(scope="module")
def day_and_a_half(make_scenario):
    sc = make_scenario("seed000-example", name="day-and-a-half", **{
        "maneuver.duration_h": 36.0, "maneuver.segments_h": [[2.0, 14.0]], "measurements.interval_min": 30.0,
        "measurements.min_spacing_min": None})
    return sc, simulate_truth(sc, seed=11).measurements()


def test_a_long_arc_is_chained_and_agrees_with_the_dense_covariance(day_and_a_half, monkeypatch):
    sc, meas = day_and_a_half
    post = infer(sc, meas, method="linearized")
    rep = post.extra["modelling_error_covariance"]
    assert rep == {"representation": "chained", "chunk_h": 24.0, "chunks": 2}
    assert [s["arc_h"] for s in post.extra["continuation"]] == [16.0]  # then the whole 36 h
    assert post.extra["converged"] and post.verdict["level"] != "FAILED"
    a, sa = post.estimate("a1")
    assert abs(a - 25.0) < 3 * sa, (a, sa)
    monkeypatch.setattr(linearized, "chunk_bounds", lambda nodes: [0, len(nodes) - 1])  # the dense R
    dense = infer(sc, meas, method="linearized")
    assert dense.extra["modelling_error_covariance"] == {"representation": "dense"}
    for p in ("a1", "drag"):
        (m_c, s_c), (m_d, s_d) = post.estimate(p), dense.estimate(p)
        assert abs(s_c / s_d - 1) < 0.02, (p, s_c, s_d)
        assert abs(m_c - m_d) < 0.1 * s_d, (p, m_c, m_d, s_d)
    assert abs(post.fit["chi2"] / dense.fit["chi2"] - 1) < 0.02
    flagged = {f["index"] for f in post.outliers["flagged"]}
    assert flagged == {f["index"] for f in dense.outliers["flagged"]}
    np.testing.assert_allclose(post.residuals["band_rsw_m"], dense.residuals["band_rsw_m"], rtol=0.05)


@pytest.fixture(scope="module")
def four_days(make_scenario):
    sc = make_scenario("seed000-example", name="four-days", **{
        "maneuver.duration_h": 96.0, "maneuver.segments_h": [[0.0, 8.0]], "measurements.interval_min": 60.0,
        "measurements.min_spacing_min": None})
    return sc, simulate_truth(sc, seed=5).measurements()


@pytest.fixture(scope="module")
def four_days_fit(four_days):
    sc, meas = four_days
    return sc, meas, infer(sc, meas, method="linearized")


def test_the_chained_error_bar_is_taken_where_the_fit_ends(four_days_fit):
    """The posterior covariance is (J^T R^-1 J + P0^-1)^-1 with J and R both at the estimate and J
    the derivative of the propagated positions.  On days of seed 000's kernels the drag and
    thrust columns of J lie almost in the span of the modelling error's Jacobian: an R held
    where a pass started (a few thousandths of an um/s^2 away) reads a spurious remainder as
    information, and so do the variational step's columns (the split gravity held constant in
    them).  The reference: a chained R built afresh at the estimate (step covariance straight
    from the kernels) whitening central differences of the linearisation's own positions."""
    from inference.dynamics.linearization import Linearization
    from inference.estimation.chained import ChainedWhitener
    from inference.estimation.priors import prior_spec
    from oed.measurements import measurement_vector

    sc, meas, post = four_days_fit
    assert post.extra["modelling_error_covariance"]["representation"] == "chained"
    assert post.extra["converged"] and post.verdict["level"] != "FAILED", post.extra["fit_status"]
    lin = Linearization(sc, meas.times_s)
    psi = post.summary.mean
    names = list(lin.parameter_names)
    spec = prior_spec(sc, meas.times_s, meas.positions_m, names=names)
    J = np.empty((3 * meas.times_s.size, len(names)))
    for i, h in enumerate(1e-3 * spec.sigma):
        e = np.zeros(len(names))
        e[i] = h
        J[:, i] = (measurement_vector(lin.evaluate(psi + e)[0]) - measurement_vector(lin.evaluate(psi - e)[0])) / (2 * h)
    cov_fix = np.broadcast_to(np.eye(3) * sc.measurements.sigma_m**2, (lin.m, 3, 3)).copy()
    W = ChainedWhitener(lin, psi, lin.step_covariance, cov_fix)
    Z = W.whiten(J)
    cov = np.linalg.inv(Z.T @ Z + np.diag(1.0 / spec.sigma**2))
    Zv = W.whiten(lin.evaluate(psi)[1])
    cov_v = np.linalg.inv(Zv.T @ Zv + np.diag(1.0 / spec.sigma**2))
    for p in ("a1", "drag"):
        i = names.index(p)
        assert abs(post.estimate(p)[1] / np.sqrt(cov[i, i]) - 1) < 0.01, (p, post.estimate(p)[1], np.sqrt(cov[i, i]))
    i = names.index("drag")  # the variational columns alone would give another error bar
    assert abs(np.sqrt(cov_v[i, i] / cov[i, i]) - 1) > 0.02, (cov_v[i, i], cov[i, i])
    a, sa = post.estimate("a1")
    assert abs(a - 25.0) < 3 * sa, (a, sa)


def test_the_plan_predicted_before_launch_is_the_fits_error_bar(four_days_fit):
    """The full-model prediction of a long arc (chained covariance at the nominal trajectory,
    before any data) against the error bar the fit of brahe truth then reports: within 5 %
    (the designer's target is 10 %)."""
    from inference.information.chained_prediction import predict_chained

    sc, _, post = four_days_fit
    pred = predict_chained(sc)
    assert pred["representation"] == "chained" and pred["chunks"] == 4 and pred["measurements"] == 97
    for p in ("a1", "drag", "x0", "vy0"):
        assert abs(pred["sigma"][p] / post.estimate(p)[1] - 1) < 0.05, (p, pred["sigma"][p], post.estimate(p)[1])


def test_a_chunk_the_screen_cannot_factor_is_named(monkeypatch):
    """A chunk whose marginal covariance is not positive definite to rounding stops the screen with
    an arithmetic error naming the fixes and hours (the CLI's exit 4, internal failure), not a
    bare LinAlgError."""
    from types import SimpleNamespace

    import inference.estimation.outliers as outliers

    obs = SimpleNamespace(count=2, times_s=np.array([0.0, 7200.0]),
                          subset=lambda fixes: SimpleNamespace(whiten=lambda X: np.asarray(X)))
    spec = SimpleNamespace(center=np.zeros(1), sigma=np.ones(1), kinds=["gaussian"], names=["a1"])
    bad = -np.eye(6)  # not positive definite
    with pytest.raises(ArithmeticError, match=r"fixes 0-1 \(0-2 h\) is not positive definite"):
        outliers.screen_chunks(obs, np.zeros((2, 3)), [(np.array([0, 1]), bad)], np.zeros((6, 1)), np.zeros(1),
                               spec, np.array([True]), 4.0, "GPS")
