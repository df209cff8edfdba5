"""The truth's force model: which forces brahe applies (the thrust, as control inputs cut at
its switches, is :mod:`inference.truth.thrust`).

The stand-in for the GMAT model of seed 000, Section 4: JGM-3 gravity to degree/order 70,
NRLMSISE-00 drag with static space weather (F10.7 = F10.7a = 150, Kp = 3, Section 6),
cannonball solar radiation pressure with conical eclipses, Sun and Moon point masses
(brahe's low-precision analytic ephemerides: no network), and the thrust along each
segment's planned direction ``u = [cos y sin p, cos y cos p, sin y]`` in RSW
(:func:`oed.frames.thrust_direction_rsw`, the scenario's ``maneuver.thrust_pitch_deg`` /
``thrust_yaw_deg``; along-track, the unit vector S of Eq. 11 of seed 000, ``S = W x R`` of
:func:`oed.frames.rsw_basis` with h = r x v from the inertial state, when both are 0).

:class:`ForceToggles` switches each force off or perturbs it (SRP area-to-mass, thrust
misalignment, timing, drift and mass depletion, a constant RSW acceleration, a stronger
third body, a measurement bias) so that tests and studies can hide or add effects.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from inference.truth.density_variation import check_density_variation
from inference.truth.storm import check_storm

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = [
    "ForceToggles",
    "default_propagation_config",
    "force_model_config",
    "drag_accelerations",
]

_DRAG_MODELS = ("nrlmsise00", "harris_priester")
_ECLIPSE_MODELS = ("conical", "cylindrical", "none")


@dataclass(frozen=True)
class ForceToggles:
    """What the truth propagator includes.  Defaults are seed 000's high-fidelity model.

    Attributes:
        gravity_degree: JGM-3 spherical-harmonic degree (and order unless ``gravity_order``);
            0 or 1 means point-mass gravity.
        gravity_order: order, default = degree.
        drag: atmospheric drag on/off.
        drag_model: ``"nrlmsise00"`` (static space weather) or ``"harris_priester"``.
        drag_scale: multiplies Cd (1 = the scenario's spacecraft).
        srp: cannonball solar radiation pressure with eclipses on/off.
        eclipse: ``"conical"``, ``"cylindrical"`` or ``"none"``.
        extra_srp_area_to_mass_m2_kg: added to the SRP area-to-mass ratio (m^2/kg), e.g. an
            unmodelled solar panel; applies even when ``srp`` is off.
        sun, moon: third-body point masses (low-precision ephemerides).
        relativity: brahe's relativistic correction.
        thrust: the scenario's thrust on/off.
        thrust_scale: multiplies every segment's acceleration.
        thrust_pitch_deg: constant in-plane misalignment, added to every segment's planned
            pitch (rotating the thrust further toward radial, deg).
        thrust_yaw_deg: constant out-of-plane misalignment, added to every segment's
            planned yaw (toward the orbit normal, deg).
        extra_acceleration_rsw_um_s2: constant (radial R, along-track S, cross-track W)
            acceleration over the whole arc, um/s^2 (an unmodelled force).
        thrust_start_offset_s, thrust_end_offset_s: every segment starts / ends this much
            later than planned (s; negative = earlier): a thrust timing error.
        thrust_drift_frac: the thrust changes linearly over each segment,
            ``a_k (1 + d (tau - 1/2))`` with tau the elapsed fraction of the (flown)
            segment (a_k stays the segment mean).
        thrust_mass_depletion_per_h: propellant use, ``a_k / (1 - q t_f)`` with q = mdot/m0
            (1/h) and t_f the cumulative firing time (a_k is the initial acceleration).
        measurement_bias_m: constant (x, y, z) GCRF offset added to every measured
            position, m (a measurement-model error; the states are unaffected).
        sun_gm_scale, moon_gm_scale: multiply the Sun's / Moon's tidal acceleration when
            ``sun`` / ``moon`` is on (a test device to hide a stronger third body; the
            extra ``(scale - 1)`` part is brahe's low-precision ``accel_third_body_*``
            applied through the control input).
        storm_kp, storm_window_s: a geomagnetic storm: NRLMSISE-00 drag at Kp ``storm_kp``
            over ``storm_window_s`` = (start, end) s (:mod:`inference.truth.storm`; ``None``: none).
        drag_density_variation, drag_variation_duration_s: the NRLMSISE-00 density times
            ``1 + f`` with f the model's ``drag_variation`` shape, (trend, diurnal_cos,
            diurnal_sin) over an arc of ``drag_variation_duration_s``
            (:mod:`inference.truth.density_variation`; a test device like the GM scales).
    """

    gravity_degree: int = 70
    gravity_order: int | None = None
    drag: bool = True
    drag_model: str = "nrlmsise00"
    drag_scale: float = 1.0
    srp: bool = True
    eclipse: str = "conical"
    extra_srp_area_to_mass_m2_kg: float = 0.0
    sun: bool = True
    moon: bool = True
    relativity: bool = False
    thrust: bool = True
    thrust_scale: float = 1.0
    thrust_pitch_deg: float = 0.0
    thrust_yaw_deg: float = 0.0
    extra_acceleration_rsw_um_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thrust_start_offset_s: float = 0.0
    thrust_end_offset_s: float = 0.0
    thrust_drift_frac: float = 0.0
    thrust_mass_depletion_per_h: float = 0.0
    measurement_bias_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sun_gm_scale: float = 1.0
    moon_gm_scale: float = 1.0
    storm_kp: float | None = None
    storm_window_s: tuple[float, float] = (0.0, 0.0)
    drag_density_variation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drag_variation_duration_s: float = 0.0

    def __post_init__(self):
        if self.gravity_degree < 0 or self.gravity_degree > 70:
            raise ValueError(f"gravity_degree: JGM-3 has degrees 0..70, got {self.gravity_degree}")
        order = self.order
        if order < 0 or order > self.gravity_degree:
            raise ValueError(f"gravity_order: expected 0..{self.gravity_degree}, got {order}")
        if self.drag_model not in _DRAG_MODELS:
            raise ValueError(f"drag_model: expected one of {', '.join(_DRAG_MODELS)}, got {self.drag_model!r}")
        if self.eclipse not in _ECLIPSE_MODELS:
            raise ValueError(f"eclipse: expected 'conical', 'cylindrical' or 'none', got {self.eclipse!r}")
        if self.drag_scale < 0 or self.extra_srp_area_to_mass_m2_kg < 0:
            raise ValueError("drag_scale and extra_srp_area_to_mass_m2_kg must be non-negative")
        if len(self.extra_acceleration_rsw_um_s2) != 3:
            raise ValueError("extra_acceleration_rsw_um_s2: expected 3 numbers (R, S, W), um/s^2")
        if len(self.measurement_bias_m) != 3:
            raise ValueError("measurement_bias_m: expected 3 numbers (x, y, z), m")
        if not -1.0 < self.thrust_drift_frac * 0.5 < 1.0:
            raise ValueError(f"thrust_drift_frac: expected |d| < 2, got {self.thrust_drift_frac:g}")
        if self.thrust_mass_depletion_per_h < 0:
            raise ValueError(f"thrust_mass_depletion_per_h: expected >= 0, got {self.thrust_mass_depletion_per_h:g}")
        check_storm(self.storm_kp, self.storm_window_s)
        check_density_variation(self.drag_density_variation, self.drag_variation_duration_s)

    @property
    def order(self) -> int:
        """The gravity order used (``gravity_order``, default the degree)."""
        return self.gravity_degree if self.gravity_order is None else self.gravity_order

    @classmethod
    def from_scenario(cls, scenario: "Scenario", **changes) -> "ForceToggles":
        """The scenario's ``[truth]`` settings (degree, drag, srp, third bodies), then ``changes``.

        Args:
            scenario: the scenario.
            **changes: fields of :class:`ForceToggles` to set on top.

        Returns:
            The toggles.
        """
        t = scenario.truth
        base = cls(
            gravity_degree=t.gravity_degree,
            drag=t.drag,
            srp=t.srp,
            sun="sun" in t.third_body,
            moon="moon" in t.third_body,
        )
        return dataclasses.replace(base, **changes)

    def replace(self, **changes) -> "ForceToggles":
        """A copy with the given fields replaced."""
        return dataclasses.replace(self, **changes)


def default_propagation_config():
    """The truth integrator: RKF78 with abs_tol 1e-11, rel_tol 1e-14.

    Measured with brahe 1.8 on this machine over 16 h of seed 000's orbit (thrust switches
    handled by :func:`inference.truth.thrust.propagate_piecewise`): against an independent
    SciPy DOP853 integration (rtol 1e-12) of point-mass + J2 + the along-track thrust of
    Eq. 11 with switches inside the arc, 1.4 mm (abs 1e-10 / rel 1e-13: 10 mm, abs 1e-12 /
    rel 1e-15: 0.2 mm); with the whole force model, the SRP eclipse transitions dominate:
    2.8 cm from abs 1e-12 / rel 1e-15 (abs 1e-10 / rel 1e-13: 17 cm), 1 mm with SRP off.
    It costs ~25 % more than abs 1e-10 / rel 1e-13 (5.2 s against 4.3 s for
    ``seed000-example``, CPU).  Not the default DP54: at its default tolerances (abs 1e-8,
    rel 1e-10) brahe's DP54 applies a ``control_input`` acceleration ~9 % too strongly (a
    constant acceleration over 2 h displaces the orbit by 1.09x the correct amount; RK4,
    RKF45, RKF78, RKN1210 and DP54 at tight tolerances give 1.000).  Not RKN1210 with drag: it
    disagrees by ~3 m over 16 h with drag on.

    Returns:
        ``brahe.NumericalPropagationConfig``.
    """
    import brahe as bh

    return (
        bh.NumericalPropagationConfig.with_method(bh.IntegrationMethod.RKF78).with_abs_tol(1e-11).with_rel_tol(1e-14)
    )


def spacecraft_parameters(spacecraft, forces: ForceToggles) -> np.ndarray:
    """The propagator parameters ``[mass_kg, drag_area_m2, Cd, srp_area_m2, Cr]`` of a
    spacecraft under ``forces``: Cd scaled by ``drag_scale``; the SRP area zero when SRP is
    off, plus ``extra_srp_area_to_mass_m2_kg`` times the mass (a hidden SRP excess).

    Args:
        spacecraft: :class:`oed.scenario.Spacecraft`.
        forces: the toggles.

    Returns:
        (5,) array in the order :func:`force_model_config` expects.
    """
    sc = spacecraft
    srp_area = (sc.srp_area_m2 if forces.srp else 0.0) + forces.extra_srp_area_to_mass_m2_kg * sc.mass_kg
    return np.array([sc.mass_kg, sc.drag_area_m2, sc.cd * forces.drag_scale, srp_area, sc.cr], dtype=float)


def force_model_config(forces: ForceToggles, params: np.ndarray):
    """brahe's force model for ``forces``.

    Args:
        forces: the toggles.
        params: the propagator parameters ``[mass_kg, drag_area_m2, Cd, srp_area_m2, Cr]``
            (the configuration points at indices 0..4); SRP is included when
            ``srp_area_m2 > 0``.

    Returns:
        ``brahe.ForceModelConfig``.
    """
    import brahe as bh

    P = bh.ParameterSource.parameter_index
    kw: dict[str, Any] = {"mass": P(0)}
    if forces.gravity_degree <= 1:
        kw["gravity"] = bh.GravityConfiguration.point_mass()
    else:
        kw["gravity"] = bh.GravityConfiguration(
            degree=forces.gravity_degree, order=forces.order, model_type=bh.GravityModelType.JGM3
        )
    if forces.drag and forces.drag_scale > 0:
        model = bh.AtmosphericModel.NRLMSISE00 if forces.drag_model == "nrlmsise00" else bh.AtmosphericModel.HARRIS_PRIESTER
        kw["drag"] = bh.DragConfiguration(model=model, area=P(1), cd=P(2))
    if params[3] > 0:
        eclipse = {"conical": bh.EclipseModel.CONICAL, "cylindrical": bh.EclipseModel.CYLINDRICAL, "none": bh.EclipseModel.NONE}[
            forces.eclipse
        ]
        kw["srp"] = bh.SolarRadiationPressureConfiguration(area=P(3), cr=P(4), eclipse_model=eclipse)
    bodies = []
    if forces.sun:
        bodies.append(bh.ThirdBodyConfiguration(bh.ThirdBody.SUN, ephemeris_source=bh.EphemerisSource.LowPrecision))
    if forces.moon:
        bodies.append(bh.ThirdBodyConfiguration(bh.ThirdBody.MOON, ephemeris_source=bh.EphemerisSource.LowPrecision))
    if bodies:
        kw["third_body"] = bodies
    if forces.relativity:
        kw["relativity"] = True
    return bh.ForceModelConfig(**kw)


def drag_accelerations(epoch, times_s: np.ndarray, states: np.ndarray, mass_kg: float, area_m2: float, cd: float,
                       model: str) -> np.ndarray:
    """The drag acceleration the truth model applies at given states.

    ``a_drag = -0.5 rho Cd A/m |v_rel| v_rel`` with v_rel the velocity relative to the
    rotating atmosphere (``brahe.accel_drag`` with the ECI->ECEF rotation) and rho from
    NRLMSISE-00 (``brahe.density_nrlmsise00``) or Harris-Priester.

    Args:
        epoch: brahe ``Epoch`` of t = 0.
        times_s: ``(n,)`` s since the epoch.
        states: ``(n, 6)`` GCRF states (m, m/s).
        mass_kg, area_m2, cd: spacecraft mass, drag area and coefficient.
        model: ``"nrlmsise00"`` or ``"harris_priester"``.

    Returns:
        ``(n, 3)`` GCRF accelerations, m/s^2.
    """
    import brahe as bh

    out = np.empty((times_s.size, 3))
    for i, (t, x) in enumerate(zip(times_s, states)):
        e = epoch + float(t)
        R = bh.rotation_eci_to_ecef(e)
        if model == "nrlmsise00":
            rho = bh.density_nrlmsise00(e, R @ x[:3])
        else:
            r_sun = bh.sun_position(e)
            rho = bh.density_harris_priester(x[:3], r_sun)
        out[i] = bh.accel_drag(x, rho, mass_kg, area_m2, cd, R)
    return out
