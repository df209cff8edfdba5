"""The compact ``[maneuver.campaign]`` form: expanded into the segments every layer uses,
equal to the same firings listed by hand, timed by the argument of latitude of an independent
J2 propagation, and every inconsistent pattern refused naming its key."""

from __future__ import annotations

import numpy as np
import pytest

from oed.scenario import ScenarioError, load_scenario

FOUR_DAY = {"first_start_h": 1.0, "period_h": 12.0, "length_h": 3.0, "count": 8}


def _campaign(make_scenario, campaign, **overrides):
    base = {"maneuver.duration_h": 96.0, "maneuver.segments_h": None, "maneuver.true_acceleration_um_s2": 22.0,
            "maneuver.campaign": campaign, "measurements.interval_min": 10.0}
    return make_scenario("seed000-example", **{**base, **overrides})


def test_a_campaign_is_its_firings_listed_by_hand(make_scenario):
    sc = _campaign(make_scenario, FOUR_DAY)
    listed = make_scenario("seed000-example", **{"maneuver.duration_h": 96.0, "measurements.interval_min": 10.0,
                                                 "maneuver.segments_h": [[1.0 + 12 * k, 4.0 + 12 * k] for k in range(8)],
                                                 "maneuver.true_acceleration_um_s2": [22.0] * 8})
    assert sc.maneuver == listed.maneuver
    assert sc.design_parameters.names == listed.design_parameters.names  # a1..a8 for design, inference, diagnosis
    # a duty cycle instead of the length, and the count left out: every firing that fits
    dc = _campaign(make_scenario, {"first_start_h": 1.0, "period_h": 12.0, "duty_cycle": 0.25})
    assert dc.maneuver.segments_h == sc.maneuver.segments_h


def test_the_built_in_campaigns():
    four = load_scenario("campaign-4day")
    assert four.maneuver.n_segments == 8 and four.measurement_count == 2881
    assert four.maneuver.segments_h[-1] == (85.0, 88.0)
    assert four.inference.kernel == "empirical"  # no kernel keys: the orbit's own modelling error
    week = load_scenario("campaign-7day")
    assert week.measurement_count == 10081 and week.maneuver.n_segments >= 14
    assert week.maneuver.true_acceleration_um_s2 == (22.0,) * week.maneuver.n_segments


def test_firings_per_orbit_start_at_the_argument_of_latitude(make_scenario):
    """Each firing of ``every_orbits`` starts where brahe's propagation of the scenario's orbit
    (degree-2 field, no drag, no thrust: an independent J2 orbit) has the asked argument of
    latitude: within 1 deg over a week (measured 0.46 deg at the last firing: 7 s of timing),
    where a mean rate from the osculating semi-major axis drifts by ~0.24 deg per revolution
    (25 deg by the last firing)."""
    from inference.truth.simulate import simulate_truth
    from oed.j2_orbit import arg_latitude_deg

    sc = _campaign(make_scenario, {"every_orbits": 7, "arg_latitude_deg": 90.0, "length_h": 2.0},
                   **{"maneuver.duration_h": 168.0, "maneuver.true_acceleration_um_s2": 0.0})
    starts = np.array([a for a, _ in sc.maneuver.segments_h]) * 3600.0
    assert starts.size == 16
    times = np.union1d(starts, np.arange(0.0, 168 * 3600.0, 3 * 3600.0))  # fixes enough for the parameters
    probe = make_scenario(sc, **{"measurements.interval_min": None, "measurements.min_spacing_min": None,
                                 "measurements.times_s": times.tolist(), "truth.gravity_degree": 2,
                                 "truth.drag": False, "truth.srp": False, "truth.third_body": []})
    u = arg_latitude_deg(simulate_truth(probe, seed=1).states[np.isin(times, starts)])
    assert np.max(np.abs(u - 90.0)) < 1.0, u
    assert np.ptp(np.diff(starts)) < 60.0  # seven revolutions apart, to the minute


@pytest.mark.parametrize("campaign, overrides, message", [
    ({**FOUR_DAY, "length_h": 12.0}, {}, r"maneuver\.campaign\.length_h: 12 h firings every 12 h .* overlap"),
    ({"period_h": 12.0, "duty_cycle": 1.0}, {}, r"maneuver\.campaign\.duty_cycle: expected a fraction in \(0, 1\)"),
    ({**FOUR_DAY, "count": 9}, {}, r"maneuver\.campaign\.count: 9 firings .* end at 100 h, past maneuver\.duration_h"),
    ({**FOUR_DAY, "length_h": 0.01}, {}, r"maneuver\.campaign\.length_h: a 36 s firing is shorter than the "
                                         r"integration step inference\.step_s = 60 s"),
    ({"period_h": 1.0, "length_h": 0.5, "count": 90}, {"measurements.interval_min": 120.0},
     r"maneuver\.campaign: 90 firings make 97 parameters .* more than the 49 fixes"),
    ({**FOUR_DAY, "perod_h": 3}, {}, r"unknown key 'maneuver\.campaign\.perod_h'; did you mean 'period_h'\?"),
    ({"length_h": 3.0}, {}, r"maneuver\.campaign: give exactly one of period_h .* or every_orbits"),
    ({**FOUR_DAY, "arg_latitude_deg": 10.0}, {}, r"maneuver\.campaign\.arg_latitude_deg: applies to every_orbits"),
    (FOUR_DAY, {"maneuver.segments_h": [[0.0, 1.0]]}, r"maneuver: give segments_h .* not both"),
    (FOUR_DAY, {"maneuver.true_acceleration_um_s2": [22.0, 23.0]},
     r"maneuver\.true_acceleration_um_s2: expected one value per segment \(8\)"),
])
def test_bad_campaigns_name_the_key(make_scenario, campaign, overrides, message):
    with pytest.raises(ScenarioError, match=message):
        _campaign(make_scenario, campaign, **overrides)


def test_a_listed_firing_shorter_than_the_step_names_its_segment(make_scenario):
    with pytest.raises(ScenarioError, match=r"maneuver\.segments_h\[1\]: a 30 s firing is shorter"):
        make_scenario("seed000-example", **{"maneuver.segments_h": [[0.0, 8.0], [9.0, 9.0 + 30 / 3600]],
                                            "maneuver.true_acceleration_um_s2": [25.0, 25.0]})


def _shadow_fraction(sc) -> float:
    """Closed-form fraction of a circular orbit in the Earth's cylindrical shadow,
    ``arccos(sqrt(h^2 + 2 R h) / (r cos beta)) / pi`` with beta the Sun's angle to the orbit
    plane at the epoch (Wertz, "Space Mission Engineering", Sect. 9.3)."""
    import brahe

    from oed.constants import R_EARTH_M
    from oed.frames import brahe_epoch, initial_state_eci

    x = initial_state_eci(sc.orbit)
    h = np.cross(x[:3], x[3:])
    s = brahe.sun_position(brahe_epoch(sc.orbit.epoch))
    beta = np.arcsin(h @ s / np.linalg.norm(h) / np.linalg.norm(s))
    r = np.linalg.norm(x[:3])
    return float(np.arccos(np.sqrt(r * r - R_EARTH_M**2) / (r * np.cos(beta))) / np.pi)


def test_sunlit_firings_fill_the_passes_between_shadows(make_scenario):
    """``sunlit = true``: on seed 000's orbit every firing spans one sunlit pass, whose length
    is the closed-form cylindrical-shadow figure to 1 % of the period (the conical model's
    penumbra and J2 move it by seconds); every second pass with ``every_orbits = 2``; a fixed
    ``length_h`` starts at the same shadow exits."""
    sc = _campaign(make_scenario, {"every_orbits": 1, "sunlit": True}, **{"maneuver.duration_h": 24.0})
    seg = np.array(sc.maneuver.segments_h)
    period_h = 2 * np.pi / sc.orbit.mean_motion_rad_s / 3600.0
    assert seg.shape[0] == 14 or seg.shape[0] == 15
    np.testing.assert_allclose(np.diff(seg[:, 0]), period_h, atol=0.01 * period_h)
    lit_h = seg[:, 1] - seg[:, 0]
    np.testing.assert_allclose(lit_h, (1.0 - _shadow_fraction(sc)) * period_h, atol=0.01 * period_h)
    every2 = _campaign(make_scenario, {"every_orbits": 2, "sunlit": True, "length_h": 0.5},
                       **{"maneuver.duration_h": 24.0})
    np.testing.assert_allclose([a for a, _ in every2.maneuver.segments_h], seg[::2, 0])
    assert all(abs(b - a - 0.5) < 1e-3 for a, b in every2.maneuver.segments_h)


def test_bad_sunlit_campaigns_name_the_key(make_scenario):
    with pytest.raises(ScenarioError, match=r"campaign\.length_h: 1.2 h firings do not fit .* lasts 0\.94"):
        _campaign(make_scenario, {"every_orbits": 1, "sunlit": True, "length_h": 1.2}, **{"maneuver.duration_h": 24.0})
    with pytest.raises(ScenarioError, match=r"campaign\.sunlit: applies to every_orbits"):
        _campaign(make_scenario, {**FOUR_DAY, "sunlit": True})
    with pytest.raises(ScenarioError, match=r"campaign\.sunlit: expected true or false"):
        _campaign(make_scenario, {"every_orbits": 1, "sunlit": "yes"})
    # a polar orbit facing the Sun at the March equinox (beta ~ 90 deg) sees no eclipse
    import brahe

    from oed.frames import brahe_epoch

    sc = make_scenario("seed000-example", **{"orbit.epoch": "2022-03-20T12:00:00Z"})
    s = brahe.sun_position(brahe_epoch(sc.orbit.epoch))
    raan = (np.degrees(np.arctan2(s[1], s[0])) + 90.0) % 360.0
    with pytest.raises(ScenarioError, match=r"campaign\.sunlit: the orbit has no complete sunlit pass .*no eclipse"):
        _campaign(make_scenario, {"every_orbits": 1, "sunlit": True},
                  **{"maneuver.duration_h": 12.0, "orbit.epoch": "2022-03-20T12:00:00Z", "orbit.inclination_deg": 90.0,
                     "orbit.raan_deg": float(raan)})
