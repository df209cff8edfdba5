"""One thruster over many firings: the common thrust, its drift and spread from the per-firing
posterior, checked against the closed form, a Monte Carlo of the random-effects model, and a
campaign inferred on brahe truth."""

from __future__ import annotations

import numpy as np
import pytest

from inference.estimation.common_thrust import common_thrust
from oed.scenario import ScenarioError


def test_equal_independent_firings_give_the_mean_and_its_standard_error():
    a = np.array([21.9, 22.1, 22.0, 22.3, 21.7])
    r = common_thrust(a, 0.04 * np.eye(5), np.arange(5) * 12.0, drift=False, spread_um_s2=0.0)
    assert r["thrust_um_s2"] == pytest.approx(a.mean()) and r["sigma_um_s2"] == pytest.approx(0.2 / np.sqrt(5))
    assert r["homogeneity"]["chi2"] == pytest.approx(np.sum((a - a.mean()) ** 2) / 0.04)
    assert r["homogeneity"]["dof"] == 4 and r["drift_um_s2_per_day"] is None


def _random_spd(rng, n, scale):
    G = rng.standard_normal((n, n)) * 0.3 + np.eye(n)
    return scale**2 * (G @ G.T) / n


@pytest.mark.parametrize("spread_given", [True, False])
def test_the_common_thrust_and_drift_are_calibrated_over_replicates(spread_given):
    """2000 campaigns of 8 firings drawn from the model (correlated firing errors, spread 0.03,
    drift 0.05 per day): the normalised errors of the common thrust and of the drift have std
    ~1 with the spread given, and at most 1 (0.92 measured: conservative) with it integrated out."""
    rng = np.random.default_rng(11)
    n, s, a0, d = 8, 0.03, 22.0, 0.05
    t = 1.0 + 21.0 * np.arange(n)             # mid times, h: a firing every 21 h
    C = _random_spd(rng, n, 0.04)
    Lc = np.linalg.cholesky(C)
    za, zd, spreads = [], [], []
    for _ in range(2000):
        tau = (t - t.mean()) / 24.0
        a = a0 + d * tau + s * rng.standard_normal(n) + Lc @ rng.standard_normal(n)
        r = common_thrust(a, C, t, spread_um_s2=s if spread_given else None)
        za.append((r["thrust_um_s2"] - a0) / r["sigma_um_s2"])
        zd.append((r["drift_um_s2_per_day"] - d) / r["drift_sigma_um_s2_per_day"])
        spreads.append(r["spread_um_s2"])
    lo, hi = (0.95, 1.05) if spread_given else (0.8, 1.05)
    assert abs(np.mean(za)) < 0.08 and lo < np.std(za) < hi, (np.mean(za), np.std(za))
    assert abs(np.mean(zd)) < 0.08 and lo < np.std(zd) < hi, (np.mean(zd), np.std(zd))
    if not spread_given:
        assert 0.5 * s < np.median(spreads) < 1.5 * s


def test_homogeneity_test_holds_its_level_and_sees_a_spread():
    rng = np.random.default_rng(5)
    n = 10
    C = _random_spd(rng, n, 0.05)
    Lc = np.linalg.cholesky(C)
    t = np.arange(n) * 10.0
    p_same = [common_thrust(20.0 + Lc @ rng.standard_normal(n), C, t, spread_um_s2=0.0)["homogeneity"]["p_value"]
              for _ in range(2000)]
    assert abs(np.mean(np.array(p_same) < 0.05) - 0.05) < 0.015  # chi^2(n - 2) under one thrust
    r = common_thrust(20.0 + 0.3 * rng.standard_normal(n) + Lc @ rng.standard_normal(n), C, t)
    assert not r["consistent"] and "differ beyond their error bars" in r["message"]
    assert 0.1 < r["spread_um_s2"] < 0.6


@pytest.mark.parametrize("maneuver, message", [
    ({"thrust_model": "shared"}, r"maneuver\.thrust_model: expected one of per-firing, common"),
    ({"thrust_drift": True}, r"maneuver\.thrust_drift: applies to thrust_model = \"common\""),
    ({"thrust_model": "common", "thrust_drift": True, "segments_h": [[0.0, 1.0], [2.0, 3.0]],
      "true_acceleration_um_s2": [20.0, 20.0]},
     r"needs at least 3 firings .* got 2; set maneuver\.thrust_drift = false"),
    ({"thrust_model": "common", "firing_spread_um_s2": -1.0}, r"maneuver\.firing_spread_um_s2: expected"),
])
def test_bad_thrust_models_name_the_key(make_scenario, maneuver, message):
    base = {"maneuver.segments_h": [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]], "maneuver.true_acceleration_um_s2": [20.0] * 3}
    with pytest.raises(ScenarioError, match=message):
        make_scenario("seed000-example", **{**base, **{f"maneuver.{k}": v for k, v in maneuver.items()}})


def test_a_campaign_on_brahe_truth_gives_its_common_thrust(make_scenario, tmp_path):
    """Four 1 h firings at 20 um/s^2 on a 9 h arc of seed 000's orbit, brahe truth: the common
    thrust within 3 sigma of 20 and the firings consistent; with the spread known to be nil,
    its sigma below every firing's own."""
    from inference.estimation.methods import infer
    from inference.truth.simulate import simulate_truth

    sc = make_scenario("seed000-example", **{
        "maneuver.duration_h": 9.0, "maneuver.segments_h": None, "maneuver.true_acceleration_um_s2": 20.0,
        "maneuver.campaign": {"first_start_h": 0.5, "period_h": 2.0, "length_h": 1.0, "count": 4},
        "maneuver.thrust_model": "common", "measurements.interval_min": 5.0})
    post = infer(sc, simulate_truth(sc, seed=3).measurements(), method="linearized", progress=False)
    c = post.extra["common_thrust"]
    assert c["firings"] == 4 and c["consistent"]
    assert abs(c["thrust_um_s2"] - 20.0) < 3 * c["sigma_um_s2"]
    # with the spread known to be nil (one thrust, as simulated) the firings average down
    import dataclasses

    from inference.estimation.common_thrust import common_thrust_of

    c0 = common_thrust_of(post, dataclasses.replace(sc.maneuver, firing_spread_um_s2=0.0))
    sig = [post.estimate(f"a{j}")[1] for j in range(1, 5)]
    assert c0["sigma_um_s2"] < min(sig) and abs(c0["thrust_um_s2"] - 20.0) < 3 * c0["sigma_um_s2"]
    assert c0["sigma_um_s2"] < c["sigma_um_s2"]  # an unknown spread costs precision
    post.write(tmp_path)
    assert '"common_thrust"' in (tmp_path / "posterior.json").read_text()
