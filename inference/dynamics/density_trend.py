"""The slow drift of NRLMSISE-00's density along the orbit, beyond what the altitude explains.

The exponential density of :mod:`inference.dynamics.atmosphere` follows the altitude.  Over
a 16 h arc the density at a fixed altitude also drifts with universal time and with the
ground track (the diurnal bulge and the geomagnetic pole turn under the orbit): measured at
350 km sun-synchronous, 0.5-1.5 % of the drag over the arc, with a sign set by the local
time of the node.  A drag estimated as one number reads a drift of that size as thrust
(a mean normalised thrust error of +0.31 at 350 km SSO with the exponential density alone,
:mod:`studies.error_budget`).  ``inference.drag_density = "nrlmsise"`` therefore multiplies
the exponential density by the drift NRLMSISE-00 predicts along the initial orbit:

    rho / rho_ref = exp(-(h(r) - h_ref) / H + g(t)),   g(t) = sum_k c_k T_k(2 t / T - 1)

with T_k the Chebyshev polynomials over the arc [0, T] and ``g`` the logarithm of the
one-revolution running mean of NRLMSISE-00's density along the initial orbit (a circle of
the initial radius and plane, the Earth turning under it, the ``[truth]`` space weather),
less the running mean of the exponential density there, centred to zero mean over the arc
(so ``a_d`` stays the arc's mean drag).  The running mean removes the once- and
twice-per-revolution variation, which the modelling-error kernel carries; only the drift
slower than a revolution enters the model.  The same ``a_d`` then scales the density the
whole arc, as an estimated ``C_D`` scales a density model in orbit determination.

The coefficients travel to the compiled step after ``[h_ref, 1/H]`` in the drag shape
(:data:`TREND_SIZE` numbers: ``2 / T`` then ``c_0 .. c_{TREND_DEGREE}``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from inference.noise.calibration import running_mean
from oed.constants import R_EARTH_M

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = ["TREND_DEGREE", "TREND_SIZE", "trend_sx", "trend_values", "density_trend", "reference_density", "zero_trend"]

TREND_DEGREE = 8
"""Chebyshev degree of the drift ``g(t)`` (9 coefficients over the arc)."""
TREND_SIZE = 2 + TREND_DEGREE
"""``[2 / T, c_0 .. c_TREND_DEGREE]``."""
_PER_REV = 72  # density samples per revolution


def trend_sx(t, trend):
    """``g(t) = sum_k c_k T_k(x)``, ``x = t (2 / T) - 1``, for ``trend = [2 / T, c_0..c_n]`` (CasADi)."""
    x = t * trend[0] - 1.0
    t_prev, t_k = 1.0, x
    g = trend[1] + trend[2] * x
    for k in range(2, TREND_SIZE - 1):
        t_prev, t_k = t_k, 2.0 * x * t_k - t_prev
        g = g + trend[1 + k] * t_k
    return g


def trend_values(t_s, trend) -> np.ndarray:
    """:func:`trend_sx` at the times ``t_s`` (s) with NumPy's Chebyshev series."""
    trend = np.asarray(trend, dtype=float)
    x = np.asarray(t_s, dtype=float) * trend[0] - 1.0
    return np.polynomial.chebyshev.chebval(x, trend[1:])


def reference_density(scenario: "Scenario", t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """NRLMSISE-00 density (kg/m^3) and ellipsoid altitude (m) along the initial orbit at
    times ``t_s`` (s since the epoch, may start before it) with the ``[truth]`` space weather.

    The orbit is brahe's numerical propagation of the initial state under the point mass and
    J2 (JGM-3), without drag or thrust: the nodal regression and the mean radius of the real
    orbit, whose ground track sets the density; the thrust's altitude change is the
    exponential term's.  Measured over 12 h arcs with a 4 h firing (brahe truth, degree 8):
    the model's per-revolution density change follows the truth drag's within 1.7e-3 at
    350 km SSO and 0.7e-3 at 400 km / 51.6 deg, against 1.4e-2 and 3.1e-3 with the
    altitude term alone (``tests/dynamics/test_density_trend.py``).
    """
    import brahe as bh

    from inference.dynamics.atmosphere import FLATTENING, set_space_weather
    from oed.frames import brahe_epoch, initial_state_eci

    orb, sw = scenario.orbit, scenario.truth
    set_space_weather(sw.f107, sw.f107a, sw.kp)
    epoch = brahe_epoch(orb.epoch)
    t_s = np.asarray(t_s, dtype=float)
    fc = bh.ForceModelConfig(gravity=bh.GravityConfiguration(degree=2, order=0, model_type=bh.GravityModelType.JGM3))
    pconf = bh.NumericalPropagationConfig.with_method(bh.IntegrationMethod.RKF78).with_abs_tol(1e-9).with_rel_tol(1e-12)
    x0 = initial_state_eci(orb)
    params = np.array([float(scenario.spacecraft.mass_kg), 0.0, 0.0, 0.0, 0.0])
    r = np.empty((t_s.size, 3))
    # integrator output at every sample (brahe's between-step interpolant is not accurate
    # enough here): forward from the epoch, and backward for the samples before it
    for idx in (np.flatnonzero(t_s >= 0.0), np.flatnonzero(t_s < 0.0)[::-1]):
        prop = bh.NumericalOrbitPropagator(epoch, x0, pconf, fc, params)
        for i in idx:
            if t_s[i] != 0.0:
                prop.propagate_to(epoch + float(t_s[i]))
            r[i] = np.asarray(prop.current_state(), dtype=float)[:3]
    rho = np.array([bh.density_nrlmsise00(epoch + float(tk), np.asarray(bh.rotation_eci_to_ecef(epoch + float(tk))) @ ri)
                    for tk, ri in zip(t_s, r)])
    rn = np.linalg.norm(r, axis=1)
    h = rn - R_EARTH_M * (1.0 - FLATTENING * (r[:, 2] / rn) ** 2)
    return rho, h


_TRENDS: dict[tuple, tuple] = {}
_TRENDS_MAX = 64  # cached drifts (the oldest is dropped)


def _trend(scenario, h_ref_m: float, inv_h: float, arc_s: float) -> tuple:
    orb = scenario.orbit
    period = 2.0 * math.pi / orb.mean_motion_rad_s
    dt = period / _PER_REV
    half = _PER_REV // 2
    n_arc = max(int(math.ceil(arc_s / dt)), 4 * TREND_DEGREE)
    t = (np.arange(-half, n_arc + half + 1)) * dt  # one revolution of margin, centred windows
    rho, h = reference_density(scenario, t)
    if not np.all(np.isfinite(rho)) or np.any(rho <= 0.0):
        raise ValueError(f"scenario '{scenario.name}': NRLMSISE-00 gives no positive density along the orbit; "
                         "set inference.drag_density = 'exponential'")
    slow = np.log(running_mean(rho, _PER_REV)) - np.log(running_mean(np.exp(-(h - h_ref_m) * inv_h), _PER_REV))
    tc = t[: t.size - _PER_REV + 1] + half * dt  # centre of each window
    keep = (tc >= 0.0) & (tc <= n_arc * dt)
    tc, slow = tc[keep], slow[keep] - slow[keep].mean()
    T = max(arc_s, tc[-1])
    coef = np.polynomial.chebyshev.chebfit(tc * (2.0 / T) - 1.0, slow, TREND_DEGREE)
    return (2.0 / T, *coef)


def density_trend(scenario: "Scenario", h_ref_m: float, inv_h_per_m: float) -> np.ndarray:
    """``[2 / T, c_0..c_n]`` of NRLMSISE-00's slow density drift over the arc (module doc).

    Args:
        scenario: orbit, epoch, arc length (``maneuver.duration_s``) and ``[truth]`` space weather.
        h_ref_m: the exponential density's reference altitude, m.
        inv_h_per_m: its inverse scale height, 1/m.
    """
    orb, sw = scenario.orbit, scenario.truth
    arc = float(scenario.maneuver.duration_s)
    if not arc > 0.0:
        raise ValueError(f"scenario '{scenario.name}': maneuver.duration_s: expected > 0 for the density drift")
    key = (tuple(orb.keplerian()), str(orb.epoch), sw.f107, sw.f107a, sw.kp, arc, float(h_ref_m), float(inv_h_per_m))
    if key not in _TRENDS:  # keyed by what the drift depends on
        if len(_TRENDS) >= _TRENDS_MAX:
            _TRENDS.pop(next(iter(_TRENDS)))
        _TRENDS[key] = _trend(scenario, float(h_ref_m), float(inv_h_per_m), arc)
    return np.array(_TRENDS[key])


def zero_trend() -> np.ndarray:
    """No drift: ``g = 0`` (``2 / T = 1``)."""
    out = np.zeros(TREND_SIZE)
    out[0] = 1.0
    return out
