"""What the rest of a campaign's plan will add to the posterior of the data so far: the
predicted posterior at the end and the sigma of each thrust against time.

After an in-flight update (:mod:`inference.estimation.sequential`) the chunks the data have
completed are a folded information summary ``Lam`` and a carried filter state ``(P, d)``; the
planned fixes still ahead whiten through the same chained filter, linearised at the current
estimate, so the predicted information of the plan flown to time ``t`` is

    F(t) = P0^-1 + Lam + sum_{fixes j <= t} Z_j^T Z_j                (seed 001 Eq. 6, chained R)

with ``Z_j`` the whitened Jacobian rows of fix ``j`` from the first unfolded chunk on (the data
already downlinked there, then the plan).  The filter is causal, so one pass gives ``F(t)`` for
every ``t``: the sigma curve, the earliest time a target sigma is reached and the final
posterior (:func:`inference.information.chained_prediction.predict_chained` is the same
prediction before launch, about the prior and with no data).
"""

from __future__ import annotations

import time

import numpy as np

from inference.estimation.chained import (
    ChainedWhitener,
    DifferencedJacobian,
    no_step_noise,
)
from inference.estimation.sequential import ChainState, campaign_bounds
from oed.parameters import is_thrust

__all__ = ["remaining_plan"]


def remaining_plan(scenario, state: ChainState, data_covariance_m2, plan_times_s, *, prior_sigma=None,
                   report_times_s=None, degree=None, step_s=None, compiled: bool = True) -> dict:
    """The predicted posterior of the data so far plus the plan's fixes ahead (module docstring).

    Args:
        scenario: the campaign's scenario (modelling error resolved).
        state: the last update's :class:`~inference.estimation.sequential.ChainState` (its
            ``times_s`` are the data so far, its ``psi`` the linearisation point).
        data_covariance_m2: ``(n, 3, 3)`` measurement-noise covariances of those fixes.
        plan_times_s: the planned fixes after the last one, s from the epoch (may be empty).
        prior_sigma: ``(q,)`` prior sigmas of the free parameters (default the state's scales, which
            are the update's prior sigmas).
        report_times_s: times at which the sigma curve is given (default: every planned fix's
            hour, and the end).
        degree, step_s, compiled: the dynamics (default the scenario's ``[inference]``).

    Returns:
        dict: ``parameters`` (the free ones), ``sigma_now`` and ``sigma_final`` (name -> 1-sigma),
        ``covariance_final`` (q x q), ``curve_times_s`` and ``curve_sigma`` ((n_t, q)), and
        ``wall_time_s``.
    """
    from inference.dynamics.linearization import Linearization

    t0 = time.perf_counter()
    data_t = np.asarray(state.times_s, dtype=float)
    plan = np.asarray(plan_times_s, dtype=float).reshape(-1)
    if plan.size and (np.any(np.diff(plan) <= 0) or plan[0] <= data_t[-1]):
        raise ValueError(f"plan_times_s: expected increasing times after the last fix ({data_t[-1]:g} s)")
    T = scenario.maneuver.duration_s
    if plan.size and plan[-1] > T + 1e-6:
        raise ValueError(f"plan_times_s: the plan ends at {plan[-1]:g} s, after the campaign's end ({T:g} s)")
    times = np.concatenate([data_t, plan])
    inf = scenario.inference
    lin = Linearization(scenario, times, effects=(), degree=inf.gravity_degree if degree is None else degree,
                        step_s=inf.step_s if step_s is None else step_s, compiled=compiled)
    fi = np.nonzero(state.free)[0]
    names = [state.parameters[i] for i in fi]
    scales = state.scales
    dj = DifferencedJacobian(lin, scenario, times, fi, scales, len(state.parameters))
    J = dj.evaluate(state.psi)[1][:, fi] * scales[None, :]
    cov = np.concatenate([np.asarray(data_covariance_m2, dtype=float),
                          np.broadcast_to(np.eye(3) * scenario.measurements.sigma_m ** 2, (plan.size, 3, 3))])
    bounds, _ = campaign_bounds(lin.grid.nodes_s, state.boundaries_s)
    prior = scales if prior_sigma is None else np.asarray(prior_sigma, dtype=float)
    F0 = np.diag((scales / prior) ** 2) + state.info
    if state.chunk < len(bounds) - 1:
        W = ChainedWhitener(lin, state.psi, lin.step_covariance if inf.process_noise else no_step_noise, cov,
                            bounds=bounds, start_chunk=state.chunk, carried_covariance=state.P)
        Z = W.whiten(J, carried=state.d[:, 1:])
    else:  # every chunk folded: nothing ahead
        Z = np.zeros((0, fi.size))
    Zf = Z.reshape(-1, 3, fi.size)
    cum = np.cumsum(np.einsum("jai,jak->jik", Zf, Zf), axis=0)  # information of the fixes up to each one
    active_t = times[state.folded_fixes:]
    if report_times_s is None:
        hours = np.arange(np.ceil(data_t[-1] / 3600.0), np.floor(times[-1] / 3600.0) + 1) * 3600.0
        report = np.unique(np.concatenate([[data_t[-1]], hours[hours >= data_t[-1]], [times[-1]]]))
    else:
        report = np.asarray(report_times_s, dtype=float).reshape(-1)

    def sigma_at(t):
        j = int(np.searchsorted(active_t, t + 1e-6))
        F = F0 + (cum[j - 1] if j > 0 else 0.0)
        C = np.linalg.inv(F)
        return np.sqrt(np.diag(C)) * scales, C * np.outer(scales, scales)

    curve = np.array([sigma_at(t)[0] for t in report])
    s_now, _ = sigma_at(data_t[-1])
    s_fin, C_fin = sigma_at(times[-1])
    return {
        "parameters": names, "thrusts": [n for n in names if is_thrust(n)],
        "sigma_now": dict(zip(names, map(float, s_now))), "sigma_final": dict(zip(names, map(float, s_fin))),
        "covariance_final": C_fin, "curve_times_s": report, "curve_sigma": curve,
        "planned_fixes": int(plan.size), "end_s": float(times[-1]), "wall_time_s": time.perf_counter() - t0,
    }
