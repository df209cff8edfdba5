"""Registry of candidate effects for the discrepancy workflow (``thrust-oed diagnose``).

Each candidate is an optional term of the low-fidelity dynamics (Eq. 9 of seed 000) or of
the measurement model (Eq. 5), with named, scaled parameters (units in the names, and as
:class:`oed.parameters.Parameter` of group ``"effect"``, :meth:`Effect.parameter_set`),
physical bounds and the alias group it can be confused with.  All parameters zero = the
effect is off, so the base model is the registered model with every effect at zero (the
Orekit ``ParameterDriver`` idea: an unselected driver still has sensitivities).

**One signature.**  A dynamics effect is a term of the force registry
(:data:`inference.dynamics.forces.FORCES`) like gravity, drag, thrust and the process noise:

    accel(ctx: ForceContext, theta) -> 3x1 CasADi expression, m/s^2, inertial (GCRF)

where ``theta`` holds the effect's parameters (in the units of their names) and ``ctx``
(:class:`inference.dynamics.forces.ForceContext`) carries the symbolic state at one
Runge-Kutta stage: position, velocity, time, the RSW basis, the Sun and Moon positions
(:mod:`inference.dynamics.ephemerides`), the base model's drag and thrust and the thrust
bookkeeping of the segment.  A measurement effect is

    measure(position_m, theta) -> 3x1 offset added to the predicted position, m.

The registry, :data:`EFFECTS` (name -> :class:`Effect`), is the one list every part of the
workflow (sensitivities, screening, refits, report) works on.  Names are fixed: they are
what ``diagnosis.json`` reports.  ``empirical_1cpr`` is the catch-all: it is reported as
"unexplained", never as a named physical effect.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import casadi as ca

from inference.dynamics.ephemerides import (
    AU_M,
    DEG,
    GM_MOON_M3_S2,
    GM_SUN_M3_S2,
    P_SUN_N_M2,
    shadow_fraction_sx,
    third_body_tidal_sx,
)
from oed.parameters import Parameter, ParameterSet

if TYPE_CHECKING:  # pragma: no cover
    from inference.dynamics.forces import ForceContext

__all__ = [
    "Effect",
    "EFFECTS",
    "EFFECT_NAMES",
    "DYNAMICS_EFFECTS",
    "TIMING_SMOOTHING_S",
    "smooth_step",
    "get_effect",
    "check_effect_names",
]


# --------------------------------------------------------------------------------------
# the effect terms: one signature (ctx, theta) -> acceleration (m/s^2)
# --------------------------------------------------------------------------------------


def accel_srp(ctx: ForceContext, theta):
    """Cannonball SRP with a smoothed conical shadow (M&G Eq. 3.75):
    ``a = -nu P_sun (Cr A/m) (AU/|s - r|)^2 (s - r)/|s - r|``; theta = [Cr A/m (m^2/kg)]."""
    d = ctx.r_sun - ctx.r
    dn = ca.norm_2(d)
    nu = shadow_fraction_sx(ctx.r, ctx.r_sun)
    return -nu * P_SUN_N_M2 * theta[0] * (AU_M * AU_M) / (dn * dn) * d / dn


def accel_third_body_sun(ctx: ForceContext, theta):
    """Sun point-mass tidal acceleration times theta = [GM scale] (1 = the real Sun)."""
    return theta[0] * third_body_tidal_sx(ctx.r, ctx.r_sun, GM_SUN_M3_S2)


def accel_third_body_moon(ctx: ForceContext, theta):
    """Moon point-mass tidal acceleration times theta = [GM scale] (1 = the real Moon)."""
    return theta[0] * third_body_tidal_sx(ctx.r, ctx.r_moon, GM_MOON_M3_S2)


def accel_gravity_harmonics(ctx: ForceContext, theta):
    """theta[0] times the degree N+1..M part of JGM-3 (N: the model's degree), supplied
    by the integrator as ``ctx.harmonics_m_s2`` (held where the model's own non-J2 field
    is, see :mod:`inference.dynamics.step`)."""
    return theta[0] * ctx.harmonics_m_s2


def accel_drag_variation(ctx: ForceContext, theta):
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


def accel_thrust_misalignment_radial(ctx: ForceContext, theta):
    """In-plane pointing error theta = [pitch (deg)] relative to the planned direction: the
    pitch p_k of every segment becomes p_k + p (the truth's ``thrust_pitch_deg``), exactly
    ``a_k u(p_k + p, y_k) = a_k (u_k + sin p du_k/dp + (cos p - 1) [u_R, u_S, 0]_k)``
    (:func:`oed.frames.thrust_frame_rsw`); along-track ``a_k (sin p R + cos p S)``, first
    order a_k p R."""
    p = theta[0] * DEG
    w = ctx.segment_accel_um_s2 * ctx.thrust_on
    c = ctx.thrust_rsw_um_s2(w)
    return ctx.rsw_m_s2(ca.sin(p) * ctx.thrust_rsw_um_s2(w, 1) + (ca.cos(p) - 1.0) * ca.vertcat(c[0], c[1], 0.0))


def accel_thrust_misalignment_crosstrack(ctx: ForceContext, theta):
    """Out-of-plane pointing error theta = [yaw (deg)] relative to the planned direction:
    the yaw y_k becomes y_k + y (the truth's ``thrust_yaw_deg``), exactly ``a_k (cos y u_k
    + sin y du_k/dy)``; along-track ``a_k (sin y W + cos y S)``, first order a_k y W."""
    y = theta[0] * DEG
    w = ctx.segment_accel_um_s2 * ctx.thrust_on
    return ctx.rsw_m_s2(ca.sin(y) * ctx.thrust_rsw_um_s2(w, 2)) + (ca.cos(y) - 1.0) * ctx.thrust_eci_m_s2


TIMING_SMOOTHING_S = 20.0
"""Width w of the smoothed switch ``H(x) = (1 + tanh(x / w)) / 2`` of
``thrust_timing_offset``: symmetric, so a shifted firing carries exactly its impulse, and
wide enough for the integrator's stages (60 s steps) to resolve it."""


def smooth_step(x, width_s: float = TIMING_SMOOTHING_S):
    """``(1 + tanh(x / w)) / 2``: a switch smoothed over ~2 w (CasADi or NumPy input)."""
    return 0.5 * (1.0 + ca.tanh(x / width_s))


def accel_thrust_timing_offset(ctx: ForceContext, theta):
    """Every firing started ``dt_s`` and ended ``dt_e`` later than planned (theta =
    [dt_s, dt_e], s; negative = earlier).  Exact in the shift, not an impulse: the thrust
    of segment k gains the window between its planned and its actual switch,

        a_k [H(dt_e - tau_e) - H(-tau_e)] - a_k [H(tau_s) - H(tau_s - dt_s)]   (along u_k),

    with tau the time since the planned switch and H the smoothed step
    :func:`smooth_step` (zero at theta = 0, as every effect).  The refit is then a
    nonlinear least-squares fit of the switch times, and a firing that ran 20 minutes
    long is recovered, not just its first-order impulse."""
    te, ts = ctx.since_end_s, ctx.since_start_s
    w = smooth_step(theta[1] - te) - smooth_step(-te) - (smooth_step(ts) - smooth_step(ts - theta[0]))
    return ctx.rsw_m_s2(ctx.thrust_rsw_um_s2(ctx.segment_accel_um_s2 * w))


def accel_thrust_drift(ctx: ForceContext, theta):
    """Thrust changing linearly over each segment, ``a_k (1 + d (tau - 1/2))``, tau the
    elapsed fraction of the segment (a_k stays the segment mean); theta = [d] (relative
    change over the segment)."""
    return theta[0] * (ctx.segment_fraction - 0.5) * ctx.thrust_eci_m_s2


def accel_mass_depletion(ctx: ForceContext, theta):
    """Propellant use, ``a(t) = a_k m0 / (m0 - mdot t_f)`` with t_f the cumulative firing
    time; theta = [mdot/m0 (1/h)].  a_k is then the initial thrust.  For small mdot this
    is a linear increase and aliases with ``thrust_drift`` (they differ in the mean and in
    the curvature only)."""
    q = theta[0] / 3600.0
    return (1.0 / (1.0 - q * ctx.firing_time_s) - 1.0) * ctx.thrust_eci_m_s2


def accel_empirical_1cpr(ctx: ForceContext, theta):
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
    return ctx.rsw_m_s2([aR, aS, aW])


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
        units: the unit of each parameter (``"1"`` = dimensionless).
        scales: typical magnitude of each parameter (scaling of the refits).
        bounds: physically plausible ``(low, high)`` per parameter.
        alias_group: effects in the same group leave similar signatures.
        separated_by: the observation that would separate it from its aliases.
        description: one line for the report.
        accel: ``(ctx, theta) -> m/s^2`` for dynamics effects.
        measure: ``(position_m, theta) -> m`` for measurement effects.
        reported_as: ``"named"`` or ``"unexplained"`` (the empirical catch-all).
        signature: where its signature lives: ``"firing"`` (during and right after the
            thrust: the thrust effects) or ``"arc"`` (over the whole arc); the diagnosis
            cross-validates a firing effect on interleaved folds (every fold keeps part of
            the firing) and an arc effect on contiguous blocks.
        linear: the acceleration (or offset) is linear in the parameters, so its first-order
            signature is exact (``False``: a pointing error's ``cos y - 1``, a shifted
            switch, ``1/(1 - q t)``).
    """

    name: str
    kind: str
    parameters: tuple[str, ...]
    units: tuple[str, ...]
    scales: tuple[float, ...]
    bounds: tuple[tuple[float, float], ...]
    alias_group: str
    separated_by: str
    description: str
    accel: Callable | None = None
    measure: Callable | None = None
    reported_as: str = "named"
    signature: str = "arc"
    linear: bool = True

    def __post_init__(self):
        if self.signature not in ("firing", "arc"):
            raise ValueError(f"signature of effect {self.name!r}: expected 'firing' or 'arc', got {self.signature!r}")
        if self.kind == "measurement" and not self.linear:
            raise ValueError(f"effect {self.name!r}: a measurement effect must be an offset linear in its parameters "
                             "(the diagnosis puts it into the first-fix prior by its Jacobian)")

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    def parameter_set(self) -> ParameterSet:
        """The parameters as :class:`oed.parameters.Parameter` (group ``"effect"``), named
        ``"<effect>.<parameter>"`` (unique across the registry)."""
        return ParameterSet(Parameter(f"{self.name}.{p}", u, "effect", sc, b)
                            for p, u, sc, b in zip(self.parameters, self.units, self.scales, self.bounds))


_LIST = [
    Effect("srp", "dynamics", ("cr_area_to_mass_m2_kg",), ("m^2/kg",), (0.02,), ((0.0, 2.0),), "once_per_rev",
           "measurements around eclipse entry and exit (the shadow switches SRP off; a once-per-rev term does not)",
           "solar radiation pressure, cannonball with a smoothed conical shadow", accel=accel_srp),
    Effect("third_body_sun", "dynamics", ("gm_scale",), ("1",), (1.0,), ((0.0, 2.0),), "twice_per_rev",
           "a longer arc (the Sun's direction is fixed over a day, the Moon's moves 13 deg/day)",
           "solar point-mass tidal acceleration", accel=accel_third_body_sun),
    Effect("third_body_moon", "dynamics", ("gm_scale",), ("1",), (1.0,), ((0.0, 2.0),), "twice_per_rev",
           "a longer arc (the Moon's direction moves 13 deg/day, the Sun's 1 deg/day)",
           "lunar point-mass tidal acceleration", accel=accel_third_body_moon),
    Effect("gravity_harmonics", "dynamics", ("scale",), ("1",), (1.0,), ((0.0, 2.0),), "gravity",
           "a second orbit geometry (other ground track) or a longer arc",
           "JGM-3 terms above the model's degree", accel=accel_gravity_harmonics),
    Effect("drag_variation", "dynamics", ("trend", "diurnal_cos", "diurnal_sin"), ("1", "1", "1"), (0.2, 0.2, 0.2),
           ((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0)), "drag",
           "a longer coast (density changes with time) or measurements spanning day and night sides",
           "density varying over the arc and with the day/night bulge", accel=accel_drag_variation),
    Effect("thrust_misalignment_radial", "dynamics", ("pitch_deg",), ("deg",), (2.0,), ((-30.0, 30.0),), "thrust_inplane",
           "a firing at another orbital phase or a longer firing (radial thrust oscillates, along-track drifts)",
           "thrust pointing error toward radial", accel=accel_thrust_misalignment_radial, signature="firing", linear=False),
    Effect("thrust_misalignment_crosstrack", "dynamics", ("yaw_deg",), ("deg",), (2.0,), ((-30.0, 30.0),), "out_of_plane",
           "cross-track measurements during and right after the firing (only the thrust acts out of plane then)",
           "thrust pointing error toward the orbit normal", accel=accel_thrust_misalignment_crosstrack, signature="firing", linear=False),
    Effect("thrust_timing_offset", "dynamics", ("start_shift_s", "end_shift_s"), ("s", "s"), (30.0, 30.0),
           ((-3600.0, 3600.0), (-3600.0, 3600.0)), "thrust_timing",
           "dense measurements around the thrust switches",
           "firing started/ended at another time than planned (switch times shifted, smoothed over 20 s)",
           accel=accel_thrust_timing_offset, signature="firing", linear=False),
    Effect("thrust_drift", "dynamics", ("drift_frac",), ("1",), (0.05,), ((-0.5, 0.5),), "thrust_profile",
           "several firings or a longer one (mass depletion curves as 1/(1 - q t), drift is linear)",
           "thrust changing linearly over each segment", accel=accel_thrust_drift, signature="firing"),
    Effect("mass_depletion", "dynamics", ("mdot_over_m0_per_h",), ("1/h",), (0.005,), ((0.0, 0.05),), "thrust_profile",
           "several firings or a longer one (mass depletion curves as 1/(1 - q t), drift is linear)",
           "thrust rising as propellant is used, a_k m0/(m0 - mdot t)", accel=accel_mass_depletion, signature="firing", linear=False),
    Effect("measurement_bias", "measurement", ("bias_x_m", "bias_y_m", "bias_z_m"), ("m",) * 3, (1.0, 1.0, 1.0),
           ((-50.0, 50.0), (-50.0, 50.0), (-50.0, 50.0)), "measurement",
           "a second, independent tracking source",
           "constant inertial offset of the measured positions", measure=measure_bias),
    Effect("empirical_1cpr", "dynamics", ("cos_r_um_s2", "sin_r_um_s2", "cos_s_um_s2", "sin_s_um_s2",
                                          "cos_w_um_s2", "sin_w_um_s2"), ("um/s^2",) * 6, (0.2,) * 6, ((-20.0, 20.0),) * 6,
           "once_per_rev", "measurements in eclipse (a physical SRP switches off there, 1-cpr terms do not)",
           "once-per-rev empirical accelerations in R, S, W (unexplained)", accel=accel_empirical_1cpr,
           reported_as="unexplained"),
]

EFFECTS: dict[str, Effect] = {e.name: e for e in _LIST}
EFFECT_NAMES: tuple[str, ...] = tuple(EFFECTS)
DYNAMICS_EFFECTS: tuple[str, ...] = tuple(n for n, e in EFFECTS.items() if e.kind == "dynamics")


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
