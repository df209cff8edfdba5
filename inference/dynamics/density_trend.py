"""NRLMSISE-00's density along the orbit, beyond what the altitude explains.

The exponential density of :mod:`inference.dynamics.atmosphere` follows the altitude.  At a
fixed altitude NRLMSISE-00's density also varies around the orbit and over the arc: the
day-night bulge and the high-latitude heating pass under the orbit once and twice a
revolution, and they drift as the Earth turns under the plane.  Along the 350 km
sun-synchronous thrusting orbit the log-density varies with std 0.19-0.20, almost all of it
at 1 and 2 cpr; a drag model that keeps only the altitude term (or a one-revolution mean)
leaves that variation as the largest low-frequency band of the modelling error, and its
Sun-locked part aliases onto solar radiation pressure in ``diagnose`` (docs/reference/methods.md, "The
inference model").  ``inference.drag_density = "nrlmsise"`` therefore multiplies the exponential
density by the rest of NRLMSISE-00 along the reference orbit,

    rho / rho_ref = exp(-(h(r) - h_ref) / H + g(t)),
    g(t) = sum_k c_k T_k(x) + sum_{m=1..M} [A_m(x) cos(m phi) + B_m(x) sin(m phi)],
    A_m(x) = sum_j a_mj T_j(x),  B_m(x) = sum_j b_mj T_j(x),  x = 2 t / T - 1,

with T_k the Chebyshev polynomials over the arc [0, T] (degree :data:`TREND_DEGREE` for the
slow part, :data:`HARMONIC_DEGREE` for the harmonics' amplitudes), ``M =``
:data:`HARMONICS` harmonics of the spacecraft's own argument of latitude ``phi``, from its
state (:func:`latitude_phase_sx`: the angle from the ascending node of the plane of
``r x v``), and ``g`` the least-squares fit of
``ln rho_NRLMSISE + (h - h_ref) / H`` sampled 72 times a revolution along the reference
orbit (:func:`reference_states`: the initial state under the point mass and J2, the Earth
turning under it, the ``[truth]`` space weather), centred to zero mean over the arc (so
``a_d`` stays the arc's mean drag).  The thrust's altitude change is the exponential term's.

The harmonics follow where the spacecraft is, not where the reference orbit would be at ``t``:
over days the two drift apart along the track (the reference has neither drag nor thrust: on
the four-day campaign's brahe truths the argument of latitude of the thrusting orbit falls
4.3 deg behind the reference's linear phase by 96 h, a coasting one runs 2.9 deg ahead).  With
the phase of time, ``phi_0 + w t`` (the reference's mean rate ``w`` and epoch value
``phi_0``, still in the layout and used where no velocity is given, :func:`trend_values`),
the drag left as modelling error had a once-per-revolution along-track part whose sign
followed that drift: the calibration arcs (coasting) and the thrusting truths realised it with
opposite signs against solar radiation pressure, and the calibration over-stated the
along-track once-per-revolution error of thrusting arcs twice.  With the spacecraft's own
phase the residual's once-per-revolution power along a thrusting and a coasting truth is the
same to 0.1 %.

Measured: the fit leaves a log-density std of 0.001-0.002 on 16 h arcs (0.004-0.005 on
48 h); along brahe's thrusting truth (12-20 h, a 4 h firing, 350-500 km, 20-97 deg) the
model's density differs from NRLMSISE-00's by 0.0014-0.0017 in log, against 0.28-0.39 for
the altitude term alone (``tests/dynamics/test_density_trend.py``) and 0.17-0.21 at 350 km
SSO for the one-revolution mean that earlier versions carried.

The coefficients travel to the compiled step after ``[h_ref, 1/H]`` in the drag shape
(:data:`TREND_SIZE` numbers: ``2 / T, w, phi_0``, then ``c``, then ``a_1, b_1, ..., a_M, b_M``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from oed.constants import R_EARTH_M

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = ["TREND_DEGREE", "HARMONIC_DEGREE", "HARMONICS", "TREND_SIZE", "trend_sx", "trend_values", "density_trend",
           "latitude_phase", "latitude_phase_sx", "reference_states", "reference_density", "zero_trend"]

TREND_DEGREE = 8
"""Chebyshev degree of the slow part of ``g`` (9 coefficients over the arc)."""
HARMONIC_DEGREE = 6
"""Chebyshev degree of each harmonic's amplitudes ``A_m, B_m``."""
HARMONICS = 8
"""Harmonics of the argument of latitude (1..8 cpr)."""
_HEAD = 3  # [2 / T, w, phi_0]
_N_SLOW = TREND_DEGREE + 1
_N_AMP = HARMONIC_DEGREE + 1
TREND_SIZE = _HEAD + _N_SLOW + 2 * HARMONICS * _N_AMP
"""``[2 / T, w, phi_0, c_0..c_8, a_1 (7), b_1 (7), ..., a_8, b_8]``."""
_PER_REV = 72  # density samples per revolution
RIDGE = 1e-6
"""Ridge of the fit of ``g``, relative to the mean squared norm of its columns."""


def _chebyshev_sx(x, degree: int) -> list:
    out = [1.0, x]
    for _ in range(2, degree + 1):
        out.append(2.0 * x * out[-1] - out[-2])
    return out[: degree + 1]


_NODE_EPS = 1e-9
"""``x`` times this is added to the ascending node ``z x h_hat`` before it is normalised: the
angle is then measured from x in an equatorial plane, and from the node (to ``1e-9 / sin i``
rad) in any other, without a branch (the vectorised step has none)."""


def latitude_phase_sx(r, v):
    """``(cos phi, sin phi)`` of the argument of latitude of the state ``(r, v)`` (CasADi): the
    angle of ``r`` from the ascending node ``z x h`` in the plane of ``h = r x v`` (from x for an
    equatorial plane, :data:`_NODE_EPS`), as :func:`latitude_phase`."""
    h = ca.cross(r, v)
    h = h / ca.norm_2(h)
    node = ca.vertcat(_NODE_EPS - h[1], h[0], 0.0)
    node = node / ca.norm_2(node)
    rn = ca.norm_2(r)
    return ca.dot(node, r) / rn, ca.dot(ca.cross(h, node), r) / rn


def latitude_phase(r_m, v_m_s) -> np.ndarray:
    """``(n,)`` unwrapped argument of latitude (rad) of the states ``(r, v)`` (``(n, 3)`` each),
    the NumPy twin of :func:`latitude_phase_sx`."""
    r, v = np.atleast_2d(np.asarray(r_m, dtype=float)), np.atleast_2d(np.asarray(v_m_s, dtype=float))
    h = np.cross(r, v)
    h /= np.linalg.norm(h, axis=1)[:, None]
    node = np.cross([0.0, 0.0, 1.0], h) + [_NODE_EPS, 0.0, 0.0]
    node /= np.linalg.norm(node, axis=1)[:, None]
    return np.unwrap(np.arctan2(np.sum(np.cross(h, node) * r, axis=1), np.sum(node * r, axis=1)))


def trend_sx(t, trend, phase=None):
    """``g(t)`` of the module doc for ``trend`` (:data:`TREND_SIZE` numbers), CasADi, with
    ``phase = (cos phi, sin phi)`` the spacecraft's argument of latitude
    (:func:`latitude_phase_sx`); ``None``: the reference's ``phi_0 + w t``."""
    x = t * trend[0] - 1.0
    tk = _chebyshev_sx(x, max(TREND_DEGREE, HARMONIC_DEGREE))
    g = 0.0
    for k in range(_N_SLOW):
        g = g + trend[_HEAD + k] * tk[k]
    if phase is None:
        phi = trend[2] + trend[1] * t
        c1, s1 = ca.cos(phi), ca.sin(phi)
    else:
        c1, s1 = phase
    cm, sm = c1, s1
    i = _HEAD + _N_SLOW
    for m in range(1, HARMONICS + 1):
        a = 0.0
        b = 0.0
        for j in range(_N_AMP):
            a = a + trend[i + j] * tk[j]
            b = b + trend[i + _N_AMP + j] * tk[j]
        g = g + a * cm + b * sm
        i += 2 * _N_AMP
        cm, sm = cm * c1 - sm * s1, sm * c1 + cm * s1
    return g


def _basis(t_s, two_over_t: float, phase_rad) -> np.ndarray:
    """The columns of ``g``'s coefficients at times ``t_s`` with the argument of latitude
    ``phase_rad`` (NumPy), in the trend's order."""
    t, phase = np.broadcast_arrays(np.asarray(t_s, dtype=float), np.asarray(phase_rad, dtype=float))
    x = t * two_over_t - 1.0
    cols = [np.polynomial.chebyshev.chebvander(x, TREND_DEGREE)]
    amp = np.polynomial.chebyshev.chebvander(x, HARMONIC_DEGREE)
    for m in range(1, HARMONICS + 1):
        cols += [amp * np.cos(m * phase)[..., None], amp * np.sin(m * phase)[..., None]]
    return np.concatenate(cols, axis=-1)


def trend_values(t_s, trend, phase_rad=None) -> np.ndarray:
    """:func:`trend_sx` at the times ``t_s`` (s) with NumPy; ``phase_rad`` the spacecraft's
    argument of latitude there (:func:`latitude_phase`), ``None`` the reference's ``phi_0 + w t``."""
    trend = np.asarray(trend, dtype=float)
    if trend.size != TREND_SIZE:
        raise ValueError(f"trend: expected {TREND_SIZE} numbers [2/T, w, phi_0, c..], got {trend.size}")
    t = np.asarray(t_s, dtype=float)
    phase = trend[2] + trend[1] * t if phase_rad is None else phase_rad
    return _basis(t, trend[0], phase) @ trend[_HEAD:]


def reference_states(scenario: "Scenario", t_s: np.ndarray) -> np.ndarray:
    """``(n, 6)`` inertial states (m, m/s) of the reference orbit at times ``t_s`` (s since the
    epoch, ascending, may start before it): brahe's numerical propagation of the initial state
    under the point mass and J2 (JGM-3), without drag or thrust, written at every sample
    (brahe's between-step interpolant is not accurate enough here)."""
    import brahe as bh

    from oed.frames import brahe_epoch, initial_state_eci

    epoch = brahe_epoch(scenario.orbit.epoch)
    t_s = np.asarray(t_s, dtype=float)
    fc = bh.ForceModelConfig(gravity=bh.GravityConfiguration(degree=2, order=0, model_type=bh.GravityModelType.JGM3))
    pconf = bh.NumericalPropagationConfig.with_method(bh.IntegrationMethod.RKF78).with_abs_tol(1e-9).with_rel_tol(1e-12)
    x0 = initial_state_eci(scenario.orbit)
    params = np.array([float(scenario.spacecraft.mass_kg), 0.0, 0.0, 0.0, 0.0])
    X = np.empty((t_s.size, 6))
    for idx in (np.flatnonzero(t_s >= 0.0), np.flatnonzero(t_s < 0.0)[::-1]):  # forward, then backward
        prop = bh.NumericalOrbitPropagator(epoch, x0, pconf, fc, params)
        for i in idx:
            if t_s[i] != 0.0:
                prop.propagate_to(epoch + float(t_s[i]))
            X[i] = np.asarray(prop.current_state(), dtype=float)[:6]
    return X


def reference_density(scenario: "Scenario", t_s: np.ndarray, states: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """NRLMSISE-00 density (kg/m^3) and ellipsoid altitude (m) along the reference orbit
    (:func:`reference_states`, or ``states``) at times ``t_s`` with the ``[truth]`` space weather."""
    import brahe as bh

    from inference.dynamics.atmosphere import FLATTENING, set_space_weather
    from oed.frames import brahe_epoch

    sw = scenario.truth
    set_space_weather(sw.f107, sw.f107a, sw.kp)
    epoch = brahe_epoch(scenario.orbit.epoch)
    t_s = np.asarray(t_s, dtype=float)
    r = (reference_states(scenario, t_s) if states is None else np.asarray(states, dtype=float))[:, :3]
    rho = np.array([bh.density_nrlmsise00(epoch + float(tk), np.asarray(bh.rotation_eci_to_ecef(epoch + float(tk))) @ ri)
                    for tk, ri in zip(t_s, r)])
    rn = np.linalg.norm(r, axis=1)
    return rho, rn - R_EARTH_M * (1.0 - FLATTENING * (r[:, 2] / rn) ** 2)




_TRENDS: dict[tuple, tuple] = {}
_TRENDS_MAX = 64  # cached fits (the oldest is dropped)


def _trend(scenario, h_ref_m: float, inv_h: float, arc_s: float) -> tuple:
    period = 2.0 * math.pi / scenario.orbit.mean_motion_rad_s
    n = max(int(math.ceil(arc_s / period * _PER_REV)) + 1, 3 * TREND_SIZE)
    t = np.linspace(0.0, arc_s, n)
    X = reference_states(scenario, t)
    rho, h = reference_density(scenario, t, X)
    if not np.all(np.isfinite(rho)) or np.any(rho <= 0.0):
        raise ValueError(f"scenario '{scenario.name}': NRLMSISE-00 gives no positive density along the orbit; "
                         "set inference.drag_density = 'exponential'")
    y = np.log(rho) + (h - h_ref_m) * inv_h
    y -= y.mean()
    u = latitude_phase(X[:, :3], X[:, 3:6])
    w, phi0 = np.polyfit(t, u, 1)  # the reference's mean phase: for positions without velocities
    # on arcs of a few revolutions the columns are nearly dependent and least squares alone gives
    # cancelling coefficients of 1e4 (a 4 h arc): exact on the reference, but the state's own phase
    # then moves g by as much.  The ridge RIDGE keeps them ~0.1-0.7 at a cost of < 3e-4 in log
    # (2-4 h arcs); from 16 h on it changes nothing.
    B = _basis(t, 2.0 / arc_s, u)
    lam = RIDGE * float(np.mean(np.sum(B * B, axis=0)))
    coef = np.linalg.solve(B.T @ B + lam * np.eye(B.shape[1]), B.T @ y)
    return (2.0 / arc_s, float(w), float(phi0), *coef)


def density_trend(scenario: "Scenario", h_ref_m: float, inv_h_per_m: float, arc_s: float | None = None) -> np.ndarray:
    """The :data:`TREND_SIZE` numbers of ``g`` over the arc (module doc).

    Args:
        scenario: orbit, epoch, arc length (``maneuver.duration_s``) and ``[truth]`` space weather.
        h_ref_m: the exponential density's reference altitude, m.
        inv_h_per_m: its inverse scale height, 1/m.
        arc_s: the interval [0, arc_s] the fit covers, s (default the maneuver's duration;
            a model-error series of another length passes its own).
    """
    orb, sw = scenario.orbit, scenario.truth
    arc = float(scenario.maneuver.duration_s if arc_s is None else arc_s)
    if not arc > 0.0:
        raise ValueError(f"scenario '{scenario.name}': arc length {arc:g} s: expected > 0 for the density model")
    key = (tuple(orb.keplerian()), str(orb.epoch), sw.f107, sw.f107a, sw.kp, arc, float(h_ref_m), float(inv_h_per_m))
    if key not in _TRENDS:  # keyed by what the fit depends on
        if len(_TRENDS) >= _TRENDS_MAX:
            _TRENDS.pop(next(iter(_TRENDS)))
        _TRENDS[key] = _trend(scenario, float(h_ref_m), float(inv_h_per_m), arc)
    return np.array(_TRENDS[key])


def zero_trend() -> np.ndarray:
    """No variation: ``g = 0`` (``2 / T = 1``)."""
    out = np.zeros(TREND_SIZE)
    out[0] = 1.0
    return out
