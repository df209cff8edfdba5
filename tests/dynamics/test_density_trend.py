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
