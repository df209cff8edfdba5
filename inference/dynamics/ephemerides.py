"""Low-precision Sun and Moon ephemerides, the Earth's shadow and the third-body tidal
acceleration, as CasADi expressions (used by the candidate effects of
:mod:`inference.dynamics.effects`, which extend the Eq. 9 dynamics of seed 000).

**Ephemerides.**  The analytic Sun and Moon positions of Montenbruck & Gill, *Satellite
Orbits* (2000), Sec. 3.3.2, Eqs. 3.43-3.49, referred to the mean equator and equinox of
J2000 (EME2000; the 23 mas frame bias to GCRF is neglected), as functions of the TT Julian
centuries since J2000.  brahe's ``sun_position`` / ``moon_position`` (its LowPrecision
source, which the truth uses) agree with them to ~1e-6 rad (Sun) and ~2e-5 rad (Moon) in
direction (tests/dynamics/test_effects.py).

**Shadow.**  A smoothed conical model (M&G Sec. 3.4.2), differentiable everywhere.

**Third body.**  The point-mass tidal acceleration of M&G Eq. 3.37.

Every ``*_sx`` function works on SX/MX/DM; the NumPy wrappers evaluate them on floats.

Example:
    >>> import numpy as np
    >>> from inference.dynamics.ephemerides import AU_M, sun_position
    >>> bool(0.98 < np.linalg.norm(sun_position(0.22)) / AU_M < 1.02)
    True
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from oed.constants import R_EARTH_M

__all__ = [
    "AU_M",
    "GM_SUN_M3_S2",
    "GM_MOON_M3_S2",
    "P_SUN_N_M2",
    "R_SUN_M",
    "DEG",
    "ARCSEC",
    "sun_position_sx",
    "moon_position_sx",
    "shadow_fraction_sx",
    "third_body_tidal_sx",
    "sun_position",
    "moon_position",
    "shadow_fraction",
]

AU_M = 149597870700.0
GM_SUN_M3_S2 = 1.327124400419394e20  # brahe.GM_SUN
GM_MOON_M3_S2 = 4.9028000661e12  # brahe.GM_MOON
P_SUN_N_M2 = 4.56e-6  # solar radiation pressure at 1 AU, brahe.P_SUN
R_SUN_M = 6.957e8  # brahe.R_SUN
DEG = math.pi / 180.0
ARCSEC = DEG / 3600.0
EPS_J2000_RAD = 23.43929111 * DEG  # obliquity of the ecliptic at J2000 (M&G Eq. 3.46)


def _ecliptic_to_eme2000(lon, lat, dist):
    """Rotate ecliptic (longitude, latitude, distance) to the J2000 equator: R_x(-eps)."""
    cl, sl, cb, sb = ca.cos(lon), ca.sin(lon), ca.cos(lat), ca.sin(lat)
    x = dist * cl * cb
    y = dist * sl * cb
    z = dist * sb
    ce, se = math.cos(EPS_J2000_RAD), math.sin(EPS_J2000_RAD)
    return ca.vertcat(x, ce * y - se * z, se * y + ce * z)


def sun_position_sx(T):
    """Geocentric Sun position (m, EME2000), Montenbruck & Gill Eqs. 3.43-3.46.

    Args:
        T: Julian centuries of TT since J2000 (CasADi scalar).

    ``M = 357.5256 deg + 35999.049 deg T``, ``lambda = 282.94 deg + M + 6892" sin M +
    72" sin 2M``, ``r = (149.619 - 2.499 cos M - 0.021 cos 2M) 1e9 m``, ecliptic latitude 0.
    """
    M = (357.5256 + 35999.049 * T) * DEG
    lon = 282.9400 * DEG + M + 6892.0 * ARCSEC * ca.sin(M) + 72.0 * ARCSEC * ca.sin(2 * M)
    dist = (149.619 - 2.499 * ca.cos(M) - 0.021 * ca.cos(2 * M)) * 1e9
    return _ecliptic_to_eme2000(lon, 0.0 * T, dist)


def moon_position_sx(T):
    """Geocentric Moon position (m, EME2000), Montenbruck & Gill Eqs. 3.47-3.49.

    Args:
        T: Julian centuries of TT since J2000 (CasADi scalar).

    Mean arguments L0, l, l', F, D (deg), the 14-term longitude, 8-term latitude and
    9-term distance series of M&G Eq. 3.48; the ``-1.3972 deg T`` precession term refers
    the longitude to the J2000 equinox.
    """
    L0 = (218.31617 + 481267.88088 * T - 1.3972 * T) * DEG
    l = (134.96292 + 477198.86753 * T) * DEG  # noqa: E741
    lp = (357.52543 + 35999.04944 * T) * DEG
    F = (93.27283 + 483202.01873 * T) * DEG
    D = (297.85027 + 445267.11135 * T) * DEG
    s = ca.sin
    dlon = (22640 * s(l) + 769 * s(2 * l) - 4586 * s(l - 2 * D) + 2370 * s(2 * D) - 668 * s(lp)
            - 412 * s(2 * F) - 212 * s(2 * l - 2 * D) - 206 * s(l + lp - 2 * D) + 192 * s(l + 2 * D)
            - 165 * s(lp - 2 * D) + 148 * s(l - lp) - 125 * s(D) - 110 * s(l + lp) - 55 * s(2 * F - 2 * D))
    lon = L0 + dlon * ARCSEC
    lat = (18520 * s(F + lon - L0 + (412 * s(2 * F) + 541 * s(lp)) * ARCSEC) - 526 * s(F - 2 * D)
           + 44 * s(l + F - 2 * D) - 31 * s(-l + F - 2 * D) - 25 * s(-2 * l + F) - 23 * s(lp + F - 2 * D)
           + 21 * s(-l + F) + 11 * s(-lp + F - 2 * D)) * ARCSEC
    c = ca.cos
    dist = (385000 - 20905 * c(l) - 3699 * c(2 * D - l) - 2956 * c(2 * D) - 570 * c(2 * l)
            + 246 * c(2 * l - 2 * D) - 205 * c(lp - 2 * D) - 171 * c(l + 2 * D) - 152 * c(l + lp - 2 * D)) * 1e3
    return _ecliptic_to_eme2000(lon, lat, dist)


def shadow_fraction_sx(r, r_sun, sharpness: float = 1.1):
    """Smoothed conical shadow: the illuminated fraction nu in [0, 1] (differentiable).

    Montenbruck & Gill Sec. 3.4.2 geometry: apparent radii ``a = asin(R_sun/|s - r|)``
    (Sun) and ``b = asin(R_E/|r|)`` (Earth), separation ``c`` between the directions to
    the Earth's and the Sun's centres seen from the spacecraft.  The exact conical model
    ramps from umbra to full light over ``b - a < c < b + a`` (about 8 s in LEO); here
    ``nu = (1 + tanh(sharpness (c - b) / a)) / 2``, which is 0.1 / 0.9 at ``c = b -+ a``
    for ``sharpness = 1.1`` and is smooth everywhere (``c`` through ``atan2``, no acos).

    Args:
        r: spacecraft position (m), 3-vector.
        r_sun: Sun position (m), same frame.
    """
    d = r_sun - r
    dn = ca.norm_2(d)
    rn = ca.norm_2(r)
    a = ca.asin(R_SUN_M / dn)
    b = ca.asin(R_EARTH_M / rn)
    m = -r  # towards the Earth's centre
    c = ca.atan2(ca.norm_2(ca.cross(m, d)), ca.dot(m, d))
    return 0.5 * (1.0 + ca.tanh(sharpness * (c - b) / a))


def third_body_tidal_sx(r, r_body, gm):
    """Point-mass third-body (tidal) acceleration, M&G Eq. 3.37 (m/s^2):
    ``GM ((s - r)/|s - r|^3 - s/|s|^3)``."""
    d = r_body - r
    dn = ca.norm_2(d)
    sn = ca.norm_2(r_body)
    return gm * (d / (dn * dn * dn) - r_body / (sn * sn * sn))


def _num(fn, *args):
    return np.asarray(ca.DM(fn(*[ca.DM(a) for a in args])), dtype=float).ravel()


def sun_position(T_centuries_tt: float) -> np.ndarray:
    """NumPy wrapper of :func:`sun_position_sx` (m)."""
    return _num(sun_position_sx, float(T_centuries_tt))


def moon_position(T_centuries_tt: float) -> np.ndarray:
    """NumPy wrapper of :func:`moon_position_sx` (m)."""
    return _num(moon_position_sx, float(T_centuries_tt))


def shadow_fraction(r_m, r_sun_m) -> float:
    """NumPy wrapper of :func:`shadow_fraction_sx`."""
    return float(_num(shadow_fraction_sx, np.asarray(r_m, float), np.asarray(r_sun_m, float))[0])
