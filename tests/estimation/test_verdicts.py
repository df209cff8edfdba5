"""The graded verdicts against scipy.stats.chi2, the ensemble-size floor, the data gate on
brahe data with the mistakes of issue 15 planted in it, the thrust headline against F = m a,
and messages in plain numbers."""

from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest
from scipy import stats

from inference.estimation.consistency import (
    InconsistentMeasurements,
    check_orbit_consistency,
)
from inference.estimation.settings import (
    EstimationSettings,
    check_ensemble_size,
    ensemble_floor,
)
from inference.estimation.verdicts import (
    FAIL_P_VALUE,
    PRIOR_SIGMAS_FAIL,
    chi2_verdict,
    posterior_verdict,
)
from oed.results import plain
from oed.scenario import ScenarioError, Spacecraft, scenario_from_dict

# --------------------------------------------------------------------------------------
# verdict thresholds: the band and the FAILED level are scipy's chi-square quantiles
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("dof", [12, 291, 5000])
def test_verdict_levels_sit_on_the_chi2_quantiles(dof):
    lo, hi = stats.chi2.ppf([0.025, 0.975], dof)
    fail_hi, fail_lo = stats.chi2.isf(FAIL_P_VALUE, dof), stats.chi2.ppf(FAIL_P_VALUE, dof)
    cases = [(lo * 1.0001, "consistent", None), (hi * 0.9999, "consistent", None),
             (lo * 0.999, "conservative", "conservative"), (hi * 1.001, "over-confident", "over-confident"),
             (fail_hi * 0.999, "over-confident", "over-confident"), (fail_hi * 1.001, "FAILED", "over-confident"),
             (fail_lo * 1.001, "conservative", "conservative"), (fail_lo * 0.999, "FAILED", "conservative")]
    for value, level, direction in cases:
        v = chi2_verdict(value, dof, statistic="NIS")
        assert (v.level, v.direction) == (level, direction), (value, v.message)
        assert v.lower == pytest.approx(lo) and v.upper == pytest.approx(hi)
        tail = stats.chi2.cdf(value, dof) if value < stats.chi2.median(dof) else stats.chi2.sf(value, dof)
        assert v.p_value == pytest.approx(tail, rel=1e-9)


def test_readme_examples_are_graded_with_their_direction():
    # the default example: NIS 235 against [246, 340] for d = 291 (README): conservative, not a failure
    v = chi2_verdict(235.0, 291, statistic="NIS")
    assert v.level == "conservative" and "wider than the data's" in v.message and "245.6" in v.message
    # scenario epoch 2 h off the data: NIS 81832 (issue 15) -> FAILED, over-confident
    v = chi2_verdict(81832.0, 291, statistic="NIS")
    assert v.failed and v.direction == "over-confident" and "81832" in v.message


def test_posterior_verdict_fails_on_nonconvergence_and_impossible_thrust():
    prior = {"parameters": ["x0", "drag", "a1"], "mean": [0.0, 3.5, 20.0], "sigma": [3.3, 2.02, 11.547]}
    ok = posterior_verdict("linearized", fit_chi2=(283.0, 283), prior=prior, mean=[1e3, 2.2, 25.0])
    assert ok["level"] == "consistent" and ok["failures"] == []   # positions are not checked against the prior
    # minutes for seconds once gave a1 = -7.5e6 um/s^2 (issue 15): 650000 prior sigmas
    bad = posterior_verdict("ensemble", prior=prior, mean=[0.0, 2.2, -7.5e6])
    k = (7.5e6 + 20.0) / 11.547
    assert bad["level"] == "FAILED" and f"{k:.3g} prior sigmas" in bad["failures"][0]
    assert posterior_verdict("linearized", fit_chi2=(283.0, 283), converged=False)["level"] == "FAILED"
    edge = 20.0 + PRIOR_SIGMAS_FAIL * 11.547 * 0.99
    assert posterior_verdict("ensemble", prior=prior, mean=[0.0, 2.2, edge])["level"] == "unchecked"
    batch = posterior_verdict("batch", fit_chi2=(4128.5, 283))
    assert batch["level"] == "FAILED" and "linearized" in batch["likely_causes"][0]
    assert "not the thrust's error bar" in posterior_verdict("batch", fit_chi2=(283.0, 283))["message"]


# --------------------------------------------------------------------------------------
# the ensemble-size floor
# --------------------------------------------------------------------------------------


def test_ensemble_floor_refuses_small_ensembles_unless_forced():
    # seed000-example: 97 fixes (d = 291), 8 parameters: max(294, 80)
    assert ensemble_floor(291, 8) == 294 and ensemble_floor(57, 8) == 80
    for n in (5, 20, 50):
        with pytest.raises(ValueError, match=r"--ensemble: .* floor of 294 .*--force"):
            check_ensemble_size(n, 291, 8, option="--ensemble")
        assert "forced" in check_ensemble_size(n, 291, 8, force=True)
    assert check_ensemble_size(294, 291, 8) is None


def test_ensemble_below_floor_is_refused_by_the_api(simulated_arc):
    from inference import infer

    sc, truth = simulated_arc   # 19 fixes: d = 57, p = 8, floor 80
    with pytest.raises(ValueError, match="floor of 80"):
        infer(sc, truth.measurements(), ensemble_size=50, progress=False)


# --------------------------------------------------------------------------------------
# the data gate on brahe data of the short arc
# --------------------------------------------------------------------------------------


def _raw_with(sc, table, key, value):
    raw = copy.deepcopy(sc.raw)
    raw[table][key] = value
    return scenario_from_dict(raw)


def test_gate_passes_the_data_of_the_scenario(simulated_arc):
    sc, truth = simulated_arc
    out = check_orbit_consistency(sc, truth.times_s, truth.measured_positions_m)
    assert abs(out["rate_ratio"] - 1) < 1e-3 and out["plane_angle_deg"] < 0.05
    assert abs(out["phase_offset_s"]) < 1.0 and out["max_miss_over_tolerance"] < 0.5


@pytest.mark.parametrize("mistake, cause", [
    ("minutes", "the times look like minutes, not seconds"),
    ("hours", "the times look like hours, not seconds"),
    ("km", "the positions look like kilometres, not metres"),
    ("offset", "an epoch offset"),
    ("raan", "the data of another spacecraft"),
    ("altitude", "another orbit"),
])
def test_gate_names_the_likely_cause(simulated_arc, mistake, cause):
    sc, truth = simulated_arc
    t, r = truth.times_s, truth.measured_positions_m
    if mistake == "minutes":
        t = t / 60.0
    elif mistake == "hours":
        t = t / 3600.0
    elif mistake == "km":
        r = r / 1e3
    elif mistake == "offset":   # the data's clock starts 2400 s before the epoch
        t, r = t[:-5] + 2400.0, r[:-5]
    elif mistake == "raan":
        sc = _raw_with(sc, "orbit", "raan_deg", sc.orbit.raan_deg + 20.0)
    else:
        sc = _raw_with(sc, "orbit", "semi_major_axis_km", sc.orbit.semi_major_axis_m / 1e3 + 30.0)
    with pytest.raises(InconsistentMeasurements, match=re.escape(cause)) as err:
        check_orbit_consistency(sc, t, r, "data.csv")
    assert str(err.value).startswith("data.csv: the data do not belong to scenario 'short-arc'")
    if mistake == "offset":
        s = re.search(r"origin about ([0-9.]+) s before orbit.epoch", str(err.value))
        assert s and abs(float(s.group(1)) - 2400.0) < 10.0


def test_gate_cannot_see_an_epoch_that_moves_only_the_earth(simulated_arc):
    # elements right, epoch 2 h off: the orbit is the same in GCRF, so the gate passes and
    # the fit's verdict must catch it (tests/cli/test_gate.py)
    sc, truth = simulated_arc
    late = _raw_with(sc, "orbit", "epoch", "2022-01-01T02:00:00Z")
    assert check_orbit_consistency(late, truth.times_s, truth.measured_positions_m)["max_miss_over_tolerance"] < 0.5


# --------------------------------------------------------------------------------------
# the headline: F = m a with the mass's sigma
# --------------------------------------------------------------------------------------


def test_thrust_headline_matches_m_times_a(make_scenario):
    from inference.workflows.headline import thrust_headline

    sc = make_scenario("seed000-example", **{"spacecraft.mass_kg": 12.5, "spacecraft.mass_sigma_kg": 0.4})
    a, sa = 25.011, 0.299
    f, sf = 12.5 * a * 1e-3, 1e-3 * math.sqrt((12.5 * sa) ** 2 + (a * 0.4) ** 2)
    assert Spacecraft(mass_kg=12.5, mass_sigma_kg=0.4).thrust_mN(a, sa) == pytest.approx((f, sf), rel=1e-12)
    lines = thrust_headline(sc, {"drag": (2.2, 0.21), "a1": (a, sa)}, {"level": "consistent", "message": "ok"},
                            "[inference] prior")
    line = next(x for x in lines if "thrust a1" in x)
    got = re.search(r"= ([0-9.]+) \+/- ([0-9.]+) mN \(m = 12.5 \+/- 0.4 kg\)", line)
    assert got, line
    half = 0.51 * 10.0 ** -len(got.group(2).split(".")[1])   # half the last printed digit
    assert float(got.group(1)) == pytest.approx(f, abs=half) and float(got.group(2)) == pytest.approx(sf, abs=half)
    assert "25.011 +/- 0.299 um/s^2" in line and lines[-1] == "  prior: [inference] prior"
    failed = thrust_headline(sc, {"a1": (a, sa)}, {"level": "FAILED", "message": "NIS far above", "likely_causes": []})
    assert failed[0].startswith("  FAILED: NIS far above") and "+/-" not in "\n".join(failed)
    assert "do not quote" in failed[1]


# --------------------------------------------------------------------------------------
# plain numbers and the physical ranges of the scenario
# --------------------------------------------------------------------------------------


def test_messages_print_plain_numbers(make_scenario):
    assert plain(np.float64(2400.0)) == "2400" and plain(np.int64(7)) == "7" and plain([np.float64(1.5)]) == "[1.5]"
    with pytest.raises(ValueError) as err:
        EstimationSettings(ensemble_size=np.float64(2400.0)).resolved(make_scenario("seed000-example"))
    assert "got 2400" in str(err.value) and "np." not in str(err.value)
    with pytest.raises(ScenarioError) as err:
        make_scenario("seed000-example", **{"measurements.sigma_m": np.float64(-2400.0)})
    assert "got -2400" in str(err.value) and "np." not in str(err.value)
    # a NumPy integer is an integer
    assert make_scenario("seed000-example", **{"inference.ensemble_size": np.int64(300)}).inference.ensemble_size == 300


@pytest.mark.parametrize("key, value, match", [
    ("orbit.altitude_km", 425000.0, r"425000 km is beyond 50000 km .*425000 m = 425 km"),
    ("orbit.altitude_km", 60.0, "below 100 km"),
    ("spacecraft.mass_kg", 2e6, r"spacecraft.mass_kg: expected a value in \[0, 1e\+06\]"),
    ("spacecraft.cr", 2.5, r"spacecraft.cr: expected a value in \[0, 2\]"),
    ("spacecraft.mass_sigma_kg", 5.0, "below the mass"),
])
def test_physical_ranges_of_orbit_and_spacecraft(make_scenario, key, value, match):
    with pytest.raises(ScenarioError, match=match):
        make_scenario("single-segment", **{key: value})


# --------------------------------------------------------------------------------------
# the predicted residual band: R - J P J^T against a Monte Carlo of a linear Gaussian fit
# --------------------------------------------------------------------------------------


def test_residual_band_is_the_spread_of_gls_residuals():
    from inference.estimation.fit import residual_band_rsw, time_blocks
    from oed.frames import inertial_to_rsw

    rng = np.random.default_rng(3)
    m, p = 6, 4
    d = 3 * m
    J = rng.normal(size=(d, p)) * 10.0
    A = rng.normal(size=(d, d))
    R = A @ A.T / d + 4.0 * np.eye(d)
    P0 = np.diag([4.0, 9.0, 1.0, 16.0])
    S = J @ P0 @ J.T + R
    P = np.linalg.inv(J.T @ np.linalg.solve(R, J) + np.linalg.inv(P0))
    C = R - J @ P @ J.T
    np.testing.assert_allclose(C, R @ np.linalg.solve(S, R), rtol=1e-9, atol=1e-9)
    states = np.hstack([rng.normal(size=(m, 3)) * 7e6, rng.normal(size=(m, 3)) * 7e3])
    band = residual_band_rsw(time_blocks(C, m), states)
    n = 40000
    psi = rng.multivariate_normal(np.zeros(p), P0, size=n)
    y = psi @ J.T + rng.multivariate_normal(np.zeros(d), R, size=n)
    psi_hat = (P @ J.T @ np.linalg.solve(R, y.T)).T                  # GLS with the prior (mean 0)
    e = (y - psi_hat @ J.T).reshape(n, 3, m).transpose(0, 2, 1)       # Eq. 3 order -> (n, m, xyz)
    e_rsw = np.stack([inertial_to_rsw(states[:, :3], states[:, 3:], e[i]) for i in range(0, n, 4)])
    np.testing.assert_allclose(e_rsw.std(axis=0), band, rtol=0.04)   # 10000 draws: ~0.7 % per sigma
