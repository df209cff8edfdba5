"""Sunlit passes of the planned orbit: when a solar-electric thruster can fire.

The spacecraft is propagated on the two-body + J2 orbit from the scenario's elements
(:func:`oed.j2_orbit.propagate_two_body_j2` dynamics), the Sun is brahe's analytical
position (GCRF) and the illumination brahe's conical (penumbral) Earth-shadow model
(Montenbruck and Gill, "Satellite Orbits", Sect. 3.4.2).  A pass is *sunlit* while the
illumination is 1 (outside umbra and penumbra); its start and end are found on a
:data:`SAMPLE_S` grid and refined by bisection to :data:`TOLERANCE_S`.
"""

from __future__ import annotations

from datetime import datetime

import numpy as np

from oed.j2_orbit import two_body_j2_acceleration

__all__ = ["SAMPLE_S", "TOLERANCE_S", "sunlit_passes"]

SAMPLE_S = 20.0
"""Sampling of the illumination, s (a LEO penumbra lasts ~10 s, an umbra ~30 min)."""

TOLERANCE_S = 0.5
"""Accuracy of the refined shadow entry and exit times, s."""


def _illumination(sol, epoch0, t_s):
    import brahe

    out = np.empty(np.size(t_s))
    states = sol.sol(np.asarray(t_s, dtype=float)).T
    for i, (t, s) in enumerate(zip(np.atleast_1d(t_s), states)):
        out[i] = brahe.eclipse_conical(s[:3], brahe.sun_position(epoch0 + float(t)))
    return out


def sunlit_passes(state, epoch: datetime, t_end_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Sunlit passes in ``[0, t_end_s]`` of two-body + J2 motion from ``state`` at ``epoch``.

    Args:
        state: ``(6,)`` GCRF position (m) and velocity (m/s) at t = 0.
        epoch: the UTC instant of t = 0 (timezone-aware).
        t_end_s: the end of the arc, s.

    Returns:
        ``(starts_s, ends_s)``: the shadow exits and the following shadow entries of every
        *complete* pass (one that begins with a shadow exit and ends with an entry inside the
        arc); empty when the orbit sees no eclipse in the arc.
    """
    from scipy.integrate import solve_ivp

    from oed.frames import brahe_epoch

    def rhs(_t, y):
        return np.concatenate([y[3:], two_body_j2_acceleration(y[:3])])

    sol = solve_ivp(rhs, (0.0, float(t_end_s)), np.asarray(state, dtype=float), method="DOP853", rtol=1e-10,
                    atol=1e-6, dense_output=True)
    if not sol.success:  # pragma: no cover - smooth dynamics
        raise RuntimeError(f"two-body + J2 propagation failed: {sol.message}")
    e0 = brahe_epoch(epoch)
    t = np.linspace(0.0, float(t_end_s), int(np.ceil(t_end_s / SAMPLE_S)) + 1)
    lit = _illumination(sol, e0, t) >= 1.0

    def refine(a, b, rising):  # lit(a) != lit(b): bisect to the switch
        while b - a > TOLERANCE_S:
            c = 0.5 * (a + b)
            if (_illumination(sol, e0, [c])[0] >= 1.0) == rising:
                b = c
            else:
                a = c
        return 0.5 * (a + b)

    change = np.nonzero(lit[1:] != lit[:-1])[0]
    exits = [refine(t[i], t[i + 1], True) for i in change if lit[i + 1]]
    entries = [refine(t[i], t[i + 1], False) for i in change if not lit[i + 1]]
    starts, ends = [], []
    for a in exits:
        later = [b for b in entries if b > a]
        if later:
            starts.append(a)
            ends.append(later[0])
    return np.array(starts), np.array(ends)
