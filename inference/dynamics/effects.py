"""Registry of candidate effects for the discrepancy workflow (``thrust-oed diagnose``).

Each candidate is an optional term of the low-fidelity dynamics (Eq. 9 of seed 000) or of
the measurement model (Eq. 5), with named, scaled parameters (units in the names), physical
bounds and the alias group it can be confused with.  All parameters zero = the effect is
off, so the base model is the registered model with every effect at zero (the Orekit
``ParameterDriver`` idea: an unselected driver still has sensitivities).

**One signature** (poliastro style).  A dynamics effect is a plain function

    accel(ctx: EffectContext, theta) -> 3x1 CasADi expression, m/s^2, inertial (GCRF)

where ``theta`` holds the effect's parameters (in the units of their names) and ``ctx``
carries the symbolic state at one Runge-Kutta stage: position, velocity, time, the RSW
basis, the Sun and Moon positions, the base model's drag and thrust terms and the thrust
bookkeeping of the segment (see :class:`EffectContext`).  A measurement effect is

    measure(position_m, theta) -> 3x1 offset added to the predicted position, m.

The registry, :data:`EFFECTS` (name -> :class:`Effect`), is the one list every part of the
workflow (sensitivities, screening, refits, report) works on.  Names are fixed: they are
what ``diagnosis.json`` reports.  ``empirical_1cpr`` is the catch-all: it is reported as
"unexplained", never as a named physical effect.

**Ephemerides.**  Low-precision analytic Sun and Moon positions of Montenbruck & Gill,
*Satellite Orbits* (2000), Sec. 3.3.2, Eqs. 3.43-3.49, referred to the mean equator and
equinox of J2000 (EME2000; the 23 mas frame bias to GCRF is neglected), as CasADi
expressions of the TT Julian centuries since J2000.  brahe's ``sun_position`` /
``moon_position`` (its LowPrecision source, which the truth uses) agree with them to
~1e-4 rad in direction (see tests/test_effects.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from oed.constants import R_EARTH_M, UM_S2

__all__ = [
    "AU_M",
    "GM_SUN_M3_S2",
    "GM_MOON_M3_S2",
    "P_SUN_N_M2",
    "R_SUN_M",
    "EffectContext",
    "Effect",
    "EFFECTS",
    "EFFECT_NAMES",
    "DYNAMICS_EFFECTS",
    "MEASUREMENT_EFFECTS",
    "get_effect",
    "check_effect_names",
    "sun_position_sx",
    "moon_position_sx",
    "shadow_fraction_sx",
    "third_body_tidal_sx",
    "sun_position",
    "moon_position",
    "shadow_fraction",
    "DEG",
    "ARCSEC",
]

AU_M = 149597870700.0
GM_SUN_M3_S2 = 1.327124400419394e20  # brahe.GM_SUN
GM_MOON_M3_S2 = 4.9028000661e12  # brahe.GM_MOON
P_SUN_N_M2 = 4.56e-6  # solar radiation pressure at 1 AU, brahe.P_SUN
R_SUN_M = 6.957e8  # brahe.R_SUN
DEG = math.pi / 180.0
ARCSEC = DEG / 3600.0
EPS_J2000_RAD = 23.43929111 * DEG  # obliquity of the ecliptic at J2000 (M&G Eq. 3.46)


# --------------------------------------------------------------------------------------
# ephemerides and shadow (CasADi, works on SX/MX/DM and on floats through DM)
# --------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------
# the common context
# --------------------------------------------------------------------------------------


@dataclass
class EffectContext:
    """Symbolic state at one Runge-Kutta stage, shared by every effect term.

    Attributes:
        r, v: inertial position (m) and velocity (m/s).
        t_s: time since the scenario epoch (s).
        R, S, W: RSW unit vectors (``rsw_basis_sx``).
        thrust_m_s2: the base model's thrust magnitude at this stage (sum of a_k over the
            segments that are on), m/s^2; it acts along ``S`` (Eq. 11 of seed 000).
        segment_fraction: elapsed fraction tau in [0, 1] of the active thrust segment
            (0 when off).
        firing_time_s: cumulative firing time since the first segment started (s).
        segment_accel_m_s2: (n_segments) the segments' thrust magnitudes a_k, m/s^2.
        since_start_s, since_end_s: (n_segments) time since each segment's planned start
            / end at this stage (negative before), s: what ``thrust_timing_offset``
            shifts its switches by.
        drag_m_s2: the base model's drag acceleration vector (m/s^2).
        omega_eci: Earth's angular velocity (rad/s, inertial).
        T_tt_centuries: TT Julian centuries since J2000 at this stage.
        duration_s: arc length T (s, for normalised time trends).
        r_sun, r_moon: geocentric Sun and Moon positions (m), computed on first use.
        extra: anything a term needs beyond these (e.g. the gravity callback).
    """

    r: object
    v: object
    t_s: object
    R: object
    S: object
    W: object
    thrust_m_s2: object
    segment_fraction: object
    firing_time_s: object
    segment_accel_m_s2: object
    since_start_s: object
    since_end_s: object
    drag_m_s2: object
    omega_eci: object
    T_tt_centuries: object
    duration_s: object
    extra: dict = field(default_factory=dict)
    _sun: object = None
    _moon: object = None

    @property
    def r_sun(self):
        if self._sun is None:
            self._sun = sun_position_sx(self.T_tt_centuries)
        return self._sun

    @property
    def r_moon(self):
        if self._moon is None:
            self._moon = moon_position_sx(self.T_tt_centuries)
        return self._moon


# --------------------------------------------------------------------------------------
# the effect terms: one signature (ctx, theta) -> acceleration (m/s^2)
# --------------------------------------------------------------------------------------


def accel_srp(ctx: EffectContext, theta):
    """Cannonball SRP with a smoothed conical shadow (M&G Eq. 3.75):
    ``a = -nu P_sun (Cr A/m) (AU/|s - r|)^2 (s - r)/|s - r|``; theta = [Cr A/m (m^2/kg)]."""
    d = ctx.r_sun - ctx.r
    dn = ca.norm_2(d)
    nu = shadow_fraction_sx(ctx.r, ctx.r_sun)
    return -nu * P_SUN_N_M2 * theta[0] * (AU_M * AU_M) / (dn * dn) * d / dn


def accel_third_body_sun(ctx: EffectContext, theta):
    """Sun point-mass tidal acceleration times theta = [GM scale] (1 = the real Sun)."""
    return theta[0] * third_body_tidal_sx(ctx.r, ctx.r_sun, GM_SUN_M3_S2)


def accel_third_body_moon(ctx: EffectContext, theta):
    """Moon point-mass tidal acceleration times theta = [GM scale] (1 = the real Moon)."""
    return theta[0] * third_body_tidal_sx(ctx.r, ctx.r_moon, GM_MOON_M3_S2)


def accel_gravity_harmonics(ctx: EffectContext, theta):
    """theta[0] times the degree N+1..M part of JGM-3 (N: the model's degree), supplied
    by the integrator as ``ctx.extra["harmonics_m_s2"]`` (evaluated where the model's
    own non-J2 field is, see :mod:`inference.dynamics.linearization`)."""
    return theta[0] * ctx.extra["harmonics_m_s2"]


def accel_drag_variation(ctx: EffectContext, theta):
    """Density varying in time and with the day/night bulge (document of the model):

    ``a = a_drag * (c_t (t/T - 1/2) + c_c (r_hat . s_hat) + c_s (r_hat . (k x s_hat)/|k x s_hat|))``

    with a_drag the base model's constant-magnitude drag, s_hat the Sun direction and k the
    Earth's pole: c_t is the relative density change over the arc (centred, so it does not
    change the mean drag), (c_c, c_s) a once-per-rev density wave locked to the Sun (the
    diurnal bulge, any lag).  theta = [c_t, c_c, c_s] (dimensionless).
    """
    rh = ctx.r / ca.norm_2(ctx.r)
    sh = ctx.r_sun / ca.norm_2(ctx.r_sun)
    k = ctx.omega_eci / ca.norm_2(ctx.omega_eci)
    e2 = ca.cross(k, sh)
    e2 = e2 / ca.norm_2(e2)
    f = theta[0] * (ctx.t_s / ctx.duration_s - 0.5) + theta[1] * ca.dot(rh, sh) + theta[2] * ca.dot(rh, e2)
    return f * ctx.drag_m_s2


def accel_thrust_misalignment_radial(ctx: EffectContext, theta):
    """In-plane pointing error theta = [pitch (deg)] toward radial: the thrust a_k S becomes
    ``a_k (sin p R + cos p S)`` (the truth's ``thrust_pitch_deg``); first order: a_k p R."""
    p = theta[0] * DEG
    return ctx.thrust_m_s2 * (ca.sin(p) * ctx.R + (ca.cos(p) - 1.0) * ctx.S)


def accel_thrust_misalignment_crosstrack(ctx: EffectContext, theta):
    """Out-of-plane pointing error theta = [yaw (deg)] toward the orbit normal:
    ``a_k (sin y W + cos y S)`` (the truth's ``thrust_yaw_deg``); first order: a_k y W."""
    y = theta[0] * DEG
    return ctx.thrust_m_s2 * (ca.sin(y) * ctx.W + (ca.cos(y) - 1.0) * ctx.S)


TIMING_SMOOTHING_S = 20.0
"""Width w of the smoothed switch ``H(x) = (1 + tanh(x / w)) / 2`` of
``thrust_timing_offset``: symmetric, so a shifted firing carries exactly its impulse, and
wide enough for the integrator's stages (60 s steps) to resolve it."""


def smooth_step(x, width_s: float = TIMING_SMOOTHING_S):
    """``(1 + tanh(x / w)) / 2``: a switch smoothed over ~2 w (CasADi or NumPy input)."""
    return 0.5 * (1.0 + ca.tanh(x / width_s))


def accel_thrust_timing_offset(ctx: EffectContext, theta):
    """Every firing started ``dt_s`` and ended ``dt_e`` later than planned (theta =
    [dt_s, dt_e], s; negative = earlier).  Exact in the shift, not an impulse: the thrust
    of segment k gains the window between its planned and its actual switch,

        a_k [H(dt_e - tau_e) - H(-tau_e)] - a_k [H(tau_s) - H(tau_s - dt_s)]   (along S),

    with tau the time since the planned switch and H the smoothed step
    :func:`smooth_step` (zero at theta = 0, as every effect).  The refit is then a
    nonlinear least-squares fit of the switch times, and a firing that ran 20 minutes
    long is recovered, not just its first-order impulse."""
    te, ts = ctx.since_end_s, ctx.since_start_s
    w = smooth_step(theta[1] - te) - smooth_step(-te) - (smooth_step(ts) - smooth_step(ts - theta[0]))
    return ca.dot(ctx.segment_accel_m_s2, w) * ctx.S


def accel_thrust_drift(ctx: EffectContext, theta):
    """Thrust changing linearly over each segment, ``a_k (1 + d (tau - 1/2))``, tau the
    elapsed fraction of the segment (a_k stays the segment mean); theta = [d] (relative
    change over the segment)."""
    return ctx.thrust_m_s2 * theta[0] * (ctx.segment_fraction - 0.5) * ctx.S


def accel_mass_depletion(ctx: EffectContext, theta):
    """Propellant use, ``a(t) = a_k m0 / (m0 - mdot t_f)`` with t_f the cumulative firing
    time; theta = [mdot/m0 (1/h)].  a_k is then the initial thrust.  For small mdot this
    is a linear increase and aliases with ``thrust_drift`` (they differ in the mean and in
    the curvature only)."""
    q = theta[0] / 3600.0
    return ctx.thrust_m_s2 * (1.0 / (1.0 - q * ctx.firing_time_s) - 1.0) * ctx.S


def accel_empirical_1cpr(ctx: EffectContext, theta):
    """Once-per-revolution empirical accelerations (um/s^2): ``sum_j (C_j cos u + S_j sin u)
    e_j`` over e_j in (R, S, W), u the argument of latitude (from the node vector
    ``k x W``).  theta = [C_R, S_R, C_S, S_S, C_W, S_W] in um/s^2."""
    rh = ctx.R
    k = ca.DM([0.0, 0.0, 1.0])
    n = ca.cross(k, ctx.W)
    n = n / ca.norm_2(n)
    cu = ca.dot(rh, n)
    su = ca.dot(rh, ca.cross(ctx.W, n))
    aR = theta[0] * cu + theta[1] * su
    aS = theta[2] * cu + theta[3] * su
    aW = theta[4] * cu + theta[5] * su
    return UM_S2 * (aR * ctx.R + aS * ctx.S + aW * ctx.W)


def measure_bias(position_m, theta):
    """Constant inertial position offset of the measurements, theta = [bx, by, bz] (m)."""
    return ca.vertcat(theta[0], theta[1], theta[2]) + 0.0 * position_m


# --------------------------------------------------------------------------------------
# the registry
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Effect:
    """One candidate effect.

    Attributes:
        name: the fixed name reported in ``diagnosis.json``.
        kind: ``"dynamics"`` (an acceleration term) or ``"measurement"``.
        parameters: parameter names, units in the names.
        scales: typical magnitude of each parameter (scaling of the refits).
        bounds: physically plausible ``(low, high)`` per parameter.
        alias_group: effects in the same group leave similar signatures.
        separated_by: the observation that would separate it from its aliases.
        description: one line for the report.
        accel: ``(ctx, theta) -> m/s^2`` for dynamics effects.
        measure: ``(position_m, theta) -> m`` for measurement effects.
        reported_as: ``"named"`` or ``"unexplained"`` (the empirical catch-all).
    """

    name: str
    kind: str
    parameters: tuple[str, ...]
    scales: tuple[float, ...]
    bounds: tuple[tuple[float, float], ...]
    alias_group: str
    separated_by: str
    description: str
    accel: Callable | None = None
    measure: Callable | None = None
    reported_as: str = "named"

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    def qualified_parameters(self) -> list[str]:
        """``"<effect>.<parameter>"`` names (unique across the registry)."""
        return [f"{self.name}.{p}" for p in self.parameters]


_LIST = [
    Effect("srp", "dynamics", ("cr_area_to_mass_m2_kg",), (0.02,), ((0.0, 2.0),), "once_per_rev",
           "measurements around eclipse entry and exit (the shadow switches SRP off; a once-per-rev term does not)",
           "solar radiation pressure, cannonball with a smoothed conical shadow", accel=accel_srp),
    Effect("third_body_sun", "dynamics", ("gm_scale",), (1.0,), ((0.0, 2.0),), "twice_per_rev",
           "a longer arc (the Sun's direction is fixed over a day, the Moon's moves 13 deg/day)",
           "solar point-mass tidal acceleration", accel=accel_third_body_sun),
    Effect("third_body_moon", "dynamics", ("gm_scale",), (1.0,), ((0.0, 2.0),), "twice_per_rev",
           "a longer arc (the Moon's direction moves 13 deg/day, the Sun's 1 deg/day)",
           "lunar point-mass tidal acceleration", accel=accel_third_body_moon),
    Effect("gravity_harmonics", "dynamics", ("scale",), (1.0,), ((0.0, 2.0),), "gravity",
           "a second orbit geometry (other ground track) or a longer arc",
           "JGM-3 terms above the model's degree", accel=accel_gravity_harmonics),
    Effect("drag_variation", "dynamics", ("trend", "diurnal_cos", "diurnal_sin"), (0.2, 0.2, 0.2),
           ((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0)), "drag",
           "a longer coast (density changes with time) or measurements spanning day and night sides",
           "density varying over the arc and with the day/night bulge", accel=accel_drag_variation),
    Effect("thrust_misalignment_radial", "dynamics", ("pitch_deg",), (2.0,), ((-30.0, 30.0),), "thrust_inplane",
           "a firing at another orbital phase or a longer firing (radial thrust oscillates, along-track drifts)",
           "thrust pointing error toward radial", accel=accel_thrust_misalignment_radial),
    Effect("thrust_misalignment_crosstrack", "dynamics", ("yaw_deg",), (2.0,), ((-30.0, 30.0),), "out_of_plane",
           "cross-track measurements during and right after the firing (only the thrust acts out of plane then)",
           "thrust pointing error toward the orbit normal", accel=accel_thrust_misalignment_crosstrack),
    Effect("thrust_timing_offset", "dynamics", ("start_shift_s", "end_shift_s"), (30.0, 30.0),
           ((-3600.0, 3600.0), (-3600.0, 3600.0)), "thrust_timing",
           "dense measurements around the thrust switches",
           "firing started/ended at another time than planned (switch times shifted, smoothed over 20 s)",
           accel=accel_thrust_timing_offset),
    Effect("thrust_drift", "dynamics", ("drift_frac",), (0.05,), ((-0.5, 0.5),), "thrust_profile",
           "several firings or a longer one (mass depletion curves as 1/(1 - q t), drift is linear)",
           "thrust changing linearly over each segment", accel=accel_thrust_drift),
    Effect("mass_depletion", "dynamics", ("mdot_over_m0_per_h",), (0.005,), ((0.0, 0.05),), "thrust_profile",
           "several firings or a longer one (mass depletion curves as 1/(1 - q t), drift is linear)",
           "thrust rising as propellant is used, a_k m0/(m0 - mdot t)", accel=accel_mass_depletion),
    Effect("measurement_bias", "measurement", ("bias_x_m", "bias_y_m", "bias_z_m"), (1.0, 1.0, 1.0),
           ((-50.0, 50.0), (-50.0, 50.0), (-50.0, 50.0)), "measurement",
           "a second, independent tracking source",
           "constant inertial offset of the measured positions", measure=measure_bias),
    Effect("empirical_1cpr", "dynamics", ("cos_r_um_s2", "sin_r_um_s2", "cos_s_um_s2", "sin_s_um_s2",
                                          "cos_w_um_s2", "sin_w_um_s2"), (0.2,) * 6, ((-20.0, 20.0),) * 6,
           "once_per_rev", "measurements in eclipse (a physical SRP switches off there, 1-cpr terms do not)",
           "once-per-rev empirical accelerations in R, S, W (unexplained)", accel=accel_empirical_1cpr,
           reported_as="unexplained"),
]

EFFECTS: dict[str, Effect] = {e.name: e for e in _LIST}
EFFECT_NAMES: tuple[str, ...] = tuple(EFFECTS)
DYNAMICS_EFFECTS: tuple[str, ...] = tuple(n for n, e in EFFECTS.items() if e.kind == "dynamics")
MEASUREMENT_EFFECTS: tuple[str, ...] = tuple(n for n, e in EFFECTS.items() if e.kind == "measurement")


def get_effect(name: str) -> Effect:
    """The registered effect ``name``; ValueError naming the known ones otherwise."""
    if name not in EFFECTS:
        raise ValueError(f"effect: unknown effect {name!r} (known: {', '.join(EFFECT_NAMES)})")
    return EFFECTS[name]


def check_effect_names(names) -> tuple[str, ...]:
    """Validate a list of effect names (no duplicates), returned in the order given."""
    if isinstance(names, str):
        names = (names,)
    out = []
    for n in names:
        get_effect(n)
        if n in out:
            raise ValueError(f"effects: {n!r} listed twice")
        out.append(n)
    return tuple(out)
