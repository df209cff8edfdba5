"""What the data could have seen: the minimum detectable strength (MDS) of the diagnosis
candidates, checked against closed forms, a Monte Carlo of the screening itself, the
diagnosis' own model (the plan's cheaper sensitivities) and a pointing error's cos-loss;
and the linearised cross-validation against a dense generalised-least-squares re-derivation."""

from __future__ import annotations

import types

import numpy as np
import pytest
from scipy import stats

from inference.dynamics.effects import EFFECT_NAMES, get_effect
from inference.workflows.diagnose import DiagnosisSettings, default_candidates
from inference.workflows.diagnose.confirmation import cv_folds
from inference.workflows.diagnose.fit import WhitenedProblem
from inference.workflows.diagnose.plan import plan, plan_problem
from inference.workflows.diagnose.power import (
    detection_threshold,
    minimum_detectable_along,
    noncentrality_for_power,
)
from inference.workflows.diagnose.screening import screen
from oed.measurements import measurement_vector


@pytest.mark.parametrize("alpha,k", [(0.05, 1), (0.05, 11), (0.01, 4)])
def test_threshold_and_noncentrality_match_the_normal_closed_form(alpha, k):
    """One dof: the statistic is (sqrt(lambda) + Z)^2, so c = z_{alpha/2k}^2 and the power is
    Phi(sqrt(lambda) - sqrt(c)) + Phi(-sqrt(lambda) - sqrt(c))."""
    c = detection_threshold(alpha, k, 1)
    assert c == pytest.approx(stats.norm.isf(alpha / (2 * k)) ** 2, rel=1e-12)
    lam = noncentrality_for_power(c, 1, 0.8)
    r = np.sqrt(lam)
    power = stats.norm.cdf(r - np.sqrt(c)) + stats.norm.cdf(-r - np.sqrt(c))
    assert power == pytest.approx(0.8, abs=1e-9)
    assert lam > noncentrality_for_power(c, 1, 0.5) > 0
    assert noncentrality_for_power(detection_threshold(alpha, k, 3), 3, 0.8) > lam  # more dof, more signal needed


def test_bad_power_inputs():
    with pytest.raises(ValueError, match="alpha"):
        detection_threshold(1.5, 3, 1)
    with pytest.raises(ValueError, match="power"):
        noncentrality_for_power(8.0, 1, 1.0)
    with pytest.raises(ValueError, match="k, df"):
        detection_threshold(0.05, 0, 1)


class _Linear:
    """A linear whitened problem: base columns J, candidate columns X (scaled parameters)
    for three registered effects of 1, 3 and 1 parameters."""

    def __init__(self, rng, n=120, p=4):
        self.J = rng.standard_normal((n, p))
        self.X = {e: rng.standard_normal((n, get_effect(e).n_parameters))
                  for e in ("srp", "measurement_bias", "thrust_drift")}

    def candidate_columns(self, fit, name):
        return self.X[name]


def test_screening_detects_at_the_mds_with_80_percent_power():
    """Monte Carlo of the real screening (score test + Holm over three candidates) on a
    linear problem: an effect hidden at its MDS is significant in 80 % of the draws (the
    Holm step-down can only add detections, by less than the MC error here)."""
    rng = np.random.default_rng(7)
    pb = _Linear(rng)
    fit = types.SimpleNamespace(Jw=pb.J, names=["a1", "x", "y", "z"], scales=np.ones(4))
    alpha = 0.05
    for name, u in (("srp", [1.0]), ("measurement_bias", [0.6, -0.8, 0.0])):
        s = minimum_detectable_along(pb, fit, name, u, len(pb.X), alpha)
        theta_scaled = s * np.asarray(u) / np.asarray(get_effect(name).scales)
        hits, n = 0, 1000
        for _ in range(n):
            y = rng.standard_normal(pb.J.shape[0]) + pb.X[name] @ theta_scaled
            z = y - pb.J @ np.linalg.lstsq(pb.J, y, rcond=None)[0]  # residual of the base fit
            res = {c["name"]: c for c in screen(pb, types.SimpleNamespace(Jw=pb.J, z=z), list(pb.X), alpha)}
            hits += res[name]["significant"]
        assert hits / n == pytest.approx(0.8, abs=0.04), (name, hits / n)


@pytest.fixture(scope="module")
def arc(make_scenario):
    """Seed 000's orbit, 6 h, thrust 25 um/s^2 over the first 3 h, every 10 min."""
    return make_scenario("seed000-example", name="power-6h", **{"maneuver.duration_h": 6.0,
                                                                   "maneuver.segments_h": [[0.0, 3.0]]})


def test_plan_model_gives_the_diagnosis_models_mds(arc):
    """The plan's degree-4 sensitivities give the MDS of the diagnosis' degree-30 model to 1 %."""
    cands = default_candidates(arc)
    t = arc.uniform_times_s()
    low = plan(arc, t)
    pb30, psi = WhitenedProblem.nominal(arc, t)  # the diagnosis' model: degree 30, harmonics to 40
    fit30 = pb30.linearization_at(psi)
    for e in low["detectability"]:
        for j, p in enumerate(e["parameters"]):
            u = np.zeros(get_effect(e["name"]).n_parameters)
            u[j] = 1.0
            full = minimum_detectable_along(pb30, fit30, e["name"], u, len(cands), 0.05)
            if p["mds"] is None:
                assert not np.isfinite(full), p["name"]
            else:
                assert p["mds"] == pytest.approx(full, rel=0.01), p["name"]
    assert low["runtime_s"] < 60
    bias = next(e for e in low["detectability"] if e["name"] == "thrust_misalignment_crosstrack")["parameters"][0]
    # a missed yaw y leaves the along-track thrust a cos y: the base fit reads a (1 - cos y) less
    y = np.radians(bias["mds"])
    assert bias["thrust_bias"][0]["bias_um_s2"] == pytest.approx(-25.0 * (1 - np.cos(y)), rel=0.1)


def test_linear_flag_of_the_registry(make_scenario):
    """``Effect.linear``: doubling the parameters doubles the signature (to 1e-3) exactly
    for the effects that claim it, and not for the others (3 h arc, 1.5 h firing)."""
    sc = make_scenario("seed000-example", name="linear-3h", **{"maneuver.duration_h": 3.0,
                                                                 "maneuver.segments_h": [[0.0, 1.5]]})
    pb, fit = plan_problem(sc, sc.uniform_times_s(), default_candidates(sc))  # every effect is in its step
    y0 = pb.y - fit.residual_m
    for name in EFFECT_NAMES:
        eff = get_effect(name)
        th = 3.0 * np.asarray(eff.scales) * (1.0 if name != "thrust_timing_offset" else np.array([0.0, 10.0]))
        d = []
        for f in (1.0, 2.0):
            theta = np.zeros(pb.lin.n_theta)
            theta[pb.theta_slices[name]] = f * th
            d.append(measurement_vector(pb.evaluate(fit.psi, theta)[0]) - y0)
        err = np.linalg.norm(d[1] - 2 * d[0]) / np.linalg.norm(d[1])
        if eff.linear:
            assert err < 1e-3, (name, err)
        else:
            assert err > 3e-3, (name, err)


def test_cross_validation_matches_dense_refits(arc):
    """The linearised K-fold CV of a fit equals, fold by fold, the generalised least-squares
    refit without the fold (dense R_TT^-1, no Cholesky whitening) and its prediction chi^2
    in the fold's own metric R_VV^-1."""
    pb, fit = plan_problem(arc, arc.uniform_times_s(), default_candidates(arc))
    rng = np.random.default_rng(3)
    pb.y = pb.y + rng.standard_normal(pb.y.size)  # data with noise, residual at the old point
    f = pb.fit((), fit.psi, max_iter=0)
    m, n = pb.m, f.n_data
    J = pb.lin.evaluate(f.psi)[1][:, [i for i, free in enumerate(pb.psi_free) if free]] * f.scales[None, :]
    r = f.residual_m
    Jp, zp = f.Jw[n:], f.z[n:]
    for sig in ("firing", "arc"):
        folds = cv_folds(m, sig)
        total = 0.0
        for test in folds:
            train = np.setdiff1d(np.arange(m), test)
            rt = (np.arange(3)[:, None] * m + train[None, :]).ravel()  # Eq. 3 rows
            rv = (np.arange(3)[:, None] * m + test[None, :]).ravel()
            Wt = np.linalg.inv(pb.R[np.ix_(rt, rt)])
            H = J[rt].T @ Wt @ J[rt] + Jp.T @ Jp
            d = np.linalg.solve(H, J[rt].T @ Wt @ r[rt] + Jp.T @ zp)
            e = r[rv] - J[rv] @ d
            total += float(e @ np.linalg.solve(pb.R[np.ix_(rv, rv)], e))
        assert pb.cross_validation_chi2(f, folds) == pytest.approx(total, rel=1e-6)


def test_settings_checks():
    with pytest.raises(ValueError, match="power"):
        DiagnosisSettings(power=1.2)
    with pytest.raises(ValueError, match="signature"):
        cv_folds(20, "middle")
    with pytest.raises(ValueError, match="folds"):
        cv_folds(3, "arc", 5)


def test_the_strength_that_tells_an_effect_from_its_alias():
    """An effect whose columns another candidate nearly shares: the alias is that candidate,
    the separation strength is the closed form sqrt(lambda* / |P_[J, X_f] x u|^2) (NumPy
    re-derivation), many times the MDS, and a Monte Carlo of the score test in the model that
    already has the alias detects the effect at that strength in 80 % of the draws."""
    from inference.workflows.diagnose.power import detectability, separable_along

    rng = np.random.default_rng(11)
    pb = _Linear(rng)
    pb.X["thrust_drift"] = 0.97 * pb.X["srp"] + 0.12 * rng.standard_normal(pb.X["srp"].shape)
    fit = types.SimpleNamespace(Jw=pb.J, names=["a1", "x", "y", "z"], scales=np.ones(4))
    fit.sigma = lambda q: 1.0
    alpha, k = 0.05, len(pb.X)
    rows = {d["name"]: d for d in detectability(pb, fit, list(pb.X), alpha)}
    assert rows["srp"]["alias"] == "thrust_drift" and rows["thrust_drift"]["alias"] == "srp"
    assert rows["srp"]["alias_correlation"] > 0.95
    sc = get_effect("srp").scales[0]
    x = pb.X["srp"][:, 0] / sc
    Q, _ = np.linalg.qr(np.hstack([pb.J, pb.X["thrust_drift"]]))
    px = x - Q @ (Q.T @ x)
    lam = noncentrality_for_power(detection_threshold(alpha, k, 1), 1, 0.8)
    s = separable_along(pb, fit, "srp", "thrust_drift", [1.0], k, alpha)
    assert s == pytest.approx(np.sqrt(lam / (px @ px)), rel=1e-9)
    assert rows["srp"]["parameters"][0]["separable_mds"] == pytest.approx(s, rel=1e-9)
    assert s > 5 * rows["srp"]["parameters"][0]["mds"]
    c = detection_threshold(alpha, k, 1)
    A = np.hstack([pb.J, pb.X["thrust_drift"]])
    u = px / np.linalg.norm(px)
    hits, n = 0, 1000
    for _ in range(n):
        y = rng.standard_normal(pb.J.shape[0]) + x * s
        z = y - A @ np.linalg.lstsq(A, y, rcond=None)[0]  # residual of the model with the alias
        hits += (u @ z) ** 2 > c
    assert abs(hits / n - 0.8) < 4 * np.sqrt(0.16 / n)
