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


def test_the_chained_error_bar_is_taken_where_the_fit_ends(four_days):
    """The posterior covariance is (J^T R^-1 J + P0^-1)^-1 with J and R both at the estimate.  On
    days of seed 000's kernels the drag and thrust columns of J lie almost in the span of the
    modelling error's Jacobian, so an R held where a pass started (a few thousandths of an
    um/s^2 away) reads a spurious remainder as information: the reference here whitens J with a
    chained R built afresh at the estimate, with the step covariance straight from the kernels."""
    from inference.dynamics.linearization import Linearization
    from inference.estimation.chained import ChainedWhitener
    from inference.estimation.priors import prior_spec

    sc, meas = four_days
    post = infer(sc, meas, method="linearized")
    assert post.extra["modelling_error_covariance"]["representation"] == "chained"
    lin = Linearization(sc, meas.times_s)
    psi = post.summary.mean
    names = list(lin.parameter_names)
    spec = prior_spec(sc, meas.times_s, meas.positions_m, names=names)
    cov_fix = np.broadcast_to(np.eye(3) * sc.measurements.sigma_m**2, (lin.m, 3, 3)).copy()
    W = ChainedWhitener(lin, psi, lin.step_covariance, cov_fix)
    Z = W.whiten(lin.evaluate(psi)[1])
    cov = np.linalg.inv(Z.T @ Z + np.diag(1.0 / spec.sigma**2))
    for p in ("a1", "drag"):
        i = names.index(p)
        assert abs(post.estimate(p)[1] / np.sqrt(cov[i, i]) - 1) < 0.01, (p, post.estimate(p)[1], np.sqrt(cov[i, i]))
    a, sa = post.estimate("a1")
    assert abs(a - 25.0) < 3 * sa, (a, sa)
