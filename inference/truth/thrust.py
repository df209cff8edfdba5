"""The truth's thrust as brahe control inputs, and the brahe propagation restarted at every
thrust switch.

The thrust along each segment's planned direction (Eq. 11 of seed 000 and its extension,
:func:`oed.frames.thrust_direction_rsw`) with the perturbations of
:class:`inference.truth.forces.ForceToggles` is :func:`thrust_control`.  brahe's adaptive
integrators evaluate a ``control_input`` at the stages of each step; a thrust switched by time
inside one propagator is wrong on the step that ends on a switch (the stages at the step's end
see the next thrust state), which put 0.56 m (firing from the epoch for 8 h), 7.9 m (a 4-8 h
firing) and 9.4 m (three 2 h segments) of error into the truth at 16 h (seed 000's orbit, the
whole force model, RKF78 at abs 1e-10 / rel 1e-13; issue 14).
:func:`propagate_piecewise` therefore runs one propagator per interval between switches,
restarted from the state at the switch, each with the constant thrust state of
:meth:`ThrustControl.control_input`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from inference.dynamics.atmosphere import current_space_weather
from inference.truth.forces import ForceToggles, default_propagation_config
from inference.truth.density_variation import density_variation_drag
from inference.truth.storm import storm_drag
from oed.constants import UM_S2
from oed.frames import rsw_to_inertial, thrust_direction_rsw

__all__ = ["ThrustControl", "thrust_control", "PiecewiseTrajectory", "propagate_piecewise"]


@dataclass(frozen=True)
class ThrustControl:
    """The truth's thrust (:func:`thrust_control`) cut at its switches: one constant thrust
    state per interval between ``switches_s`` (:func:`propagate_piecewise` runs one brahe
    propagator per interval).

    Attributes:
        switches_s: sorted flown segment boundaries, s since the epoch.
    """

    switches_s: tuple
    segments: tuple  # (start_s, end_s, accel_m_s2, fired_before_s, u_rsw) of each firing segment
    drift_frac: float
    mass_depletion_per_s: float
    extra_rsw_m_s2: np.ndarray
    bodies: tuple  # (brahe accel_third_body_* function, extra GM fraction)
    epoch: Any
    storm: Any = None  # extra drag, f(t since the epoch, x, p): a storm (inference.truth.storm.storm_drag)
    # and/or a density variation (inference.truth.density_variation.density_variation_drag)

    def control_input(self, start_s: float, end_s: float):
        """brahe's ``control_input`` for a propagator that starts at ``start_s`` and stops at
        ``end_s`` (no switch between them).

        Args:
            start_s, end_s: the interval, s since the epoch.

        Returns:
            ``control(t, x, p) -> (6,)`` (t in s since ``start_s``; zeros for position, the
            acceleration in m/s^2 for velocity), or ``None`` when nothing acts on the interval.

        Raises:
            ValueError: a switch lies inside the interval.
        """
        inside = [s for s in self.switches_s if start_s < s < end_s]
        if not start_s < end_s or inside:
            raise ValueError(f"control_input: expected an interval start_s < end_s without a thrust switch inside, got "
                             f"[{start_s:g}, {end_s:g}] s with switches at {', '.join(f'{s:g}' for s in inside)} s")
        mid = 0.5 * (start_s + end_s)  # the first segment on at the midpoint is on over the whole interval
        seg = next((s for s in self.segments if s[0] <= mid < s[1]), None)
        has_extra = bool(np.any(self.extra_rsw_m_s2 != 0.0))
        if seg is None and not has_extra and not self.bodies and self.storm is None:
            return None
        drift, q_mass, extra, bodies, epoch, storm = (self.drift_frac, self.mass_depletion_per_s, self.extra_rsw_m_s2,
                                                      self.bodies, self.epoch, self.storm)

        def control(t, x, p):
            t_abs = start_s + float(t)
            out = np.zeros(6)
            for fn, k in bodies:
                out[3:] += k * np.asarray(fn(epoch + t_abs, np.asarray(x[:3], dtype=float)), dtype=float)
            if storm is not None:
                out[3:] += storm(t_abs, x, p)
            if seg is None:
                if has_extra:
                    out[3:] += rsw_to_inertial(x[:3], x[3:6], extra)
                return out
            a, b, mag, f0, u = seg
            if drift:
                mag *= 1.0 + drift * ((t_abs - a) / (b - a) - 0.5)
            if q_mass:
                mag /= 1.0 - q_mass * (f0 + t_abs - a)
            out[3:] += rsw_to_inertial(x[:3], x[3:6], mag * u + extra)
            return out

        return control


def thrust_control(segments_s: np.ndarray, accel_m_s2: np.ndarray, forces: ForceToggles, epoch=None,
                   pitch_deg=None, yaw_deg=None) -> ThrustControl:
    """The thrust (Eq. 11 of seed 000 along each segment's planned direction, plus the
    misalignment, timing, drift, depletion and constant RSW terms of ``forces``) as brahe
    ``control_input`` functions between its switches.

    Args:
        segments_s: ``(k, 2)`` planned thrust-on intervals, s since the epoch.
        accel_m_s2: ``(k,)`` acceleration per segment, m/s^2.
        pitch_deg, yaw_deg: ``(k,)`` planned thrust direction of each segment
            (``maneuver.thrust_pitch_deg`` / ``thrust_yaw_deg``), deg; default along-track.
            The flown direction is :func:`oed.frames.thrust_direction_rsw` of the planned
            angles plus ``forces.thrust_pitch_deg`` / ``thrust_yaw_deg``.
        forces: the toggles (offsets, pitch/yaw, drift, depletion, extra RSW acceleration,
            third-body scales).
        epoch: brahe ``Epoch`` of t = 0; needed for the third-body scales and a storm.

    Returns:
        :class:`ThrustControl`.
    """
    # flown segments (thrust timing offsets applied) and the firing time before each
    flown = [(float(a) + forces.thrust_start_offset_s, float(b) + forces.thrust_end_offset_s) for a, b in segments_s]
    fired_before = np.concatenate([[0.0], np.cumsum([b - a for a, b in flown])[:-1]])
    k = len(flown)
    pitch = np.zeros(k) if pitch_deg is None else np.asarray(pitch_deg, dtype=float).reshape(-1)
    yaw = np.zeros(k) if yaw_deg is None else np.asarray(yaw_deg, dtype=float).reshape(-1)
    if pitch.size != k or yaw.size != k:
        raise ValueError(f"pitch_deg, yaw_deg: expected {k} angles each (one per segment), got {pitch.size}, "
                         f"{yaw.size}")
    # flown thrust direction of each segment in (R, S, W) components
    u_rsw = thrust_direction_rsw(pitch + forces.thrust_pitch_deg, yaw + forces.thrust_yaw_deg)
    seg = tuple((a, b, float(acc), float(f0), u) for (a, b), acc, f0, u in zip(flown, accel_m_s2, fired_before, u_rsw)
                if acc != 0.0)
    bodies = []
    if epoch is not None:
        import brahe as bh

        if forces.sun and forces.sun_gm_scale != 1.0:
            bodies.append((bh.accel_third_body_sun, forces.sun_gm_scale - 1.0))
        if forces.moon and forces.moon_gm_scale != 1.0:
            bodies.append((bh.accel_third_body_moon, forces.moon_gm_scale - 1.0))
    return ThrustControl(switches_s=tuple(sorted({v for a, b, *_ in seg for v in (a, b)})), segments=seg,
                         drift_frac=float(forces.thrust_drift_frac),
                         mass_depletion_per_s=float(forces.thrust_mass_depletion_per_h) / 3600.0,
                         extra_rsw_m_s2=np.asarray(forces.extra_acceleration_rsw_um_s2, dtype=float) * UM_S2,
                         bodies=tuple(bodies), epoch=epoch,
                         storm=_sum_drag(storm_drag(forces, epoch, current_space_weather()),
                                         density_variation_drag(forces, epoch)))


def _sum_drag(*terms):
    """One extra-drag term from several (``None``: absent)."""
    terms = [f for f in terms if f is not None]
    if len(terms) <= 1:
        return terms[0] if terms else None
    return lambda t, x, p: sum(f(t, x, p) for f in terms)


class PiecewiseTrajectory:
    """A brahe trajectory made of one propagator per interval between thrust switches
    (:func:`propagate_piecewise`).

    Attributes:
        bounds_s: ``0 = b_0 < b_1 < ... < b_n = t_end``, the interval bounds (the switches
            inside the arc and its end), s since the epoch.
        stop_states: stop time (s) -> (6,) GCRF state (m, m/s) where an integrator stopped
            (t = 0, every stop, every switch).
    """

    def __init__(self, epoch, bounds_s: list, propagators: list, stop_states: dict):
        self._epoch, self.bounds_s, self._propagators, self.stop_states = epoch, bounds_s, propagators, stop_states

    def state(self, t_s: float) -> np.ndarray:
        """The GCRF state at ``t_s``: an integrator output at a stop, else brahe's interpolant
        of the propagator of the interval holding ``t_s`` (never across a switch).

        Args:
            t_s: s since the epoch, in [0, t_end].

        Returns:
            (6,) position (m) and velocity (m/s).
        """
        t = float(t_s)
        if t in self.stop_states:
            return self.stop_states[t].copy()
        if not 0.0 < t < self.bounds_s[-1]:
            raise ValueError(f"t_s: expected a time in [0, {self.bounds_s[-1]:g}] s (the propagated arc), got {t:g} s")
        i = int(np.searchsorted(self.bounds_s, t)) - 1
        return np.asarray(self._propagators[i].state(self._epoch + t), dtype=float)[:6]


def propagate_piecewise(epoch, x0, force_config, params, stops_s, thrust: ThrustControl | None = None,
                        propagation_config=None) -> PiecewiseTrajectory:
    """Propagate with brahe from ``x0`` at ``epoch``, stopping at every time of ``stops_s``
    and restarting a new propagator (from the state at the switch) at every thrust switch,
    so that no integration step straddles a switch.

    Args:
        epoch: brahe ``Epoch`` of t = 0.
        x0: (6,) GCRF state at t = 0 (m, m/s).
        force_config: ``brahe.ForceModelConfig``.
        params: the propagator parameters (``[mass, drag area, Cd, srp area, Cr]``).
        stops_s: times to stop at, s since the epoch (those <= 0 are ignored); the last is the
            end of the arc.
        thrust: the control inputs (:func:`thrust_control`); ``None``: no control.
        propagation_config: ``brahe.NumericalPropagationConfig``; default
            :func:`inference.truth.forces.default_propagation_config`.

    Returns:
        :class:`PiecewiseTrajectory`.
    """
    import brahe as bh

    stops = sorted({float(t) for t in np.asarray(stops_s, dtype=float).reshape(-1) if t > 0.0})
    if not stops:
        raise ValueError("stops_s: expected at least one time after the epoch (the end of the arc)")
    t_end = stops[-1]
    switches = [] if thrust is None else [s for s in thrust.switches_s if 0.0 < s < t_end]
    bounds = [0.0, *switches, t_end]
    pconf = default_propagation_config() if propagation_config is None else propagation_config
    x = np.asarray(x0, dtype=float).reshape(6).copy()
    states, propagators = {0.0: x}, []
    for a, b in zip(bounds[:-1], bounds[1:]):
        control = None if thrust is None else thrust.control_input(a, b)
        kwargs = {} if control is None else {"control_input": control}
        prop = bh.NumericalOrbitPropagator(epoch + a, states[a], pconf, force_config, params, **kwargs)
        for s in [s for s in stops if a < s < b] + [b]:
            prop.propagate_to(epoch + s)
            states[s] = np.asarray(prop.current_state(), dtype=float)[:6]
        propagators.append(prop)
    return PiecewiseTrajectory(epoch, bounds, propagators, states)
