"""The acceleration terms of the Eq. 9 dynamics (seed 000): one registry, one signature.

Seed 000 writes the low-fidelity model in the Earth-fixed frame,

    a = g(r) + a_p u - a_d v_hat - 2 Omega x v - Omega x (Omega x r) + n(t)     (Eq. 9)

We integrate it in the inertial frame (GCRF, :mod:`oed.frames`), where the Coriolis and
centrifugal terms vanish, as the sum of registered terms (poliastro style: a term is a
plain function, its docstring carries its formula):

    accel(ctx: ForceContext, theta) -> 3x1 CasADi expression, m/s^2, inertial

``ctx`` holds the symbolic state at one Runge-Kutta stage (position, velocity, time, the
Earth-rotation factors, the RSW basis, the Sun and Moon, ...) and ``theta`` the term's own
parameters in the units of their names.  The base terms (:data:`BASE_FORCES`):

* ``gravity``, theta = (): ``M(t)^T g(M(t) r)``, JGM-3 to degree/order N through the
  constant-rate rotation ``M(t) = A R3(omega t) B (I + t[q]x)``
  (:class:`oed.frames.EarthRotation`); the point mass + J2 at the stage, the other terms
  as the integrator supplies them (``ctx.gravity_rest_m_s2``, see
  :mod:`inference.dynamics.step`);
* ``drag``, theta = [a_d (um/s^2)]: ``-a_d (rho / rho_ref) v_rel/|v_rel|``, ``v_rel = v -
  omega_E x r``, rho exponential in altitude (:mod:`inference.dynamics.atmosphere`; constant
  for ``inference.drag_density = "constant"``)
  (the atmosphere co-rotates, seed 000 Section 4);
* ``thrust``, theta = [a_1..a_n (um/s^2)]: ``sum_k on_k a_k u_k``, ``u_k = u_R R_hat +
  u_S S_hat + u_W W_hat`` the planned direction of segment k
  (:func:`oed.frames.thrust_direction_rsw`; ``u_k = S_hat = h_hat x r_hat``, ``h = r x v``,
  for along-track thrust, seed 000 Eq. 11; known on/off times);
* ``process_noise``, theta = [n_R, n_S, n_W] (um/s^2): ``[R_hat S_hat W_hat] n_rsw``, the
  noise n(t) of Eq. 9 given in RSW (seed 000 Section 5).

The candidate effects of :mod:`inference.dynamics.effects` (SRP, third bodies, thrust
pointing and timing, ...) have the same signature and join :data:`FORCES` under their
registry names; the step sums the terms that are switched on
(:func:`active_forces`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import casadi as ca

from inference.dynamics.atmosphere import DRAG_SHAPE_SIZE, density_ratio_sx
from inference.dynamics.effects import DYNAMICS_EFFECTS, get_effect
from inference.dynamics.ephemerides import moon_position_sx, sun_position_sx
from inference.dynamics.gravity import sh_acceleration_sx
from oed.constants import OMEGA_EARTH_RAD_S, UM_S2
from oed.frames import rsw_basis_sx, to_ecef_sx, to_eci_sx

__all__ = [
    "FRAME_SIZE",
    "CONSTANTS_SIZE",
    "split_constants",
    "frame_factors",
    "accel_gravity_eci",
    "ForceContext",
    "accel_gravity",
    "accel_drag",
    "accel_thrust",
    "accel_process_noise",
    "Force",
    "BASE_FORCES",
    "FORCES",
    "active_forces",
]

FRAME_SIZE = 21
"""Length of :attr:`oed.frames.EarthRotation.frame_vector`."""

CONSTANTS_SIZE = FRAME_SIZE + DRAG_SHAPE_SIZE
"""Length of the step's ``frame`` input: the Earth-rotation factors, then the drag-density
shape ``[h_ref (m), 1/H (1/m), 2/T, w, phi_0, c..]`` (:func:`inference.dynamics.atmosphere.drag_shape`)."""


def split_constants(frame):
    """The step's ``frame`` input as ``(Earth-rotation factors, drag shape)``."""
    return frame[0:FRAME_SIZE], frame[FRAME_SIZE:CONSTANTS_SIZE]


def frame_factors(frame):
    """Split ``[A (row-major 9), B (row-major 9), q (3)]`` into ``(A, B, q)``: 3x3, 3x3, 3-vector."""
    A = ca.reshape(frame[0:9], 3, 3).T
    B = ca.reshape(frame[9:18], 3, 3).T
    return A, B, frame[18:21]


def accel_gravity_eci(r, t, frame, degree: int, part: str = "all", min_degree: int = 0):
    """Gravity ``M(t)^T g(M(t) r)`` in the inertial frame (m/s^2); the ``g`` of Eq. 9.

    Args:
        r: inertial position (m), 3-vector expression.
        t: time since the scenario epoch (s).
        frame: ``(A, B, q)`` of :func:`frame_factors`.
        degree: truncation degree = order N.
        part: ``"all"``, ``"central_j2"`` or ``"rest"`` (see :mod:`inference.dynamics.gravity`).
        min_degree: keep only the terms of degree >= ``min_degree``.
    """
    A, B, q = frame
    r_ecef = to_ecef_sx(A, t, B, q, r, OMEGA_EARTH_RAD_S)
    return to_eci_sx(A, t, B, q, sh_acceleration_sx(r_ecef, degree, part, min_degree), OMEGA_EARTH_RAD_S)


@dataclass
class ForceContext:
    """Symbolic state at one Runge-Kutta stage, shared by every term.

    Attributes:
        r, v: inertial position (m) and velocity (m/s).
        t_s: time since the scenario epoch (s).
        frame: Earth-rotation factors ``(A, B, q)`` (:func:`frame_factors`).
        degree: gravity truncation degree N of the model.
        gravity_rest_m_s2: the degree-3..N part of the field (and C21, S21, C22, S22) at
            this stage as the integrator holds it, or ``None``: evaluate the full field here.
        harmonics_m_s2: the degree N+1..M part (the ``gravity_harmonics`` candidate).
        thrust_on: (n_segments) 1 where a thrust segment is on over the step, else 0.
        thrust_frame: ``(9, n_segments)``, column k = RSW ``[u_k, du_k/dp, du_k/dy]`` of
            segment k (:func:`oed.frames.thrust_frame_rsw`); the ensemble step, which has
            no segments, passes its step's thrust vector as ``u`` of one unit segment.
        drag_um_s2: the base model's drag magnitude a_d (um/s^2).
        drag_shape: ``[h_ref (m), 1/H (1/m), 2/T, w, phi_0, c..]`` of the drag density
            (:mod:`inference.dynamics.atmosphere`; ``1/H = 0``: constant, seed 000 Eq. 9).
        segment_accel_um_s2: (n_segments) the base model's thrust magnitudes a_k (um/s^2).
        segment_fraction: elapsed fraction tau in [0, 1] of the active thrust segment.
        firing_time_s: cumulative firing time since the first segment started (s).
        since_start_s, since_end_s: (n_segments) time since each segment's planned start
            / end (negative before), s.
        T_tt_centuries: TT Julian centuries since J2000 at this stage.
        duration_s: arc length T (s, for normalised time trends).

    Derived (computed on first use): ``R, S, W`` (RSW basis), ``omega_eci``, ``r_sun``,
    ``r_moon`` (m), ``thrust_eci_m_s2`` (the base thrust vector, m/s^2) and
    ``drag_m_s2`` (the base drag vector, m/s^2); :meth:`thrust_rsw_um_s2` and
    :meth:`rsw_m_s2` combine per-segment weights with the thrust frame.
    """

    r: object
    v: object
    t_s: object = 0.0
    frame: tuple | None = None
    degree: int = 0
    gravity_rest_m_s2: object = None
    harmonics_m_s2: object = None
    thrust_on: object = 0.0
    thrust_frame: object = None
    drag_um_s2: object = 0.0
    drag_shape: object = (0.0, 0.0, 1.0) + (0.0,) * (DRAG_SHAPE_SIZE - 3)
    segment_accel_um_s2: object = 0.0
    segment_fraction: object = 0.0
    firing_time_s: object = 0.0
    since_start_s: object = 0.0
    since_end_s: object = 0.0
    T_tt_centuries: object = 0.0
    duration_s: object = 1.0

    @cached_property
    def _rsw(self):
        return rsw_basis_sx(self.r, self.v)

    @property
    def R(self):
        return self._rsw[0]

    @property
    def S(self):
        return self._rsw[1]

    @property
    def W(self):
        return self._rsw[2]

    @cached_property
    def omega_eci(self):
        """Earth's angular velocity in the inertial frame, ``OMEGA_EARTH B^T e_z`` (rad/s)."""
        return OMEGA_EARTH_RAD_S * self.frame[1][2, :].T

    @cached_property
    def r_sun(self):
        return sun_position_sx(self.T_tt_centuries)

    @cached_property
    def r_moon(self):
        return moon_position_sx(self.T_tt_centuries)

    def rsw_m_s2(self, c_um_s2):
        """The inertial vector ``UM_S2 (c_R R_hat + c_S S_hat + c_W W_hat)`` (m/s^2) of RSW
        components ``c`` (um/s^2)."""
        return UM_S2 * (c_um_s2[0] * self.R + c_um_s2[1] * self.S + c_um_s2[2] * self.W)

    def thrust_rsw_um_s2(self, weights_um_s2, row: int = 0):
        """``sum_k w_k f_k`` (RSW, um/s^2) with ``f_k`` row ``row`` of segment k's thrust
        frame (0: the direction u_k, 1: du_k/dp, 2: du_k/dy)."""
        return ca.mtimes(self.thrust_frame[3 * row:3 * row + 3, :], weights_um_s2)

    @cached_property
    def thrust_eci_m_s2(self):
        return accel_thrust(self, self.segment_accel_um_s2)

    @cached_property
    def drag_m_s2(self):
        return accel_drag(self, [self.drag_um_s2])


def accel_gravity(ctx: ForceContext, theta=()):
    """``M(t)^T g(M(t) r)``, JGM-3 to degree N (Eq. 9's ``g``): the point mass + J2 at the
    stage plus ``ctx.gravity_rest_m_s2`` (the full field when that is ``None``)."""
    if ctx.gravity_rest_m_s2 is None:
        return accel_gravity_eci(ctx.r, ctx.t_s, ctx.frame, ctx.degree, "all")
    return accel_gravity_eci(ctx.r, ctx.t_s, ctx.frame, ctx.degree, "central_j2") + ctx.gravity_rest_m_s2


def accel_drag(ctx: ForceContext, theta):
    """Drag ``-a_d (rho(r) / rho_ref) v_rel/|v_rel|``, ``v_rel = v - omega_E x r`` (Eq. 9 of
    seed 000 with the density shape of :func:`inference.dynamics.atmosphere.density_ratio_sx`
    (its harmonics in the argument of latitude of the state ``(r, v)``),
    exponential in the ellipsoid altitude; constant magnitude when ``1/H = 0``);
    theta = [a_d (um/s^2)]."""
    v_rel = ctx.v - ca.cross(ctx.omega_eci, ctx.r)
    ratio = density_ratio_sx(ctx.r, ctx.omega_eci / OMEGA_EARTH_RAD_S, ctx.drag_shape, ctx.t_s, ctx.v)
    return -(theta[0] * UM_S2) * ratio * v_rel / ca.norm_2(v_rel)


def accel_thrust(ctx: ForceContext, theta):
    """Thrust ``sum_k on_k a_k u_k`` along each segment's planned direction u_k (the RSW
    unit vector of ``ctx.thrust_frame``; ``S_hat`` along-track, seed 000 Eq. 11); theta =
    [a_1..a_n] (um/s^2), one per segment, ``on_k = ctx.thrust_on[k]``."""
    return ctx.rsw_m_s2(ctx.thrust_rsw_um_s2(theta * ctx.thrust_on))


def accel_process_noise(ctx: ForceContext, theta):
    """Process noise ``n(t)`` of Eq. 9 given in RSW, ``n_R R_hat + n_S S_hat + n_W W_hat``;
    theta = [n_R, n_S, n_W] (um/s^2)."""
    return ctx.rsw_m_s2(theta)


@dataclass(frozen=True)
class Force:
    """One registered term.

    Attributes:
        name: registry name (the candidate effects keep their :data:`effects.EFFECTS` names).
        accel: ``(ctx, theta) -> m/s^2``.
        theta: what ``theta`` holds, with units.
        candidate: a candidate effect of the discrepancy workflow (off unless switched on).
    """

    name: str
    accel: Callable
    theta: str
    candidate: bool = False


BASE_FORCES: tuple[Force, ...] = (
    Force("gravity", accel_gravity, "()"),
    Force("drag", accel_drag, "[a_d (um/s^2)]"),
    Force("thrust", accel_thrust, "[a_1..a_n (um/s^2)]"),
    Force("process_noise", accel_process_noise, "[n_R, n_S, n_W (um/s^2)]"),
)

FORCES: dict[str, Force] = {
    **{f.name: f for f in BASE_FORCES},
    **{n: Force(n, get_effect(n).accel, f"[{', '.join(get_effect(n).parameters)}]", candidate=True)
       for n in DYNAMICS_EFFECTS},
}


def active_forces(effects: bool) -> tuple[Force, ...]:
    """The terms the step sums: the base terms, and every candidate effect when ``effects``."""
    return tuple(f for f in FORCES.values() if effects or not f.candidate)
