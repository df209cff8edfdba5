"""Prior distributions of the seed 000 inference parameters (Section 6) and the
two-point velocity fit they are centred on.

The parameter vector is seed 000's Eq. 4 extended to several thrust segments::

    psi = [x0, y0, z0 (m), vx0, vy0, vz0 (m/s, inertial GCRF), drag, a1, ..., aK (um/s^2)]

(``drag`` is absent when ``maneuver.estimate_drag = false``).  Seed 000, Section 6:

* initial position: Gaussian about the first measured position, 1-sigma
  ``inference.position_sigma_m`` (10/3 m, "3-sigma 10 m");
* initial velocity: uniform, ``inference.velocity_width_m_s`` wide (2 m/s) per axis, about
  the velocity that best fits the first two measured positions "under the assumption of no
  propulsive or atmospheric drag acceleration" (:func:`two_point_velocity`);
* drag: uniform in ``inference.drag_range_um_s2`` ([0, 7]);
* thrust of every segment: uniform in ``inference.thrust_range_um_s2`` ([0, 40]).

Each group's kind can be switched between ``"gaussian"`` and ``"uniform"`` with
``inference.position_prior``, ``velocity_prior``, ``drag_prior`` and ``thrust_prior``.
The switch keeps the group's mean and standard deviation: a uniform position prior is
``+/- sqrt(3) position_sigma_m`` wide; a Gaussian velocity prior has sigma
``velocity_width_m_s / sqrt(12)``; a Gaussian drag or thrust prior is centred on the middle
of its range with sigma ``(hi - lo) / sqrt(12)``.

The two-point fit is a Newton shooting (Lambert-like) solve of the two-body + J2 boundary
value problem ``r(t1) = r1, r(t2) = r2`` in the inertial frame with J2 about the GCRF z
axis (JGM-3 GM, R and J2), integrated with an adaptive 8th-order Runge-Kutta (scipy
DOP853).  Neglected accelerations (higher harmonics ~1e-4 m/s^2, drag and thrust
~1e-5 m/s^2) bias the fitted velocity by ~a * dt / 2; measured against a brahe 20x20
propagation of seed 000's orbit with 10-min spacing the error is 0.07 m/s, and with
seed 000's 3.3 m noise on both positions 0.07 m/s on average and below 0.1 m/s
(tests/estimation/test_priors.py).  Both are far inside the +/-1 m/s prior.
"""

from __future__ import annotations

import math

import numpy as np

from oed.constants import GM_EARTH_M3_S2
from oed.j2_orbit import J2_EARTH, propagate_two_body_j2, two_body_j2_acceleration  # noqa: F401 (re-exported)
from oed.parameters import is_thrust, parameter_group
from oed.results import plain
from oed.scenario import Scenario

__all__ = [
    "J2_EARTH",
    "PRIOR_KINDS",
    "parameter_names",
    "two_body_j2_acceleration",
    "propagate_two_body_j2",
    "two_point_velocity",
    "PriorSpec",
    "prior_spec",
    "sample_prior",
    "prior_provenance",
]

PRIOR_KINDS = ("gaussian", "uniform")
_SPEC_KINDS = PRIOR_KINDS + ("fixed",)


def parameter_names(scenario: Scenario) -> list[str]:
    """Names of the *estimated* parameters of seed 000 Eq. 4 for this scenario, in order."""
    return scenario.model_parameters.estimated().names


def two_point_velocity(r1_m, r2_m, dt_s: float, *, tol_m: float = 1e-6, max_iter: int = 20) -> np.ndarray:
    """Velocity at the first of two positions such that two-body + J2 motion reaches the
    second ``dt_s`` later (seed 000, Section 6: "best fit between the position of the
    spacecraft given by the first two measurement locations ... under the assumption of
    no propulsive or atmospheric drag acceleration").

    Newton shooting on ``v1``: the start is the circular velocity in the plane of ``r1``
    and ``r2``, travelling the angle between them that is closest to what a circular orbit
    of radius |r1| covers in ``dt_s`` (so a gap of more than half a revolution goes the
    long way round, with the orbit normal reversed, and whole revolutions are added); the
    Jacobian ``d r(t2) / d v1`` comes from finite differences propagated together with the
    nominal state.  Converges in 3-6 iterations.

    Args:
        r1_m, r2_m: ``(3,)`` inertial positions, m.
        dt_s: time from ``r1`` to ``r2``, s, positive.  The plane of the two positions
            must be defined: they may not be within ~3 deg of parallel or anti-parallel
            (a gap near half or a whole revolution).
        tol_m: convergence threshold on the miss distance at ``t2``, m.

    Returns:
        ``(3,)`` velocity at ``r1``, m/s.
    """
    r1 = np.asarray(r1_m, dtype=float).reshape(3)
    r2 = np.asarray(r2_m, dtype=float).reshape(3)
    if not dt_s > 0:
        raise ValueError(f"dt_s: the two measurements must be in time order, got a spacing of {plain(dt_s)} s")
    h = np.cross(r1, r2)
    r1n = np.linalg.norm(r1)
    if np.linalg.norm(h) < 0.05 * r1n * np.linalg.norm(r2):
        raise ValueError(
            f"r1_m, r2_m: the two positions {dt_s:g} s apart are within 3 deg of (anti-)parallel, so the orbit "
            "plane is undefined (a gap near half or a whole revolution); use measurements closer in time")
    hhat = h / np.linalg.norm(h)
    ang = math.atan2(np.linalg.norm(h), float(r1 @ r2))  # in (0, pi)
    n_circ = math.sqrt(GM_EARTH_M3_S2 / r1n**3)
    expected = n_circ * dt_s
    # the travelled angle is ang + 2 pi k (short way) or 2 pi - ang + 2 pi k (long way, normal reversed)
    k = math.floor(expected / (2 * math.pi))
    cands = [(abs(c - expected), c, sign) for kk in (k - 1, k, k + 1) if kk >= 0
             for c, sign in ((ang + 2 * math.pi * kk, 1.0), (2 * math.pi * (kk + 1) - ang, -1.0))]
    _, travelled, sign = min(cands)
    hhat = sign * hhat
    # start from the circular velocity, its speed tuned to the travelled angle
    v = math.sqrt(GM_EARTH_M3_S2 / r1n) * np.cross(hhat, r1 / r1n) * (travelled / dt_s) / n_circ
    eps = 1e-3  # m/s finite-difference step
    for _ in range(max_iter):
        states = np.tile(np.concatenate([r1, v]), (4, 1))
        states[1:, 3:] += eps * np.eye(3)
        end = propagate_two_body_j2(states, dt_s)[:, :3]
        miss = end[0] - r2
        if np.linalg.norm(miss) < tol_m:
            return v
        J = (end[1:] - end[0]).T / eps
        v = v - np.linalg.solve(J, miss)
    raise RuntimeError(f"two_point_velocity: Newton shooting did not converge (miss {np.linalg.norm(miss):.3g} m)")


# --------------------------------------------------------------------------------------
# the prior
# --------------------------------------------------------------------------------------


class PriorSpec:
    """A product prior: per parameter a kind (``"gaussian"``, ``"uniform"`` or
    ``"fixed"``), a mean ``center`` and a ``spread`` (Gaussian 1-sigma, the uniform
    half-width, 0 for fixed).

    Attributes:
        names: parameter names (seed 000 Eq. 4 order).
        kinds: kind per parameter.
        center: ``(p,)`` means (units of each parameter).
        spread: ``(p,)`` Gaussian sigma or uniform half-width.
    """

    def __init__(self, names, kinds, center, spread):
        self.names = list(names)
        self.kinds = list(kinds)
        self.center = np.asarray(center, dtype=float)
        self.spread = np.asarray(spread, dtype=float)
        p = len(self.names)
        if len(self.kinds) != p or self.center.shape != (p,) or self.spread.shape != (p,):
            raise ValueError("PriorSpec: names, kinds, center and spread must have one entry per parameter")
        for n, k, s in zip(self.names, self.kinds, self.spread):
            if k not in _SPEC_KINDS:
                raise ValueError(f"prior of {n}: kind must be one of {_SPEC_KINDS}, got {k!r}")
            if k == "fixed":
                if s != 0:
                    raise ValueError(f"prior of {n}: a fixed parameter has zero spread, got {plain(s)}")
                continue
            if not (np.isfinite(s) and s > 0):
                raise ValueError(f"prior of {n}: spread must be positive and finite, got {plain(s)}")

    @property
    def sigma(self) -> np.ndarray:
        """1-sigma of each marginal."""
        uni = np.array([k == "uniform" for k in self.kinds])
        return np.where(uni, self.spread / math.sqrt(3.0), self.spread)

    @property
    def lower(self) -> np.ndarray:
        """Lower bound of the support (``-inf`` for Gaussians)."""
        uni = np.array([k == "uniform" for k in self.kinds])
        fixed = np.array([k == "fixed" for k in self.kinds])
        return np.where(uni | fixed, self.center - self.spread, -np.inf)

    @property
    def upper(self) -> np.ndarray:
        uni = np.array([k == "uniform" for k in self.kinds])
        fixed = np.array([k == "fixed" for k in self.kinds])
        return np.where(uni | fixed, self.center + self.spread, np.inf)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``(n, p)`` independent draws (vectorised; one normal and one uniform block)."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"ensemble size: expected a positive integer, got {plain(n)}")
        p = len(self.names)
        uni = np.array([k == "uniform" for k in self.kinds])
        z = rng.standard_normal((n, p))
        u = rng.uniform(-1.0, 1.0, size=(n, p))
        fixed = np.array([k == "fixed" for k in self.kinds])
        return self.center + self.spread * np.where(uni, u, np.where(fixed, 0.0, z))

    def to_dict(self) -> dict:
        return {
            "parameters": self.names,
            "kind": self.kinds,
            "mean": self.center,
            "sigma": self.sigma,
            "lower": self.lower,
            "upper": self.upper,
        }


def _kind(settings, key: str) -> str:
    k = getattr(settings, key)
    if k not in PRIOR_KINDS:
        raise ValueError(f"inference.{key}: expected one of {', '.join(repr(x) for x in PRIOR_KINDS)}, got {k!r}")
    return k


def _range(settings, key: str) -> tuple[float, float]:
    lo, hi = (float(x) for x in getattr(settings, key))
    if not hi > lo:
        raise ValueError(f"inference.{key}: expected [low, high] with high > low, got [{lo}, {hi}]")
    return lo, hi


def prior_spec(scenario: Scenario, times_s, positions_m, *, names: list[str] | None = None) -> PriorSpec:
    """Seed 000 Section 6 prior for ``scenario`` centred with the first two measurements.

    The position and velocity centres are the first measured position and the two-point
    velocity (:func:`two_point_velocity`); if the first measurement is later than t = 0
    the fitted state is propagated back to t = 0 under two-body + J2.

    Args:
        scenario: supplies ``scenario.inference`` (sigmas, widths, ranges, kinds).
        times_s: ``(m,)`` measurement times, s since the epoch, increasing.
        positions_m: ``(m, 3)`` measured inertial positions, m.
        names: the forward model's parameter names (default :func:`parameter_names`).
    """
    s = scenario.inference
    names = parameter_names(scenario) if names is None else list(names)
    t = np.asarray(times_s, dtype=float).reshape(-1)
    r = np.asarray(positions_m, dtype=float)
    if t.size < 2 or r.shape != (t.size, 3):
        raise ValueError(
            f"measurements: the two-point velocity fit needs at least 2 times and (m, 3) positions, "
            f"got {t.size} times and positions of shape {r.shape}"
        )
    v1 = two_point_velocity(r[0], r[1], float(t[1] - t[0]))
    state0 = propagate_two_body_j2(np.concatenate([r[0], v1])[None], -float(t[0]))[0]

    pos_kind = _kind(s, "position_prior")
    vel_kind = _kind(s, "velocity_prior")
    drag_kind = _kind(s, "drag_prior")
    thr_kind = _kind(s, "thrust_prior")
    if not s.position_sigma_m > 0:
        raise ValueError(f"inference.position_sigma_m: expected a positive sigma, got {plain(s.position_sigma_m)}")
    if not s.velocity_width_m_s > 0:
        raise ValueError(f"inference.velocity_width_m_s: expected a positive width, got {plain(s.velocity_width_m_s)}")
    pos_spread = s.position_sigma_m * (math.sqrt(3.0) if pos_kind == "uniform" else 1.0)
    vel_spread = s.velocity_width_m_s / 2.0 * (1.0 if vel_kind == "uniform" else 1.0 / math.sqrt(3.0))
    dlo, dhi = _range(s, "drag_range_um_s2")
    tlo, thi = _range(s, "thrust_range_um_s2")

    kinds, center, spread = [], [], []
    for n in names:
        group = parameter_group(n)
        if group == "position":
            kinds.append(pos_kind)
            center.append(state0["xyz".index(n[0])])
            spread.append(pos_spread)
        elif group == "velocity":
            kinds.append(vel_kind)
            center.append(state0[3 + "xyz".index(n[1])])
            spread.append(vel_spread)
        elif n == "drag" and not scenario.maneuver.estimate_drag:
            kinds.append("fixed")  # maneuver.estimate_drag = false: no drag in the model
            center.append(0.0)
            spread.append(0.0)
        elif n == "drag":
            kinds.append(drag_kind)
            center.append(0.5 * (dlo + dhi))
            spread.append(0.5 * (dhi - dlo) * (1.0 if drag_kind == "uniform" else 1.0 / math.sqrt(3.0)))
        elif is_thrust(n):
            kinds.append(thr_kind)
            center.append(0.5 * (tlo + thi))
            spread.append(0.5 * (thi - tlo) * (1.0 if thr_kind == "uniform" else 1.0 / math.sqrt(3.0)))
        else:
            raise ValueError(f"parameter {plain(n)}: no prior is defined for it (known: x0..vz0, drag, a1..aK)")
    return PriorSpec(names, kinds, center, spread)


def sample_prior(scenario: Scenario, times_s, positions_m, n: int, rng: np.random.Generator | int | None = None,
                 *, names: list[str] | None = None) -> np.ndarray:
    """Draw the prior ensemble of seed 000's Algorithm 1, line 5: ``(n, p)``, members as
    rows, columns in :func:`parameter_names` order (m, m/s, um/s^2).

    Args:
        scenario: the scenario (``scenario.inference`` holds the prior settings).
        times_s, positions_m: the measurements (the first two centre the state prior).
        n: ensemble size.
        rng: a NumPy generator or an integer seed (``None``: ``scenario.inference.seed``).
        names: parameter names of the forward model (default :func:`parameter_names`).
    """
    if rng is None:
        rng = scenario.inference.seed
    if not isinstance(rng, np.random.Generator):
        if isinstance(rng, bool) or not isinstance(rng, (int, np.integer)) or rng < 0:
            raise ValueError(f"seed: expected a non-negative integer, got {plain(rng)}")
        rng = np.random.default_rng(int(rng))
    return prior_spec(scenario, times_s, positions_m, names=names).sample(n, rng)


_GROUP_KEYS = {"position": ("position_sigma_m", "m"), "velocity": ("velocity_sigma_m_s", "m/s"),
               "drag": ("drag_sigma_um_s2", "um/s^2"), "thrust": ("acceleration_sigma_um_s2", "um/s^2")}


def prior_provenance(scenario: Scenario, spec: PriorSpec) -> dict:
    """Which prior the inference used and how it compares with the designer's.

    The inference's prior is ``[inference]`` (seed 000 Section 6, centred on the first two
    fixes: :func:`prior_spec`); the analytic designer's is ``[prior]`` (seed 001 Eq. 8,
    Gaussian sigmas, no data).  They are two tables of one scenario; this names both and
    lists where their 1-sigma differ by more than 1 %, so a sigma is never quoted without
    the prior that produced it.

    Args:
        scenario: the scenario (``inference`` and ``prior``).
        spec: the inference's prior.

    Returns:
        dict: ``source``, ``summary`` (one line), ``design_prior`` (``[prior]``'s sigma per
        group, ``None`` where it gives none), ``same_as_design`` and ``differences``.
    """
    inf, pr = scenario.inference, scenario.prior
    first = {}
    for n, k, sd in zip(spec.names, spec.kinds, spec.sigma):
        first.setdefault(parameter_group(n), (k, float(sd)))
    design = {g: getattr(pr, key) for g, (key, _) in _GROUP_KEYS.items()}
    design["drag"] = pr.acceleration_sigma_um_s2 if design["drag"] is None else design["drag"]
    parts, diffs = [], []
    for g, (k, sd) in first.items():
        u, d = _GROUP_KEYS[g][1], design.get(g)
        if k == "fixed":
            parts.append(f"{g} fixed")
            continue
        rng = inf.drag_range_um_s2 if g == "drag" else inf.thrust_range_um_s2
        parts.append(f"{g} U[{rng[0]:g}, {rng[1]:g}] {u}" if g in ("drag", "thrust") and k == "uniform"
                     else f"{g} {k} sigma {sd:.3g} {u}")
        if d is None or abs(d - sd) > 0.01 * sd:
            diffs.append(f"{g}: sigma {sd:.3g} {u} here, " + ("none" if d is None else f"{d:.3g} {u}") + " in [prior]")
    summary = "[inference] (seed 000 Section 6): " + ", ".join(parts) + (
        "; the designer's [prior] has the same 1-sigma" if not diffs else
        "; not the designer's [prior] (seed 001 Eq. 8, planned before any data): " + "; ".join(diffs))
    return {"source": "[inference], seed 000 Section 6 (position and velocity about the first two fixes)",
            "summary": summary, "design_prior": design, "same_as_design": not diffs, "differences": diffs}
