"""Candidate-effect terms against brahe (independent references) and the sensitivities
against finite differences and closed forms."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from inference.dynamics.effects import EFFECT_NAMES, EFFECTS, get_effect
from inference.dynamics.ephemerides import (
    AU_M,
    GM_MOON_M3_S2,
    GM_SUN_M3_S2,
    P_SUN_N_M2,
    moon_position,
    shadow_fraction,
    sun_position,
    third_body_tidal_sx,
)
from inference.dynamics.linearization import Linearization
from inference.noise.kernels import AxisKernel
from oed.measurements import measurement_vector


@pytest.fixture(scope="module")
def bh():
    import brahe

    brahe.initialize_eop()
    return brahe


def _T(bh, e):
    return (e.jd_as_time_system(bh.TT) - 2451545.0) / 36525.0


def _angle(a, b):
    return float(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


def test_registry_names_and_metadata():
    assert EFFECT_NAMES == ("srp", "third_body_sun", "third_body_moon", "gravity_harmonics", "drag_variation",
                            "thrust_misalignment_radial", "thrust_misalignment_crosstrack", "thrust_timing_offset",
                            "thrust_drift", "mass_depletion", "measurement_bias", "empirical_1cpr")
    for e in EFFECTS.values():
        assert len(e.parameters) == len(e.scales) == len(e.bounds)
        assert all(lo < hi for lo, hi in e.bounds)
        assert (e.accel is None) != (e.measure is None)
    assert get_effect("empirical_1cpr").reported_as == "unexplained"
    assert get_effect("measurement_bias").n_parameters == 3 and get_effect("empirical_1cpr").n_parameters == 6
    for e in EFFECTS.values():  # each parameter is an oed.parameters.Parameter of group "effect"
        ps = e.parameter_set()
        assert ps.names == [f"{e.name}.{p}" for p in e.parameters] and ps.scales == list(e.scales)
        assert all(p.group == "effect" and p.bounds == b for p, b in zip(ps, e.bounds))
    srp = get_effect("srp").parameter_set()["srp.cr_area_to_mass_m2_kg"]
    assert (srp.unit, srp.scale, srp.bounds) == ("m^2/kg", 0.02, (0.0, 2.0))
    with pytest.raises(ValueError, match="effect"):
        get_effect("solar_wind")


@pytest.mark.parametrize("days", [0.0, 0.3, 10.0, 200.0])
def test_sun_moon_ephemerides_match_brahe(bh, days):
    e = bh.Epoch(2022, 1, 1, 0, 0, 0.0, 0.0, time_system=bh.UTC) + days * 86400.0
    T = _T(bh, e)
    s, sb = sun_position(T), np.asarray(bh.sun_position(e))
    m, mb = moon_position(T), np.asarray(bh.moon_position(e))
    assert _angle(s, sb) < 1e-6 and abs(np.linalg.norm(s) / np.linalg.norm(sb) - 1) < 1e-8
    assert _angle(m, mb) < 2e-5 and abs(np.linalg.norm(m) / np.linalg.norm(mb) - 1) < 1e-5


def test_third_body_and_srp_match_brahe(bh):
    e = bh.Epoch(2022, 1, 1, 5, 0, 0.0, 0.0, time_system=bh.UTC)
    T = _T(bh, e)
    rs, rm = sun_position(T), moon_position(T)
    for r in (np.array([6.78e6, 0.0, 0.0]), np.array([1e6, -4e6, 5.3e6])):
        f = lambda s, gm: np.asarray(ca.DM(third_body_tidal_sx(ca.DM(r), ca.DM(s), gm))).ravel()  # noqa: E731
        am, amb = f(rm, GM_MOON_M3_S2), np.asarray(bh.accel_third_body_moon(e, r))
        asun, asb = f(rs, GM_SUN_M3_S2), np.asarray(bh.accel_third_body_sun(e, r))
        assert np.linalg.norm(am - amb) < 1e-4 * np.linalg.norm(amb)
        assert np.linalg.norm(asun - asb) < 1e-4 * np.linalg.norm(asb)
    # SRP (cannonball) in full sunlight: position on the Sun side
    r = 6.78e6 * rs / np.linalg.norm(rs)
    ctx_a = get_effect("srp").accel
    from inference.dynamics.forces import ForceContext

    ctx = ForceContext(r=ca.DM(r), v=ca.DM([0, 7.6e3, 0]), T_tt_centuries=ca.DM(T))
    a = np.asarray(ca.DM(ctx_a(ctx, ca.DM([0.25])))).ravel()
    ab = np.asarray(bh.accel_solar_radiation_pressure(r, np.asarray(bh.sun_position(e)), 4.0, 1.0, 1.0, P_SUN_N_M2))
    # brahe omits the (AU/d)^2 factor? compare the direction always and the magnitude to the AU-scaled one
    assert _angle(a, ab) < 1e-5
    d = np.linalg.norm(rs - r)
    assert abs(np.linalg.norm(a) - P_SUN_N_M2 * 0.25 * (AU_M / d) ** 2) < 1e-6 * np.linalg.norm(a)
    assert abs(np.linalg.norm(a) / np.linalg.norm(ab) - 1) < 0.04  # brahe: with/without the 1/d^2 factor


def test_shadow_matches_brahe_conical(bh):
    e = bh.Epoch(2022, 1, 1, 0, 0, 0.0, 0.0, time_system=bh.UTC)
    rs = np.asarray(bh.sun_position(e))
    u = rs / np.linalg.norm(rs)
    w = np.cross(u, [0, 0, 1.0])
    w /= np.linalg.norm(w)
    ang = np.linspace(0, 2 * np.pi, 721)
    r = 6.78e6 * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w)
    ours = np.array([shadow_fraction(ri, rs) for ri in r])
    ref = np.array([bh.eclipse_conical(ri, rs) for ri in r])
    assert np.mean(np.abs(ours - ref) < 0.05) > 0.98  # differ only inside the ~8 s penumbra
    assert ours[np.argmin(np.abs(ang - np.pi))] < 1e-6 and ours[0] > 1 - 1e-9
    assert abs(ours.mean() - ref.mean()) < 0.005


def test_step_average_covariance_closed_form():
    t0 = np.array([0.0, 60.0, 120.0, 200.0])
    h = np.array([60.0, 60.0, 80.0, 40.0])
    C = AxisKernel("eq", 4.0, 25.0).step_average_covariance(t0, h)
    # brute-force double average of the Eq. 10 kernel
    q = (np.arange(400) + 0.5) / 400
    for i in range(4):
        for j in range(4):
            si = t0[i] + h[i] * q
            sj = t0[j] + h[j] * q
            ref = 16.0 * np.mean(np.exp(-0.5 * ((si[:, None] - sj[None, :]) / 25.0) ** 2))
            assert abs(C[i, j] - ref) < 1e-4 * 16.0


@pytest.fixture(scope="module")
def lin(seed000):
    return Linearization(seed000, np.arange(0.0, 5400.0 + 1, 600.0), effects=("srp", "thrust_misalignment_crosstrack",
                                                                       "measurement_bias"), degree=4, compiled=False)


def test_linearization_jacobians_against_finite_differences(lin):
    psi = lin.nominal_psi()
    psi[6] = 3.0
    th = np.array([0.1, 2.0, 1.0, -2.0, 0.5])
    pos, Jp, Jt = lin.evaluate(psi, th)
    assert pos.shape == (10, 3) and Jp.shape == (30, 8) and Jt.shape == (30, 5)
    for j, d in [(0, 1.0), (4, 1e-3), (6, 0.1), (7, 0.1)]:
        e = np.zeros(8)
        e[j] = d
        fd = (measurement_vector(lin.evaluate(psi + e, th)[0]) - measurement_vector(lin.evaluate(psi - e, th)[0])) / (2 * d)
        assert np.abs(fd - Jp[:, j]).max() < 3e-3 * np.abs(fd).max()
    for j, d in [(0, 0.01), (1, 0.5), (3, 1.0)]:
        e = np.zeros(5)
        e[j] = d
        fd = (measurement_vector(lin.evaluate(psi, th + e)[0]) - measurement_vector(lin.evaluate(psi, th - e)[0])) / (2 * d)
        assert np.abs(fd - Jt[:, j]).max() < 3e-3 * np.abs(fd).max() + 1e-9
    # measurement bias: the Eq. 3 row of axis k is shifted one-for-one
    assert np.allclose(Jt[:10, 2], 1) and np.allclose(Jt[10:, 2], 0)


def test_noise_jacobian_against_finite_differences(lin):
    psi = lin.nominal_psi()
    Jn = lin.noise_jacobian(psi)
    K = lin.grid.n_steps
    for col in (0, 3 * (K // 2) + 1, 3 * K - 1):
        n = np.zeros((K, 3))
        n.reshape(-1)[col] = 1.0
        fd = (measurement_vector(lin.evaluate(psi, None, noise=n)[0]) -
              measurement_vector(lin.evaluate(psi, None, noise=-n)[0])) / 2.0
        assert np.abs(fd - Jn[:, col]).max() < 1e-3 * max(np.abs(fd).max(), 1e-6)
    R = lin.noise_covariance(psi)
    assert np.allclose(R, R.T) and np.all(np.linalg.eigvalsh(R) > 0)
    assert np.allclose(np.diag(R)[[0, 10, 20]], lin.scenario.measurements.sigma_m ** 2)  # t = 0: noise only


@pytest.fixture(scope="module")
def leo_410(make_scenario):
    """``leo_410(hours, end_h, **overrides)``: a 410 km, 51.6 deg circular orbit (below seed
    001's 425 km), 25 um/s^2 over [0, end_h] h, measurements every 10 min with sigma 1 m."""

    def build(hours, end_h, **overrides):
        return make_scenario("single-segment", name="t", prior=None,
                             measurements={"interval_min": 10.0, "sigma_m": 1.0},
                             **{"orbit.altitude_km": 410.0, "orbit.inclination_deg": 51.6, "maneuver.duration_h": hours,
                                "maneuver.segments_h": [[0.0, end_h]], **overrides})

    return build


def test_truth_toggles_bias_and_timing(leo_410):
    from inference.truth.simulate import simulate_truth

    s = leo_410(1.0, 0.5, truth={"gravity_degree": 4}, **{"maneuver.estimate_drag": False})
    q = {"drag": False, "srp": False, "sun": False, "moon": False}
    a = simulate_truth(s, include=q, noise_sigma_m=0.0)
    b = simulate_truth(s, include={**q, "measurement_bias_m": (1.0, -2.0, 3.0)}, noise_sigma_m=0.0)
    assert np.allclose(b.measured_positions_m - a.measured_positions_m, [1.0, -2.0, 3.0])
    c = simulate_truth(s, include={**q, "thrust_end_offset_s": 300.0}, noise_sigma_m=0.0)
    # 300 s more thrust: the along-track velocity gained is a dt = 7.5 mm/s (first order)
    dv = np.linalg.norm(c.states[-1, 3:] - a.states[-1, 3:])
    assert 5e-3 < dv < 5e-2  # 7.5 mm/s mixed by 30 min of orbital motion


@pytest.mark.parametrize("shift_s", [600.0, -900.0])
def test_timing_offset_equals_a_moved_switch(shift_s, leo_410):
    """The timing effect at end shift dt reproduces the base model whose segment simply
    ends dt later (an independent path through the integrator: another grid and no
    effect term), to the smoothing of the switch; the start shift has no effect on a
    firing that starts at the epoch."""
    times = np.arange(0.0, 3 * 3600.0 + 1, 600.0)
    lin = Linearization(leo_410(3.0, 1.5), times, effects=("thrust_timing_offset",), degree=4, compiled=False)
    moved = Linearization(leo_410(3.0, 1.5 + shift_s / 3600.0), times, degree=4, compiled=False)
    psi = lin.nominal_psi()
    pos, _, Jt = lin.evaluate(psi, np.array([0.0, shift_s]))
    ref = moved.evaluate(psi)[0]
    base = lin.evaluate(psi, np.zeros(2))[0]
    assert np.abs(base - ref).max() > 50.0          # the shift matters (tens of m)
    assert np.abs(pos - ref).max() < 0.05           # and is reproduced to 5 cm
    assert np.all(Jt[:, 0] == 0.0)                  # a start at the epoch is not observable
    # zero is off
    assert np.array_equal(base, Linearization(leo_410(3.0, 1.5), times, degree=4, compiled=False).evaluate(psi)[0])
