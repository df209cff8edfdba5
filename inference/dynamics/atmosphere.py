"""The density shape of the model's drag term, and the space weather of brahe's atmosphere.

Seed 000's model (Eq. 9) gives the drag a constant magnitude ``a_d``.  Over a 16 h arc at
300-450 km the density the spacecraft meets changes with its altitude: the thrust raises
the orbit (25 um/s^2 for 8 h: +1.3 km), the drag lowers it, and the ellipsoid's flattening
moves the altitude by up to 21 km between equator and pole.  A density that falls with
altitude by a scale height of ~50 km then makes the drag during an orbit-raising firing
larger than after it, and a constant-drag model reads that difference as less thrust
(measured at 350 km, sun-synchronous: a normalised thrust error of -0.2 on average from
drag alone, :mod:`studies.calibration_campaign`).  The model therefore scales the drag by

    rho(r) / rho_ref = exp(-(h(r) - h_ref) / H),   h(r) = |r| - R_E (1 - f sin^2 phi)

with ``sin phi = k . r / |r|`` (k the Earth's pole; geocentric latitude, within ~50 m of
the geodetic altitude at LEO), ``h_ref`` the orbit-mean altitude of the initial orbit
(so ``a_d`` stays the arc's mean drag) and ``H`` the density scale height at the orbit:
``inference.drag_scale_height_km`` or, by default, NRLMSISE-00 (brahe) at the scenario's
epoch, altitude and ``[truth]`` space weather, averaged around the initial orbit.
``inference.drag_density = "constant"`` restores seed 000's Eq. 9 (``1/H = 0``);
``"nrlmsise"`` multiplies the exponential by the rest of NRLMSISE-00's density along the
reference orbit, ``exp(g(t))``: its variation around the orbit (harmonics of the argument of
latitude) and over the arc (:mod:`inference.dynamics.density_trend`).

The shape travels to the compiled step after the Earth-rotation factors
(:data:`DRAG_SHAPE_SIZE` numbers ``[h_ref, 1/H]`` then the trend ``[2/T, w, phi_0, c..]``,
:func:`inference.dynamics.forces.split_constants`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from inference.dynamics.density_trend import TREND_SIZE, density_trend, latitude_phase_sx, trend_sx, zero_trend
from oed.constants import R_EARTH_M

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = ["DRAG_DENSITIES", "DRAG_SHAPE_SIZE", "FLATTENING", "altitude_sx", "density_ratio_sx", "density_ratio",
           "reference_altitude_m", "scale_height_m", "drag_shape", "kp_to_ap", "set_space_weather",
           "current_space_weather"]

DRAG_DENSITIES = ("constant", "exponential", "nrlmsise")
DRAG_SHAPE_SIZE = 2 + TREND_SIZE  # [h_ref (m), 1/H (1/m), then the trend: 2/T (1/s), w (rad/s), phi_0, c..]
FLATTENING = 1.0 / 298.257223563  # WGS-84

# Ap for Kp = 0o, 0+, 1-, 1o, ..., 9o (the standard 28-entry conversion table)
_AP_TABLE = np.array([0, 2, 3, 4, 5, 6, 7, 9, 12, 15, 18, 22, 27, 32, 39, 48, 56, 67, 80, 94, 111, 132, 154, 179,
                      207, 236, 300, 400], dtype=float)


def altitude_sx(r, pole):
    """Altitude above the ellipsoid, ``|r| - R_E (1 - f sin^2 phi)`` (m), ``sin phi = pole . r / |r|``."""
    rn = ca.norm_2(r)
    s = ca.dot(pole, r) / rn
    return rn - R_EARTH_M * (1.0 - FLATTENING * s * s)


def density_ratio_sx(r, pole, shape, t=0.0, v=None):
    """``exp(-(h(r) - h_ref) / H + g(t))`` with ``shape = [h_ref (m), 1/H (1/m), trend..]``
    (:func:`inference.dynamics.density_trend.trend_sx`; 1 for ``1/H = 0`` and a zero trend),
    ``t`` the time since the epoch (s), ``v`` the inertial velocity (m/s) whose plane gives the
    harmonics' argument of latitude (:func:`inference.dynamics.density_trend.latitude_phase_sx`;
    ``None``: the reference orbit's phase at ``t``)."""
    phase = None if v is None else latitude_phase_sx(r, v)
    return ca.exp(-(altitude_sx(r, pole) - shape[0]) * shape[1] + trend_sx(t, shape[2:DRAG_SHAPE_SIZE], phase))


_RATIO_FN: list = []


def density_ratio(r_m, pole, shape, t_s=0.0, v_m_s=None) -> np.ndarray:
    """:func:`density_ratio_sx` at ``(n, 3)`` positions ``r_m`` (m) with poles ``pole`` ((3,) or
    (n, 3)) at times ``t_s`` (scalar or (n,), s), with the velocities ``v_m_s`` ((n, 3), m/s;
    ``None``: the reference's phase); ``shape`` of length 2 means no drift."""
    if not _RATIO_FN:
        r, k, s, t, v = (ca.SX.sym("r", 3), ca.SX.sym("pole", 3), ca.SX.sym("shape", DRAG_SHAPE_SIZE),
                         ca.SX.sym("t"), ca.SX.sym("v", 3))
        _RATIO_FN.append(ca.Function("density_ratio", [r, k, s, t], [density_ratio_sx(r, k, s, t)]))
        _RATIO_FN.append(ca.Function("density_ratio_v", [r, k, s, t, v], [density_ratio_sx(r, k, s, t, v)]))
    r_m = np.atleast_2d(np.asarray(r_m, dtype=float))
    k = np.broadcast_to(np.asarray(pole, dtype=float), r_m.shape)
    shape = np.asarray(shape, dtype=float)
    if shape.size == 2:
        shape = np.concatenate([shape, zero_trend()])
    if shape.size != DRAG_SHAPE_SIZE:
        raise ValueError(f"shape: expected 2 or {DRAG_SHAPE_SIZE} numbers [h_ref, 1/H, 2/T, w, phi_0, c..], got {shape.size}")
    t = np.broadcast_to(np.asarray(t_s, dtype=float), (r_m.shape[0],))
    if v_m_s is None:
        return np.asarray(_RATIO_FN[0].map(r_m.shape[0])(r_m.T, k.T, shape, t[None, :])).reshape(-1)
    v = np.atleast_2d(np.asarray(v_m_s, dtype=float))
    if v.shape != r_m.shape:
        raise ValueError(f"v_m_s: expected velocities of shape {r_m.shape} like r_m, got {v.shape}")
    return np.asarray(_RATIO_FN[1].map(r_m.shape[0])(r_m.T, k.T, shape, t[None, :], v.T)).reshape(-1)


def reference_altitude_m(orbit) -> float:
    """Orbit-mean ellipsoid altitude of a near-circular orbit, ``a - R_E (1 - f sin^2 i / 2)`` (m)."""
    return orbit.semi_major_axis_m - R_EARTH_M * (1.0 - FLATTENING * math.sin(math.radians(orbit.inclination_deg)) ** 2
                                                  / 2.0)


def kp_to_ap(kp: float) -> float:
    """Planetary Kp (0..9) to Ap (interpolated in the standard thirds table)."""
    if not 0.0 <= kp <= 9.0:
        raise ValueError(f"kp: expected 0..9, got {kp:g}")
    return float(np.interp(kp, np.arange(_AP_TABLE.size) / 3.0, _AP_TABLE))


_SPACE_WEATHER: list = [None]


def set_space_weather(f107: float, f107a: float, kp: float) -> dict:
    """Install brahe's static space-weather provider (once per set of values).

    Args:
        f107: daily F10.7 solar flux (sfu).
        f107a: 81-day average F10.7 (sfu).
        kp: planetary Kp index (ap from :func:`kp_to_ap`).

    Returns:
        ``{"f107_sfu", "f107a_sfu", "kp", "ap"}``, as recorded in ``truth.json``.
    """
    import brahe

    ap = kp_to_ap(kp)
    key = (float(f107), float(f107a), float(kp), ap)
    if _SPACE_WEATHER[0] != key:
        brahe.set_global_space_weather_provider(
            brahe.StaticSpaceWeatherProvider.from_values(kp=float(kp), ap=ap, f107=float(f107), f107a=float(f107a), s=100)
        )
        _SPACE_WEATHER[0] = key
    return {"f107_sfu": f107, "f107a_sfu": f107a, "kp": kp, "ap": ap}


def current_space_weather() -> tuple | None:
    """The installed static space weather ``(f107, f107a, kp, ap)`` of :func:`set_space_weather`, or ``None``."""
    return _SPACE_WEATHER[0]


def scale_height_m(scenario: "Scenario", delta_m: float = 10.0e3, samples: int = 72) -> float:
    """Density scale height H (m) at the scenario's orbit: NRLMSISE-00 (brahe) with the
    ``[truth]`` space weather, orbit-averaged at ``a -+ delta_m`` over one revolution of
    the initial orbit plane from the epoch, ``H = 2 delta / ln(rho(a - delta) / rho(a + delta))``.

    Args:
        scenario: orbit (a, i, RAAN, epoch) and ``truth.f107 / f107a / kp``.
        delta_m: half the altitude step, m.
        samples: points around the revolution.
    """
    import brahe as bh

    from oed.frames import brahe_epoch

    orb, sw = scenario.orbit, scenario.truth
    set_space_weather(sw.f107, sw.f107a, sw.kp)
    epoch = brahe_epoch(orb.epoch)
    i, om = math.radians(orb.inclination_deg), math.radians(orb.raan_deg)
    p = np.array([math.cos(om), math.sin(om), 0.0])
    q = np.array([-math.sin(om) * math.cos(i), math.cos(om) * math.cos(i), math.sin(i)])
    u = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    rho = np.zeros(2)
    for uk in u:
        e = epoch + float(uk / orb.mean_motion_rad_s)
        rot = np.asarray(bh.rotation_eci_to_ecef(e))
        d = math.cos(uk) * p + math.sin(uk) * q
        for j, a in enumerate((orb.semi_major_axis_m - delta_m, orb.semi_major_axis_m + delta_m)):
            rho[j] += bh.density_nrlmsise00(e, rot @ (a * d))
    if not (rho[0] > rho[1] > 0.0):
        raise ValueError(f"scenario '{scenario.name}': NRLMSISE-00 density does not fall with altitude at "
                         f"{(orb.semi_major_axis_m - R_EARTH_M) / 1e3:g} km (rho {rho[0] / samples:g} -> {rho[1] / samples:g} kg/m^3); set "
                         "inference.drag_scale_height_km")
    return 2.0 * delta_m / math.log(rho[0] / rho[1])


def drag_shape(scenario: "Scenario", arc_s: float | None = None) -> np.ndarray:
    """``[h_ref (m), 1/H (1/m), trend..]`` of the scenario's drag density (``1/H = 0``
    for ``"constant"``; a zero trend unless ``"nrlmsise"``, fitted over ``[0, arc_s]``, by
    default the maneuver's duration)."""
    inf = scenario.inference
    if inf.drag_density == "constant":
        return np.concatenate([np.zeros(2), zero_trend()])
    if inf.drag_scale_height_km is not None:
        H = inf.drag_scale_height_km * 1e3
    else:
        H = scale_height_m(scenario)
    h_ref = reference_altitude_m(scenario.orbit)
    trend = density_trend(scenario, h_ref, 1.0 / H, arc_s) if inf.drag_density == "nrlmsise" else zero_trend()
    return np.concatenate([[h_ref, 1.0 / H], trend])
