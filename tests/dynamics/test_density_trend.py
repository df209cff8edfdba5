"""NRLMSISE-00's slow density drift in the model (inference.dynamics.density_trend) against
brahe's truth drag along a thrusting arc, and the Chebyshev series against NumPy."""

import casadi as ca
import numpy as np
import pytest

from inference.dynamics.atmosphere import density_ratio, drag_shape
from inference.dynamics.density_trend import TREND_SIZE, trend_sx, trend_values


def test_trend_series_matches_numpy_chebyshev():
    rng = np.random.default_rng(0)
    trend = np.concatenate([[2.0 / 57600.0], rng.normal(scale=1e-3, size=TREND_SIZE - 1)])
    t = ca.SX.sym("t")
    f = ca.Function("g", [t], [trend_sx(t, ca.DM(trend))])
    ts = np.linspace(0.0, 57600.0, 37)
    np.testing.assert_allclose(np.asarray(f.map(ts.size)(ts[None, :])).ravel(), trend_values(ts, trend), rtol=1e-12,
                               atol=1e-15)


def _per_rev(t, y, period):
    """Mean over each whole revolution [k P, (k+1) P): the trapezoid integral between the
    exact bounds (a block of samples would carry a sample more or less: ~2e-3 here)."""
    c = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    edges = np.interp(np.arange(int(t[-1] // period) + 1) * period, t, c)
    return np.diff(edges) / period


@pytest.mark.parametrize("orbit", [
    {"orbit.semi_major_axis_km": 6728.137, "orbit.inclination_deg": 97.4, "orbit.raan_deg": 120.0,
     "orbit.epoch": "2023-06-21T00:00:00Z"},
    {"orbit.semi_major_axis_km": 6778.137, "orbit.inclination_deg": 51.6, "orbit.raan_deg": 40.0,
     "orbit.epoch": "2021-03-02T06:00:00Z"},
], ids=["350km-sso", "400km-iss"])
def test_drift_follows_the_truth_drag_per_revolution(make_scenario, orbit):
    """Per-revolution mean of brahe's NRLMSISE-00 drag along a 12 h arc (4 h firing) against
    the model's density ratio on the same states: the drift brings the model to within
    0.25 % of the truth's change over the arc, where the altitude term alone misses it."""
    from inference.truth.simulate import simulate_truth

    sc = make_scenario(**orbit, **{"inference.drag_density": "nrlmsise", "maneuver.duration_h": 12.0,
                                          "maneuver.segments_h": [[0.0, 4.0]]})
    tr = simulate_truth(sc, seed=1, include={"gravity_degree": 8, "srp": False, "sun": False, "moon": False},
                        noise_sigma_m=0.0, dense_step_s=30.0)
    t, X = tr.dense_times_s, tr.dense_states
    shape = drag_shape(sc)
    period = 2 * np.pi / sc.orbit.mean_motion_rad_s
    truth = _per_rev(t, tr.drag_along_track_um_s2, period)
    with_drift = _per_rev(t, density_ratio(X[:, :3], [0.0, 0.0, 1.0], shape, t), period)
    altitude_only = _per_rev(t, density_ratio(X[:, :3], [0.0, 0.0, 1.0], shape[:2]), period)
    err = np.abs(with_drift / with_drift[0] - truth / truth[0])
    err0 = np.abs(altitude_only / altitude_only[0] - truth / truth[0])
    assert err.max() < 2.5e-3
    assert err.max() < 0.5 * err0.max()
