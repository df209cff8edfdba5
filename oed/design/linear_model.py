"""Linearised radial/along-track sensitivity matrix H(tau) of seed 001 (Eq. 3).

The parameter vector is (seed 001, Eq. 1)::

    phi = [dr0, ds0, dvr0, dvs0, drag, a1, ..., an]      (m, m, m/s, m/s, um/s^2, um/s^2...)

and the measurement vector stacks radial then along-track deviations (seed 001, Eq. 2)::

    y = [dr(tau_1) ... dr(tau_m), ds(tau_1) ... ds(tau_m)]

The initial-state columns are the Clohessy-Wiltshire solution (seed 001, ref. [24]) with
mean motion n = sqrt(mu / r0^3)::

    dr(t) = (4 - 3c) dr0 + (s/n) dvr0 + (2/n)(1 - c) dvs0
    ds(t) = 6(s - n t) dr0 + ds0 + (2/n)(c - 1) dvr0 + (4 s/n - 3 t) dvs0

with c = cos(n t), s = sin(n t).  Each along-track acceleration active on [t_start, t_end]
(drag over the whole period, each thrust segment over its interval) contributes the
piecewise terms of seed 001 Eqs. 4 and 5, written with u = clip(t - t_start, 0, L) and
w = max(t - t_end, 0), L = t_end - t_start, so they are continuous and differentiable
almost everywhere in both the measurement times and the segment times::

    d dr / d a = (2 r0 / v0) u                      (Eq. 4)
    d ds / d a = -3/2 u^2 - 3 L w                   (Eq. 5)

Drag decelerates: its column is the negative of Eqs. 4-5 for a magnitude a_d along -S (seed
001 writes it with the thrust's sign).  The sign changes no variance, only the sign of the
drag-thrust correlation and of the drag row of the pseudoinverse, which now agree with the
full dynamics (:mod:`inference.information`, and the numerical check of ``verify``).

Everything is built once as CasADi SX and wrapped in :class:`casadi.Function` objects;
:func:`measurement_matrix` evaluates them (mapped over the times) into NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from oed.constants import GM_EARTH_M3_S2, UM_S2
from oed.parameters import design_parameters

__all__ = [
    "sensitivity_rows",
    "SensitivityModel",
    "sensitivity_model",
    "measurement_matrix",
]

def _acceleration_rows(t, t_start, t_end, coef_r):
    """Eqs. 4 and 5 of seed 001 for one along-track acceleration, in m per um/s^2."""
    length = t_end - t_start
    u = ca.fmin(ca.fmax(t - t_start, 0), length)
    w = ca.fmax(t - t_end, 0)
    dr = coef_r * u
    ds = -1.5 * u**2 - 3.0 * length * w
    return dr * UM_S2, ds * UM_S2


def sensitivity_rows(t, seg_start, seg_end, T, r0_m: float, estimate_drag: bool = True):
    """Symbolic radial and along-track rows of H at one time ``t`` (seconds).

    Args:
        t: measurement time, s (CasADi scalar or float).
        seg_start, seg_end: segment start/end times, s (CasADi column vectors of length n).
        T: measurement period, s (drag is active on [0, T]).
        r0_m: radius of the circular reference orbit, m.
        estimate_drag: include the drag column.

    Returns:
        ``(h_r, h_s)``: two 1 x p CasADi rows (p = 4 + drag + n).
    """
    n = np.sqrt(GM_EARTH_M3_S2 / r0_m**3)
    v0 = np.sqrt(GM_EARTH_M3_S2 / r0_m)
    coef_r = 2.0 * r0_m / v0
    c = ca.cos(n * t)
    s = ca.sin(n * t)
    hr = [4 - 3 * c, 0 * t, s / n, (2 / n) * (1 - c)]
    hs = [6 * (s - n * t), 1 + 0 * t, (2 / n) * (c - 1), 4 * s / n - 3 * t]
    if estimate_drag:  # drag decelerates (module docstring)
        dr, ds = _acceleration_rows(t, 0, T, coef_r)
        hr.append(-dr)
        hs.append(-ds)
    for k in range(seg_start.shape[0]):
        dr, ds = _acceleration_rows(t, seg_start[k], seg_end[k], coef_r)
        hr.append(dr)
        hs.append(ds)
    return ca.horzcat(*hr), ca.horzcat(*hs)


@dataclass(frozen=True)
class SensitivityModel:
    """CasADi functions of the linear model for a fixed reference radius and layout.

    Attributes:
        rows: ``Function('h_rows', [t, seg_start(n), seg_end(n), T], [h_r(1xp), h_s(1xp)])``.
        parameter_names: names of phi.
    """

    r0_m: float
    n_segments: int
    estimate_drag: bool
    rows: ca.Function

    @property
    def parameter_names(self) -> list[str]:
        return design_parameters(self.n_segments, self.estimate_drag).names

    @property
    def n_parameters(self) -> int:
        return len(self.parameter_names)

    def symbolic_H(self, tau, seg_start, seg_end, T):
        """Symbolic H (2m x p) for symbolic (or numeric) times; rows as seed 001 Eq. 2."""
        m = tau.shape[0]
        mapped = self.rows.map(m)
        hr, hs = mapped(tau.T, seg_start, seg_end, T)
        # mapped outputs are horizontally concatenated 1 x (p m): reshape to m x p
        p = self.n_parameters
        Hr = ca.reshape(hr, p, m).T
        Hs = ca.reshape(hs, p, m).T
        return ca.vertcat(Hr, Hs)


@lru_cache(maxsize=64)
def sensitivity_model(r0_m: float, n_segments: int, estimate_drag: bool = True) -> SensitivityModel:
    """Build (once per radius and layout) the CasADi functions of the linear model."""
    t = ca.SX.sym("t")
    a = ca.SX.sym("seg_start", n_segments)
    b = ca.SX.sym("seg_end", n_segments)
    T = ca.SX.sym("T")
    hr, hs = sensitivity_rows(t, a, b, T, r0_m, estimate_drag)
    f = ca.Function("h_rows", [t, a, b, T], [hr, hs], ["t", "seg_start", "seg_end", "T"], ["h_r", "h_s"])
    return SensitivityModel(float(r0_m), int(n_segments), bool(estimate_drag), f)


def measurement_matrix(
    tau_s, segments_s, T_s: float, r0_m: float, estimate_drag: bool = True
) -> np.ndarray:
    """Numeric H(tau) (2m x p) of seed 001 Eq. 3, radial rows first then along-track.

    Args:
        tau_s: measurement times, s, shape (m,).
        segments_s: thrust segments ``[[start, end], ...]``, s, shape (n, 2).
        T_s: measurement period, s.
        r0_m: reference orbit radius, m.
        estimate_drag: include the drag column.

    Example:
        >>> H = measurement_matrix(np.linspace(0, 36000, 50), [[0, 18000]], 36000, 6803136.3)
        >>> H.shape
        (100, 6)
    """
    tau = np.asarray(tau_s, dtype=float).ravel()
    seg = np.asarray(segments_s, dtype=float).reshape(-1, 2)
    model = sensitivity_model(float(r0_m), seg.shape[0], estimate_drag)
    f = model.rows.map(tau.size)
    hr, hs = f(tau[None, :], seg[:, 0], seg[:, 1], T_s)
    p = model.n_parameters
    Hr = np.asarray(hr).reshape(tau.size, p)
    Hs = np.asarray(hs).reshape(tau.size, p)
    return np.vstack([Hr, Hs])
