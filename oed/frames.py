"""Reference frames of the low-fidelity dynamics: inertial <-> Earth-fixed rotation,
the local RSW (radial, along-track, cross-track) frame, epochs and initial states.

**Inertial frame.** The dynamics are integrated in brahe's ECI frame, the GCRF; brahe's
truth propagator integrates in the same frame, so states compare directly.

**Earth rotation model.** brahe's full IAU 2006/2000A rotation at the scenario epoch
``t0`` is ``M(t0) = W(t0) R3(ERA(t0)) Q(t0)`` (polar motion W, Earth rotation angle,
bias-precession-nutation Q).  Over a scenario (hours) we hold W fixed, let the Earth
rotate at the constant rate ``OMEGA_EARTH`` about the CIP, and let Q drift at a constant
rate (precession-nutation, 7.8e-12 rad/s in 2022, fitted over one day from brahe):

    M(t) = A R3(OMEGA_EARTH t) B (I + t [q]x),   A = W(t0),  B = R3(ERA(t0)) Q(t0),
    q = vee(Q(t0 + 1 d) Q(t0)^T) / 1 d.

(``(I + t[q]x)`` is the first-order rotation by ``|q| t`` <= 1e-6 rad; its second-order
error is 1e-13.)  Measured on 2022-01-01 against ``brahe.rotation_eci_to_ecef(t0 + t)``
(:func:`rotation_model_error_rad`): with the Q drift the angle stays below 2.3e-8 rad over
16 h; without it (``q = 0``) it grows linearly to 4.5e-7 rad at 16 h, which moves a LEO
trajectory by 0.35 m (the tilted J2 axis); the simplest ``R3(OMEGA t) M(t0)`` (rotation
about the ITRF pole) is worse again, 2.6e-6 rad at 16 h.

**RSW.** ``R = r/|r|``, ``W = h/|h|`` with ``h = r x v`` (inertial), ``S = W x R``
(along-track, the thrust direction of seed 000 Eq. 11).  Other texts call this frame RTN
(radial, transverse, normal); this project names it RSW only.

**Thrust direction.**  A thrust pitched by ``p`` from along-track toward +R and yawed by
``y`` toward +W points along ``u = [cos y sin p, cos y cos p, sin y]`` (RSW,
:func:`thrust_direction_rsw`); ``p = y = 0`` is seed 000's along-track thrust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime

import casadi as ca
import numpy as np

from oed.constants import OMEGA_EARTH_RAD_S
from oed.results import plain

__all__ = [
    "RSW_AXES",
    "EarthRotation",
    "brahe_epoch",
    "brahe_with_eop",
    "inertial_to_rsw",
    "initial_state_eci",
    "rotation_model_error_rad",
    "rsw_basis",
    "rsw_basis_sx",
    "rsw_to_inertial",
    "thrust_direction_rsw",
    "thrust_frame_rsw",
    "to_ecef_sx",
    "to_eci_sx",
]

RSW_AXES = ("radial", "along-track", "cross-track")
"""The one name of each RSW axis in figures and on the terminal."""

_EOP_READY = False


def brahe_with_eop():
    """brahe with its Earth-orientation data initialised once (offline-safe)."""
    global _EOP_READY
    import brahe

    if not _EOP_READY:
        brahe.initialize_eop()
        _EOP_READY = True
    return brahe


def brahe_epoch(epoch: datetime):
    """brahe ``Epoch`` (UTC) from a timezone-aware Python ``datetime``.

    Args:
        epoch: the instant; naive datetimes are rejected (ambiguous time scale).

    Returns:
        ``brahe.Epoch`` in UTC with microsecond resolution.
    """
    if not isinstance(epoch, datetime):
        raise ValueError(f"epoch: expected a datetime, got {epoch!r}")
    if epoch.tzinfo is None:
        raise ValueError(f"epoch: expected a timezone-aware (UTC) datetime, got naive {epoch!r}")
    bh = brahe_with_eop()
    e = epoch.astimezone(UTC)
    return bh.Epoch(e.year, e.month, e.day, e.hour, e.minute, float(e.second),
                    float(e.microsecond) * 1e3, time_system=bh.UTC)


def _rz(theta):
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(np.shape(theta) + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = s
    out[..., 1, 0] = -s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


@dataclass(frozen=True)
class EarthRotation:
    """Constant-rate Earth rotation ``M(t) = A R3(omega t) B (I + t [q]x)`` (ECI -> ECEF).

    Attributes:
        A: polar-motion matrix W(t0), 3x3.
        B: ``R3(ERA(t0)) Q(t0)``, 3x3.
        q_rad_s: drift rate of the precession-nutation matrix, inertial (rad/s), (3,).
        omega_rad_s: rotation rate (rad/s), the IAU Earth-rotation-angle rate.
    """

    A: np.ndarray
    B: np.ndarray
    q_rad_s: np.ndarray = None  # type: ignore[assignment]
    omega_rad_s: float = OMEGA_EARTH_RAD_S

    def __post_init__(self):
        if self.q_rad_s is None:
            object.__setattr__(self, "q_rad_s", np.zeros(3))

    @classmethod
    def from_epoch(cls, epoch: datetime, drift: bool = True) -> EarthRotation:
        """The model anchored at ``epoch`` with brahe's full rotation there.

        Args:
            epoch: scenario epoch, timezone-aware datetime (UTC).
            drift: fit the precession-nutation drift ``q`` over one day (True) or
                hold Q fixed (False).

        Returns:
            The :class:`EarthRotation`.
        """
        bh = brahe_with_eop()
        e = brahe_epoch(epoch)
        A = np.array(bh.polar_motion(e), dtype=float)
        Q0 = np.array(bh.bias_precession_nutation(e), dtype=float)
        B = np.array(bh.earth_rotation(e), dtype=float) @ Q0
        q = np.zeros(3)
        if drift:
            E = Q0.T @ np.array(bh.bias_precession_nutation(e + 86400.0), dtype=float)
            q = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]]) / 86400.0
        return cls(A, B, q)

    @property
    def frame_vector(self) -> np.ndarray:
        """``[A.ravel(), B.ravel(), q]`` (21,): the model as the CasADi functions take it."""
        return np.concatenate([self.A.ravel(), self.B.ravel(), self.q_rad_s])

    @property
    def pole_eci(self) -> np.ndarray:
        """Unit rotation axis (the CIP) in the inertial frame, ``B^T e_z``."""
        return self.B[2].copy()

    @property
    def omega_eci_rad_s(self) -> np.ndarray:
        """Earth's angular-velocity vector in the inertial frame (rad/s)."""
        return self.omega_rad_s * self.pole_eci

    def matrix(self, t_s) -> np.ndarray:
        """ECI -> ECEF rotation at ``t_s`` seconds after the epoch.

        Args:
            t_s: time(s) since the epoch (s), scalar or array of shape (n,).

        Returns:
            ``(3, 3)`` or ``(n, 3, 3)``.
        """
        t = np.asarray(t_s, dtype=float)
        if not np.all(np.isfinite(t)):
            raise ValueError("t_s: expected finite times in seconds")
        qx = np.array([[0.0, -self.q_rad_s[2], self.q_rad_s[1]],
                       [self.q_rad_s[2], 0.0, -self.q_rad_s[0]],
                       [-self.q_rad_s[1], self.q_rad_s[0], 0.0]])
        drift = np.eye(3) + t[..., None, None] * qx
        return self.A @ _rz(self.omega_rad_s * t) @ self.B @ drift


def _rz_apply(theta, v, sign=1.0):
    c, s = ca.cos(theta), sign * ca.sin(theta)
    return ca.vertcat(c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2])


def to_ecef_sx(A, t, B, q, vec, omega):
    """``M(t) vec = A R3(omega t) B (vec + t q x vec)`` symbolically (the ECI -> ECEF
    rotation of :class:`EarthRotation`, matrix-vector products only).

    Args:
        A, B: the 3x3 matrices of :class:`EarthRotation` (CasADi DM/SX, e.g. reshaped from
            :attr:`EarthRotation.frame_vector`).
        t: time since the epoch (s), CasADi scalar.
        q: precession-nutation drift rate (rad/s), CasADi 3-vector.
        vec: inertial 3-vector (any unit).
        omega: Earth rotation rate (rad/s).

    Returns:
        The Earth-fixed components, a CasADi 3-vector.
    """
    return ca.mtimes(A, _rz_apply(omega * t, ca.mtimes(B, vec + t * ca.cross(q, vec))))


def to_eci_sx(A, t, B, q, vec, omega):
    """``M(t)^T vec = (I - t[q]x) B^T R3(-omega t) A^T vec``, the transpose of
    :func:`to_ecef_sx` (ECEF -> ECI); arguments as there, ``vec`` Earth-fixed.

    Returns:
        The inertial components, a CasADi 3-vector.
    """
    w = ca.mtimes(B.T, _rz_apply(omega * t, ca.mtimes(A.T, vec), sign=-1.0))
    return w - t * ca.cross(q, w)


def rotation_model_error_rad(epoch: datetime, duration_s: float, n: int = 97, drift: bool = True) -> np.ndarray:
    """Angle between :class:`EarthRotation` and brahe's full rotation over a span.

    Args:
        epoch: scenario epoch (UTC datetime).
        duration_s: span (s), > 0.
        n: number of uniformly spaced check times (>= 2).
        drift: model the precession-nutation drift (see :meth:`EarthRotation.from_epoch`).

    Returns:
        ``(n, 2)``: time (s), rotation angle of ``M_model(t) M_brahe(t)^T`` (rad).
    """
    if not (isinstance(duration_s, (int, float)) and np.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s: expected a positive number of seconds, got {plain(duration_s)}")
    if not (isinstance(n, int) and n >= 2):
        raise ValueError(f"n: expected an integer >= 2, got {n!r}")
    bh = brahe_with_eop()
    rot = EarthRotation.from_epoch(epoch, drift)
    e0 = brahe_epoch(epoch)
    t = np.linspace(0.0, float(duration_s), n)
    out = np.empty((n, 2))
    for i, ti in enumerate(t):
        D = rot.matrix(ti) @ np.asarray(bh.rotation_eci_to_ecef(e0 + float(ti))).T
        skew = 0.5 * np.array([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]])
        out[i] = ti, np.arcsin(min(1.0, np.linalg.norm(skew)))
    return out


def _check_rv(r, v):
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    if r.shape[-1:] != (3,):
        raise ValueError(f"r: expected shape (..., 3), got {r.shape}")
    if v.shape != r.shape:
        raise ValueError(f"v: expected the shape of r {r.shape}, got {v.shape}")
    return r, v


def _cross(a, b) -> tuple[float, float, float]:
    """``np.cross`` of two 3-vectors of floats, the same operations in the same order."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def _rsw_basis_one(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`rsw_basis` of one state in plain floats (the truth's thrust control calls it ~10^4
    times a run; numpy's per-call overhead was ~0.1 ms): bit for bit the vectorised result (the
    same products, sums in the same order, correctly rounded square roots)."""
    r_, v_ = r.tolist(), v.tolist()
    h = _cross(r_, v_)
    rn = math.sqrt(r_[0] * r_[0] + r_[1] * r_[1] + r_[2] * r_[2])
    hn = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
    if rn == 0 or hn == 0:
        raise ValueError("r, v: RSW frame undefined for zero radius or zero angular momentum")
    R = (r_[0] / rn, r_[1] / rn, r_[2] / rn)
    W = (h[0] / hn, h[1] / hn, h[2] / hn)
    return np.array([R, _cross(W, R), W])


def rsw_basis(r, v) -> np.ndarray:
    """RSW unit vectors as rows, vectorised.

    Args:
        r: inertial position(s) (m), shape (..., 3).
        v: inertial velocity(ies) (m/s), same shape.

    Returns:
        ``(..., 3, 3)`` whose rows are R (radial), S (along-track = W x R), W (cross-track,
        along h = r x v); ``basis @ x_inertial`` gives RSW components.
    """
    r, v = _check_rv(r, v)
    if r.ndim == 1:
        return _rsw_basis_one(r, v)
    h = np.cross(r, v)
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    hn = np.linalg.norm(h, axis=-1, keepdims=True)
    if np.any(rn == 0) or np.any(hn == 0):
        raise ValueError("r, v: RSW frame undefined for zero radius or zero angular momentum")
    R = r / rn
    W = h / hn
    S = np.cross(W, R)
    return np.stack([R, S, W], axis=-2)


def rsw_to_inertial(r, v, vec_rsw) -> np.ndarray:
    """Rotate vector(s) from RSW to the inertial frame.

    Args:
        r: inertial position(s) (m), shape (..., 3).
        v: inertial velocity(ies) (m/s), same shape.
        vec_rsw: components (R, S, W), shape (..., 3) (any unit).

    Returns:
        Inertial components, shape (..., 3) (the unit of ``vec_rsw``).
    """
    basis = rsw_basis(r, v)
    vec = np.asarray(vec_rsw, dtype=float)
    if vec.shape[-1:] != (3,):
        raise ValueError(f"vec_rsw: expected shape (..., 3), got {vec.shape}")
    return np.einsum("...ij,...i->...j", basis, vec)


def inertial_to_rsw(r, v, vec) -> np.ndarray:
    """Components (R, S, W) of inertial vector(s).

    Args:
        r: inertial position(s) (m), shape (..., 3).
        v: inertial velocity(ies) (m/s), same shape.
        vec: inertial vector(s), shape (..., 3) (any unit).

    Returns:
        ``(..., 3)`` radial, along-track, cross-track components (the unit of ``vec``).
    """
    basis = rsw_basis(r, v)
    vec = np.asarray(vec, dtype=float)
    if vec.shape[-1:] != (3,):
        raise ValueError(f"vec: expected shape (..., 3), got {vec.shape}")
    return np.einsum("...ij,...j->...i", basis, vec)


def rsw_basis_sx(r, v):
    """The RSW unit vectors symbolically (the CasADi form of :func:`rsw_basis`).

    Args:
        r: inertial position (m), CasADi 3-vector.
        v: inertial velocity (m/s), CasADi 3-vector.

    Returns:
        ``(R_hat, S_hat, W_hat)``, CasADi 3-vectors.
    """
    h = ca.cross(r, v)
    R = r / ca.norm_2(r)
    W = h / ca.norm_2(h)
    S = ca.cross(W, R)
    return R, S, W


def _check_angles(pitch_deg, yaw_deg):
    p = np.atleast_1d(np.asarray(pitch_deg, dtype=float))
    y = np.atleast_1d(np.asarray(yaw_deg, dtype=float))
    if p.ndim != 1 or p.shape != y.shape:
        raise ValueError(f"pitch_deg, yaw_deg: expected two vectors of one length, got shapes {p.shape}, {y.shape}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(y))):
        raise ValueError("pitch_deg, yaw_deg: expected finite angles in degrees")
    return np.radians(p), np.radians(y)


def thrust_direction_rsw(pitch_deg, yaw_deg) -> np.ndarray:
    """Unit thrust directions ``u = [cos y sin p, cos y cos p, sin y]`` in RSW.

    Args:
        pitch_deg: ``(n,)`` rotation from along-track toward +R (radial), deg.
        yaw_deg: ``(n,)`` rotation toward +W (orbit normal), deg.

    Returns:
        ``(n, 3)`` radial, along-track, cross-track components (rows of unit length).
    """
    p, y = _check_angles(pitch_deg, yaw_deg)
    return np.stack([np.cos(y) * np.sin(p), np.cos(y) * np.cos(p), np.sin(y)], axis=-1)


def thrust_frame_rsw(pitch_deg, yaw_deg) -> np.ndarray:
    """The thrust direction and its derivatives, ``[u, du/dp, du/dy]`` (per radian), RSW.

    ``du/dp = [cos y cos p, -cos y sin p, 0]`` and ``du/dy = [-sin y sin p, -sin y cos p,
    cos y]``: a rotation of the in-plane part by ``dp`` is ``u(p + dp, y) = u + sin(dp)
    du/dp + (cos(dp) - 1) [u_R, u_S, 0]`` and ``u(p, y + dy) = cos(dy) u + sin(dy) du/dy``
    (both exact), the forms the thrust-misalignment candidates use.

    Args:
        pitch_deg, yaw_deg: ``(n,)`` angles as in :func:`thrust_direction_rsw`, deg.

    Returns:
        ``(n, 3, 3)``: rows u, du/dp, du/dy of each direction.
    """
    u = thrust_direction_rsw(pitch_deg, yaw_deg)
    p, y = _check_angles(pitch_deg, yaw_deg)
    du_dp = np.stack([u[:, 1], -u[:, 0], np.zeros_like(p)], axis=-1)
    du_dy = np.stack([-np.sin(y) * np.sin(p), -np.sin(y) * np.cos(p), np.cos(y)], axis=-1)
    return np.stack([u, du_dp, du_dy], axis=1)


def initial_state_eci(orbit) -> np.ndarray:
    """Inertial (GCRF) state ``[x, y, z, vx, vy, vz]`` (m, m/s) of a scenario orbit.

    Args:
        orbit: :class:`oed.scenario.Orbit` (osculating Keplerian elements, angles in
            degrees), converted with ``brahe.state_koe_to_eci(..., AngleFormat.DEGREES)``.

    Returns:
        ``(6,)`` position (m) and velocity (m/s).
    """
    if not hasattr(orbit, "keplerian"):
        raise ValueError(f"orbit: expected an oed.scenario.Orbit, got {orbit!r}")
    bh = brahe_with_eop()
    return np.asarray(bh.state_koe_to_eci(orbit.keplerian(), bh.AngleFormat.DEGREES), dtype=float)
