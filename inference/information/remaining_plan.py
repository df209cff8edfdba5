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
posterior.  The formula is :mod:`inference.information.chained_information`'s, which
:func:`inference.information.chained_prediction.predict_chained` (the same prediction before
launch, about the prior and with no data) shares.

:func:`remaining_plans` predicts many plans in one pass (the candidates of
:func:`inference.workflows.replan.replan`).  What they have in common is computed once, and each
plan's answer is the one it gets alone, to rounding (the 7-day campaign's candidates after two
daily downlinks: every sigma within 4e-10 of each predicted on its own): plans with the same
fixes and firings are one plan; the empirical step covariance ``Sigma_n`` of every chunk of every
plan is coarsened from one computation on the union of their step grids
(:class:`~inference.information.chained_information.SharedStepCovariance`, ``Sigma = B Sigma_fine
B^T``: a day of 60 s steps is 2.7 s a chunk, 54 s over those candidates' 20 chunks, against 8-10 s
once); and a plan with no chunk ahead of the folded ones (``stop now`` at a chunk's end) needs no
Jacobian.  Plans with the same firings but other fixes keep their own Jacobian and filter: the
fixes are nodes of the integration grid and the modelling error is held per step of it, so
sharing one grid would change both.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from inference.estimation.chained import no_step_noise
from inference.estimation.sequential import ChainState, campaign_bounds
from inference.information.chained_information import (
    PlanInformation,
    SharedStepCovariance,
    chunk_grids,
    whitened_rows,
)
from oed.parameters import is_thrust

__all__ = ["remaining_plan", "remaining_plans"]


def _plan_times(plan_times_s, data_t, T: float, label: str) -> np.ndarray:
    plan = np.asarray(plan_times_s, dtype=float).reshape(-1)
    if plan.size and (not np.all(np.isfinite(plan)) or np.any(np.diff(plan) <= 0) or plan[0] <= data_t[-1]):
        raise ValueError(f"{label}: expected increasing times after the last fix ({data_t[-1]:g} s)")
    if plan.size and plan[-1] > T + 1e-6:
        raise ValueError(f"{label}: the plan ends at {plan[-1]:g} s, after the campaign's end ({T:g} s)")
    return plan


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
    _plan_times(plan_times_s, np.asarray(state.times_s, dtype=float), scenario.maneuver.duration_s, "plan_times_s")
    return remaining_plans(scenario, state, data_covariance_m2, [{"times_s": plan_times_s}], prior_sigma=prior_sigma,
                           report_times_s=report_times_s, degree=degree, step_s=step_s, compiled=compiled)[0]


def remaining_plans(scenario, state: ChainState, data_covariance_m2, plans, *, prior_sigma=None,
                    report_times_s=None, degree=None, step_s=None, compiled: bool = True) -> list[dict]:
    """:func:`remaining_plan` of each of ``plans`` in one pass (module docstring: what they share).

    Args:
        scenario, state, data_covariance_m2, prior_sigma, report_times_s, degree, step_s, compiled:
            as :func:`remaining_plan`.
        plans: dicts with ``times_s`` (the plan's fixes after the last one, s) and optionally
            ``segments_h`` (its firings, ``None``: the scenario's) and ``name`` (for the messages).

    Returns:
        list: one :func:`remaining_plan` result per plan, in order, with ``same_as`` (the index of
        an earlier plan with the same fixes and firings, whose answer it is, or ``None``); each
        ``wall_time_s`` is its own work (the shared step covariance in the first plan that asks).
    """
    from inference.dynamics.linearization import Linearization

    data_t = np.asarray(state.times_s, dtype=float)
    T = scenario.maneuver.duration_s
    if isinstance(plans, dict) or not all(isinstance(p, dict) and "times_s" in p for p in plans):
        raise ValueError("plans: expected a list of dicts with 'times_s' (and optionally 'segments_h', 'name')")
    inf = scenario.inference
    degree = inf.gravity_degree if degree is None else degree
    step_s = inf.step_s if step_s is None else step_s
    fi = np.nonzero(state.free)[0]
    names = [state.parameters[i] for i in fi]
    scales = state.scales
    prior = scales if prior_sigma is None else np.asarray(prior_sigma, dtype=float)
    if prior.shape != scales.shape or not np.all(prior > 0):
        raise ValueError(f"prior_sigma: expected {scales.size} positive sigmas of {', '.join(names)}, got {prior_sigma!r}")
    F0 = np.diag((scales / prior) ** 2) + state.info
    data_cov = np.asarray(data_covariance_m2, dtype=float)
    sigma2 = scenario.measurements.sigma_m ** 2

    t0 = time.perf_counter()
    work, seen = [], {}  # the distinct plans: (index, scenario, times, lin, bounds)
    for i, p in enumerate(plans):
        label = f"plans[{i}]" + (f" ({p['name']})" if p.get("name") else "") + ": times_s"
        plan = _plan_times(p["times_s"], data_t, T, label)
        seg = p.get("segments_h")
        seg = None if seg is None else tuple(tuple(float(x) for x in s) for s in seg)
        key = (seg, plan.tobytes())
        if key in seen:
            work.append({"same_as": seen[key]})
            continue
        seen[key] = i
        sc = scenario if seg is None else scenario.replace(maneuver=dataclasses.replace(scenario.maneuver, segments_h=seg))
        times = np.concatenate([data_t, plan])
        lin = Linearization(sc, times, effects=(), degree=degree, step_s=step_s, compiled=compiled)
        bounds, _ = campaign_bounds(lin.grid.nodes_s, state.boundaries_s)
        work.append({"same_as": None, "scenario": sc, "plan": plan, "times": times, "lin": lin, "bounds": bounds,
                     "ahead": state.chunk < len(bounds) - 1, "wall": time.perf_counter() - t0})
        t0 = time.perf_counter()
    distinct = [w for w in work if w["same_as"] is None]
    ahead = [w for w in distinct if w["ahead"]]
    step_cov = no_step_noise
    if inf.process_noise and ahead:  # the modelling error is the orbit's: one source for every plan's chunks
        step_cov = SharedStepCovariance(ahead[0]["lin"].step_covariance, [g for w in ahead for g in chunk_grids(
            w["lin"].grid.nodes_s, w["bounds"], state.chunk)], scenario)

    out = []
    for i, w in enumerate(work):
        if w["same_as"] is not None:
            out.append({**out[w["same_as"]], "same_as": w["same_as"], "wall_time_s": 0.0})
            continue
        t0 = time.perf_counter()
        times, plan = w["times"], w["plan"]
        if w["ahead"]:
            cov = np.concatenate([data_cov, np.broadcast_to(np.eye(3) * sigma2, (plan.size, 3, 3))])
            Z = whitened_rows(w["lin"], w["scenario"], times, state.psi, fi, scales, cov, w["bounds"], step_cov,
                              start_chunk=state.chunk, carried_covariance=state.P, carried=state.d[:, 1:])
        else:  # every chunk folded: nothing ahead
            Z = np.zeros((0, fi.size))
        w["lin"] = None  # its sensitivities go before the next plan's are made
        info = PlanInformation(F0, Z, times[state.folded_fixes:], scales)
        if report_times_s is None:
            hours = np.arange(np.ceil(data_t[-1] / 3600.0), np.floor(times[-1] / 3600.0) + 1) * 3600.0
            report = np.unique(np.concatenate([[data_t[-1]], hours[hours >= data_t[-1]], [times[-1]]]))
        else:
            report = np.asarray(report_times_s, dtype=float).reshape(-1)
        s_now, s_fin = info.sigma([data_t[-1], times[-1]])
        out.append({
            "parameters": names, "thrusts": [n for n in names if is_thrust(n)],
            "sigma_now": dict(zip(names, map(float, s_now))), "sigma_final": dict(zip(names, map(float, s_fin))),
            "covariance_final": info.covariance(times[-1]), "curve_times_s": report, "curve_sigma": info.sigma(report),
            "planned_fixes": int(plan.size), "end_s": float(times[-1]), "same_as": None,
            "wall_time_s": w["wall"] + time.perf_counter() - t0,
        })
    return out
