"""The drag density shape (inference.dynamics.atmosphere) against NumPy and brahe."""

import math

import casadi as ca
import numpy as np
import pytest

from inference.dynamics.atmosphere import (
    FLATTENING,
    density_ratio,
    drag_shape,
    reference_altitude_m,
    scale_height_m,
)
from inference.dynamics.density_trend import zero_trend
from inference.dynamics.forces import ForceContext, accel_drag, frame_factors
from oed.constants import OMEGA_EARTH_RAD_S, R_EARTH_M, UM_S2
from oed.frames import EarthRotation


def _numpy_ratio(r, pole, h_ref, H):
    rn = np.linalg.norm(r, axis=1)
    s = r @ pole / rn
    h = rn - R_EARTH_M * (1.0 - FLATTENING * s**2)
    return np.exp(-(h - h_ref) / H)


def test_density_ratio_matches_numpy_and_the_ellipsoid():
    rng = np.random.default_rng(3)
    d = rng.normal(size=(20, 3))
    r = (R_EARTH_M + rng.uniform(250e3, 650e3, 20))[:, None] * d / np.linalg.norm(d, axis=1)[:, None]
    pole = np.array([0.01, -0.02, 1.0]) / np.linalg.norm([0.01, -0.02, 1.0])
    shape = [400e3, 1.0 / 55e3]
    np.testing.assert_allclose(density_ratio(r, pole, shape), _numpy_ratio(r, pole, 400e3, 55e3), rtol=1e-12)
    # constant density: 1 everywhere
    np.testing.assert_array_equal(density_ratio(r, pole, [400e3, 0.0]), np.ones(20))
    # the same radius over the pole is R_E f (21.4 km) higher above the ellipsoid: thinner air
    rp = np.array([[0.0, 0.0, R_EARTH_M + 400e3], [R_EARTH_M + 400e3, 0.0, 0.0]])
    q = density_ratio(rp, [0.0, 0.0, 1.0], shape)
    assert q[1] == pytest.approx(1.0, rel=1e-12)
    assert q[0] == pytest.approx(math.exp(-(R_EARTH_M * FLATTENING) / 55e3), rel=1e-12)


def test_reference_altitude_is_the_orbit_mean(make_scenario):
    sc = make_scenario(**{"orbit.inclination_deg": 97.4})
    # mean of the ellipsoid altitude over a circular orbit: <sin^2 phi> = sin^2 i / 2
    u = np.linspace(0, 2 * np.pi, 4001)[:-1]
    sphi = math.sin(math.radians(97.4)) * np.sin(u)
    h = sc.orbit.semi_major_axis_m - R_EARTH_M * (1 - FLATTENING * sphi**2)
    assert reference_altitude_m(sc.orbit) == pytest.approx(h.mean(), abs=1e-6)


def test_scale_height_is_physical_and_follows_the_sun(make_scenario):
    """NRLMSISE-00 scale height at 350 km: near the 1976 exponential table's 53.3 km at
    moderate activity (F10.7 150), larger when the Sun is active."""
    H = {f: scale_height_m(make_scenario(**{"orbit.semi_major_axis_km": 6378.137 + 350.0,
                                            "truth.f107": f, "truth.f107a": f})) for f in (70.0, 150.0, 250.0)}
    assert H[150.0] == pytest.approx(53.3e3, rel=0.15)
    assert H[70.0] < H[150.0] < H[250.0]
    sc = make_scenario(**{"inference.drag_density": "exponential", "inference.drag_scale_height_km": 48.0})
    assert drag_shape(sc)[1] == pytest.approx(1 / 48e3)
    const = drag_shape(make_scenario(**{"inference.drag_density": "constant"}))
    assert np.all(const[:2] == 0.0) and np.all(const[3:] == 0.0)  # no altitude term, no drift


def test_model_drag_term_matches_numpy(make_scenario):
    sc = make_scenario()
    frame = EarthRotation.from_epoch(sc.orbit.epoch).frame_vector
    r = np.array([6790e3, 120e3, -40e3])
    v = np.array([-100.0, 4800.0, 5900.0])
    shape = np.concatenate([[410e3, 1.0 / 60e3], zero_trend()])
    ctx = ForceContext(r=ca.DM(r), v=ca.DM(v), frame=frame_factors(ca.DM(frame)), drag_shape=ca.DM(shape))
    a = np.asarray(accel_drag(ctx, [2.5])).ravel()
    omega = np.asarray(ctx.omega_eci).ravel()
    v_rel = v - np.cross(omega, r)
    ratio = _numpy_ratio(r[None, :], omega / OMEGA_EARTH_RAD_S, 410e3, 60e3)[0]
    np.testing.assert_allclose(a, -2.5 * UM_S2 * ratio * v_rel / np.linalg.norm(v_rel), rtol=1e-12)
    assert ratio != pytest.approx(1.0, abs=0.02)  # the shape matters at this altitude


def test_bad_drag_density_settings_are_refused(make_scenario):
    from oed.scenario import ScenarioError

    with pytest.raises(ScenarioError, match=r"inference.drag_density: expected 'constant' .*, 'exponential' or 'nrlmsise', got "
                                            r"'linear'"):
        make_scenario(**{"inference.drag_density": "linear"})
    with pytest.raises(ScenarioError, match=r"inference.drag_scale_height_km"):
        make_scenario(**{"inference.drag_scale_height_km": -5.0})
