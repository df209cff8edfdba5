"""NRLMSISE-00's density along the orbit in the model (inference.dynamics.density_trend)
against brahe's NRLMSISE-00 along a thrusting truth arc, and the CasADi series against NumPy."""

import casadi as ca
import numpy as np
import pytest

from inference.dynamics.atmosphere import density_ratio, drag_shape
from inference.dynamics.density_trend import TREND_SIZE, trend_sx, trend_values


def test_trend_series_matches_numpy():
    """The CasADi ``g(t)`` (Chebyshev recursion, harmonics by angle addition) against NumPy's
    Chebyshev Vandermonde times explicit cos / sin."""
    rng = np.random.default_rng(0)
    trend = np.concatenate([[2.0 / 57600.0, 1.13e-3, 0.7], rng.normal(scale=1e-2, size=TREND_SIZE - 3)])
    t = ca.SX.sym("t")
    f = ca.Function("g", [t], [trend_sx(t, ca.DM(trend))])
    ts = np.linspace(0.0, 57600.0, 37)
    np.testing.assert_allclose(np.asarray(f.map(ts.size)(ts[None, :])).ravel(), trend_values(ts, trend), rtol=1e-11,
                               atol=1e-13)
    with pytest.raises(ValueError, match="trend: expected"):
        trend_values(ts, trend[:-1])


@pytest.mark.parametrize("orbit", [
    {"orbit.semi_major_axis_km": 6728.137, "orbit.inclination_deg": 97.4, "orbit.raan_deg": 120.0,
     "orbit.epoch": "2023-06-21T00:00:00Z", "maneuver.duration_h": 12.0},
    {"orbit.semi_major_axis_km": 6778.137, "orbit.inclination_deg": 51.6, "orbit.raan_deg": 40.0,
     "orbit.epoch": "2021-03-02T06:00:00Z", "maneuver.duration_h": 12.0},
    {"orbit.semi_major_axis_km": 6878.137, "orbit.inclination_deg": 20.0, "orbit.raan_deg": 250.0,
     "orbit.epoch": "2024-11-05T13:00:00Z", "maneuver.duration_h": 20.0, "truth.f107": 220.0,
     "truth.f107a": 200.0},
], ids=["350km-sso-12h", "400km-iss-12h", "500km-20deg-20h-active"])
def test_density_follows_nrlmsise_along_the_thrusting_truth(make_scenario, orbit):
    """brahe's NRLMSISE-00 density at the truth's states (a 4 h firing raises the orbit)
    against the model's density ratio on the same states: the log-density std left is below
    0.005 (measured 0.0014-0.0017), a tenth or less of the altitude term alone (0.28-0.39)."""
    import brahe as bh

    from inference.dynamics.atmosphere import set_space_weather
    from inference.truth.simulate import simulate_truth
    from oed.frames import brahe_epoch

    sc = make_scenario(**orbit, **{"inference.drag_density": "nrlmsise", "maneuver.segments_h": [[0.0, 4.0]]})
    tr = simulate_truth(sc, seed=1, include={"gravity_degree": 8, "srp": False, "sun": False, "moon": False},
                        noise_sigma_m=0.0, dense_step_s=60.0)
    t, X = tr.dense_times_s, tr.dense_states
    set_space_weather(sc.truth.f107, sc.truth.f107a, sc.truth.kp)
    epoch = brahe_epoch(sc.orbit.epoch)
    rho = np.array([bh.density_nrlmsise00(epoch + float(tk), np.asarray(bh.rotation_eci_to_ecef(epoch + float(tk))) @ x[:3])
                    for tk, x in zip(t, X)])
    shape = drag_shape(sc)
    model = np.log(rho / density_ratio(X[:, :3], [0.0, 0.0, 1.0], shape, t))
    altitude_only = np.log(rho / density_ratio(X[:, :3], [0.0, 0.0, 1.0], shape[:2]))
    assert model.std() < 0.005
    assert model.std() < 0.1 * altitude_only.std()
    print(f"log-density std: model {model.std():.4f}, altitude term alone {altitude_only.std():.4f}")
    # the arc's mean drag stays a_d's: g averages to zero over the arc
    assert abs(np.mean(trend_values(t, shape[2:]))) < 2e-3


def test_fit_interval_follows_the_series(make_scenario):
    """A model-error series longer than the maneuver gets a fit over its own span: the fit over
    [0, 24 h] and the maneuver's [0, 16 h] agree where both hold (within 0.01 in log)."""
    sc = make_scenario(**{"inference.drag_density": "nrlmsise"})
    t = np.linspace(0.0, sc.maneuver.duration_s, 400)
    g16 = trend_values(t, drag_shape(sc)[2:])
    g24 = trend_values(t, drag_shape(sc, 24 * 3600.0)[2:])
    d = g24 - g16
    assert np.std(d) < 0.01
    with pytest.raises(ValueError, match="arc length"):
        drag_shape(sc, 0.0)


def test_harmonics_follow_the_spacecraft_along_the_track(make_scenario):
    """A spacecraft 6 deg ahead of the reference orbit along the track (where a multi-day
    thrusting arc drifts): brahe's NRLMSISE-00 at its positions against the model's density
    ratio on its states.  With the argument of latitude from the state the log-density std
    left stays below 0.005, as on the reference; with the reference's phase of time it is
    several times larger."""
    import brahe as bh

    from inference.dynamics.atmosphere import set_space_weather
    from inference.dynamics.density_trend import latitude_phase, reference_states
    from oed.frames import brahe_epoch

    sc = make_scenario(**{"orbit.semi_major_axis_km": 6778.137, "orbit.inclination_deg": 51.6, "orbit.raan_deg": 40.0,
                          "orbit.epoch": "2021-03-02T06:00:00Z", "maneuver.duration_h": 12.0,
                          "inference.drag_density": "nrlmsise"})
    t = np.linspace(0.0, sc.maneuver.duration_s, 500)
    X = reference_states(sc, t)
    h = np.cross(X[:, :3], X[:, 3:])
    h /= np.linalg.norm(h, axis=1)[:, None]
    a = np.radians(6.0)  # Rodrigues' rotation about each state's orbit normal
    rot = lambda x: x * np.cos(a) + np.cross(h, x) * np.sin(a) + h * np.sum(h * x, axis=1)[:, None] * (1 - np.cos(a))
    r, v = rot(X[:, :3]), rot(X[:, 3:])
    np.testing.assert_allclose(latitude_phase(r, v) - latitude_phase(X[:, :3], X[:, 3:]), a, atol=1e-9)
    set_space_weather(sc.truth.f107, sc.truth.f107a, sc.truth.kp)
    epoch = brahe_epoch(sc.orbit.epoch)
    rho = np.array([bh.density_nrlmsise00(epoch + float(tk), np.asarray(bh.rotation_eci_to_ecef(epoch + float(tk))) @ ri)
                    for tk, ri in zip(t, r)])
    shape = drag_shape(sc)
    own = np.log(rho / density_ratio(r, [0.0, 0.0, 1.0], shape, t, v))
    of_time = np.log(rho / density_ratio(r, [0.0, 0.0, 1.0], shape, t))
    print(f"log-density std 6 deg ahead: own phase {own.std():.4f}, reference phase of time {of_time.std():.4f}")
    assert own.std() < 0.005
    assert of_time.std() > 3.0 * own.std()
    with pytest.raises(ValueError, match="v_m_s"):
        density_ratio(r, [0.0, 0.0, 1.0], shape, t, v[:-1])


def test_phase_of_the_state_matches_numpy():
    """The CasADi argument of latitude of a state and the harmonics it drives against NumPy."""
    from inference.dynamics.density_trend import latitude_phase, latitude_phase_sx

    rng = np.random.default_rng(1)
    trend = np.concatenate([[2.0 / 57600.0, 1.13e-3, 0.7], rng.normal(scale=1e-2, size=TREND_SIZE - 3)])
    r, v, t = ca.SX.sym("r", 3), ca.SX.sym("v", 3), ca.SX.sym("t")
    f = ca.Function("g", [r, v, t], [trend_sx(t, ca.DM(trend), latitude_phase_sx(r, v))])
    inc = np.radians([51.6, 97.4, 0.0])
    R = np.stack([[7e6 * np.cos(u), 7e6 * np.sin(u) * np.cos(i), 7e6 * np.sin(u) * np.sin(i)] for u, i in zip([0.3, 2.0, 4.0], inc)])
    V = np.stack([[-7.5e3 * np.sin(u), 7.5e3 * np.cos(u) * np.cos(i), 7.5e3 * np.cos(u) * np.sin(i)] for u, i in zip([0.3, 2.0, 4.0], inc)])
    ts = np.array([100.0, 20000.0, 50000.0])
    got = np.asarray(f.map(3)(R.T, V.T, ts[None, :])).ravel()
    want = [trend_values(ts[k:k + 1], trend, latitude_phase(R[k:k + 1], V[k:k + 1]))[0] for k in range(3)]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-13)
    # the angle from the node (x for the equatorial plane), as the states were built
    np.testing.assert_allclose(np.mod(np.concatenate([latitude_phase(R[k:k + 1], V[k:k + 1]) for k in range(3)]), 2 * np.pi),
                               [0.3, 2.0, 4.0], atol=1e-12)
