"""In flight: re-plan what is still ahead of a campaign from the posterior of the data so far.

:func:`replan` starts from the state an update left (:mod:`inference.workflows.inflight`) and
predicts, on the chained model the fit uses (:mod:`inference.information.remaining_plan`), the
end-of-campaign posterior of candidate plans for the rest of the campaign:

* ``as planned``: the scenario's remaining fixes and firings (thinned to the downlink budget
  when the plan exceeds it);
* ``every fix of the budget``: the budget's fixes spread uniformly over the rest;
* ``fixes on the firings``: the same number, three quarters of them during the remaining
  firings and the hour after each (where a thrust's information comes from), the rest
  uniform;
* ``longer firings``: the firings not yet begun lengthened, up to twice their length, within
  the scenario's constraints (no overlap with the next firing, ``design.min_coast_h`` before the
  end, the total ``design.firing_budget_h``), with the planned fixes and with the fixes on them;
* ``stop now``: no more data.

The best candidate is the one that reaches the target sigma earliest (every thrust), else the
one with the smallest final thrust sigmas (the A criterion of the thrusts, seed 001 Eq. 13).
It is a comparison of whole plans, each predicted exactly on the fit's own model, not a
continuous optimisation of the times (the chained covariance has no analytic gradient in them).
The candidates are predicted in one pass (:func:`inference.information.remaining_plan.remaining_plans`:
identical candidates once, one step covariance for every chunk of every candidate).
"""

from __future__ import annotations

import time

import numpy as np

from inference.information.remaining_plan import remaining_plans
from inference.workflows.inflight import target_verdict

__all__ = ["AFTER_FIRING_S", "FINEST_CADENCE_S", "LEVERS", "MAX_EXTENSION", "ON_FIRING_SHARE", "candidate_plans", "replan"]

FINEST_CADENCE_S = 60.0
"""The finest fix cadence a candidate uses, s (a GPS receiver logs at 1 Hz; the downlink is the limit)."""
AFTER_FIRING_S = 3600.0
"""The window after a firing counted as "on the firing", s."""
ON_FIRING_SHARE = 0.75
"""Share of the fixes that ``fixes on the firings`` places during the firings and the hour after."""
MAX_EXTENSION = 2.0
"""``longer firings`` lengthens a firing at most to this multiple of its planned length."""


def _spread(times: np.ndarray, n: int) -> np.ndarray:
    """``n`` of ``times`` spread evenly over them, first and last included (all when there are fewer)."""
    if n <= 0 or times.size == 0:
        return np.zeros(0)
    if times.size <= n:
        return times
    return times[np.unique(np.round(np.linspace(0, times.size - 1, n)).astype(int))]


def _uniform(t0: float, t1: float, n: int, spacing: float) -> np.ndarray:
    return _spread(np.arange(t0 + spacing, t1 + 1e-6, spacing), n)


def _on_firings(t0: float, t1: float, n: int, spacing: float, segments_s) -> np.ndarray:
    grid = np.arange(t0 + spacing, t1 + 1e-6, spacing)
    on = np.zeros(grid.size, bool)
    for a, b in segments_s:
        on |= (grid >= a) & (grid <= b + AFTER_FIRING_S)
    n_on = min(int(round(ON_FIRING_SHARE * n)), int(on.sum()))
    return np.unique(np.concatenate([_spread(grid[on], n_on), _spread(grid[~on], min(n - n_on, int((~on).sum())))]))


def _longer_firings(scenario, t_now: float) -> tuple[tuple[float, float], ...] | None:
    """The segments with the firings not yet begun lengthened (module docstring), or ``None``."""
    seg = scenario.maneuver.segments_s.copy()
    T = scenario.maneuver.duration_s
    d = scenario.design
    end_limit = T - (d.min_coast_h or 0.0) * 3600.0
    ahead = [k for k in range(len(seg)) if seg[k, 0] > t_now]
    if not ahead:
        return None
    total = float(np.sum(seg[:, 1] - seg[:, 0]))
    budget = d.firing_budget_h * 3600.0 if d.firing_budget_h else np.inf
    room = budget - total
    for k in ahead:
        length = seg[k, 1] - seg[k, 0]
        nxt = seg[k + 1, 0] if k + 1 < len(seg) else end_limit
        new_end = min(seg[k, 0] + MAX_EXTENSION * length, nxt, end_limit)
        grow = max(0.0, min(new_end - seg[k, 1], room))
        seg[k, 1] += grow
        room -= grow
    if np.allclose(seg, scenario.maneuver.segments_s):
        return None
    return tuple((float(a) / 3600.0, float(b) / 3600.0) for a, b in seg)


LEVERS = ("fixes", "firings")
"""What :func:`replan` may change: the fixes still to come and the firings not yet begun."""


def candidate_plans(scenario, t_now: float, budget_fixes: int | None = None, levers=LEVERS) -> list[dict]:
    """The candidate plans for the rest of the campaign (module docstring): each ``name``,
    ``segments_h`` (``None``: as planned) and ``times_s`` (the fixes after ``t_now``); ``levers``
    (a subset of :data:`LEVERS`) says which kinds of candidate are made."""
    bad = [x for x in levers if x not in LEVERS]
    if bad:
        raise ValueError(f"levers: expected a subset of {', '.join(LEVERS)}, got {', '.join(map(str, bad))}")
    T = scenario.maneuver.duration_s
    planned = scenario.uniform_times_s()
    planned = planned[planned > t_now + 1e-6]
    budget = planned.size if budget_fixes is None else int(budget_fixes)
    if budget < 0:
        raise ValueError(f"budget_fixes: expected a non-negative number of fixes, got {budget_fixes}")
    spacing = max(FINEST_CADENCE_S, scenario.measurements.min_spacing_s)
    if planned.size > budget:  # the plan's own fixes, thinned to the budget
        planned = _spread(planned, budget)
    segs = scenario.maneuver.segments_s
    out = [{"name": "as planned", "segments_h": None, "times_s": planned}]
    if budget > planned.size and "fixes" in levers:
        out.append({"name": "every fix of the budget", "segments_h": None, "times_s": _uniform(t_now, T, budget, spacing)})
    n = max(budget, 0)
    if n and "fixes" in levers and np.any(segs[:, 1] + AFTER_FIRING_S > t_now):
        out.append({"name": "fixes on the firings", "segments_h": None,
                    "times_s": _on_firings(t_now, T, n, spacing, segs[segs[:, 1] + AFTER_FIRING_S > t_now])})
    longer = _longer_firings(scenario, t_now) if "firings" in levers else None
    if longer is not None:
        out.append({"name": "longer firings", "segments_h": longer, "times_s": planned})
        if n and "fixes" in levers:
            s2 = np.asarray(longer) * 3600.0
            out.append({"name": "longer firings, fixes on them", "segments_h": longer,
                        "times_s": _on_firings(t_now, T, n, spacing, s2[s2[:, 1] + AFTER_FIRING_S > t_now])})
    out.append({"name": "stop now", "segments_h": None, "times_s": np.zeros(0)})
    return out


def _objective(verdict: dict, final: dict, target) -> tuple:
    thr = list(final)
    if target is not None:
        reached = verdict["reached_at_s"] or {}
        when = max((reached[n] if reached.get(n) is not None else np.inf) for n in thr)
        return (when, max(final[n] / target for n in thr))
    return (0.0, float(sum(final[n] ** 2 for n in thr)))


def replan(scenario, state, data_covariance_m2=None, *, target_sigma_um_s2: float | None = None,
           budget_fixes: int | None = None, levers=LEVERS, settings=None) -> dict:
    """The best of the candidate plans for the rest of the campaign, from the last update's state.

    Args:
        scenario: the campaign's scenario (modelling error resolved).
        state: :class:`inference.estimation.sequential.ChainState` of the last update.
        data_covariance_m2: ``(n, 3, 3)`` noise covariances of the fixes so far (default: the
            state's, ``sigma_m`` where the data gave none).
        target_sigma_um_s2: the thrust sigma to reach (default ``design.target_sigma_um_s2``).
        budget_fixes: the fixes the downlinks can still bring (default the plan's remaining fixes).
        levers: what may change (:data:`LEVERS`): the fixes, the firings not yet begun.
        settings: :class:`inference.estimation.settings.EstimationSettings` (its dynamics).

    Returns:
        dict: ``candidates`` (each ``name``, ``fixes``, ``times_s``, ``segments_h``, ``sigma_final`` per
        thrust, ``target`` answer, ``reached_at_h``), ``best`` (its name), ``gain`` (per thrust, the fractional
        sigma reduction of the best over ``as planned``), ``answer`` and ``wall_time_s``.

    Raises:
        ValueError: every chunk of the campaign is behind (nothing left to fly is a plain answer).
    """
    from inference.estimation.settings import EstimationSettings

    t0 = time.perf_counter()
    settings = (settings or EstimationSettings()).resolved(scenario)
    target = scenario.design.target_sigma_um_s2 if target_sigma_um_s2 is None else target_sigma_um_s2
    if target is not None and not target > 0:
        raise ValueError(f"target_sigma_um_s2: expected a positive 1-sigma in um/s^2, got {target!r}")
    t_now = float(state.times_s[-1])
    T = scenario.maneuver.duration_s
    cov = state.covariance_m2 if data_covariance_m2 is None else np.asarray(data_covariance_m2, dtype=float)
    cov = np.where(np.isnan(cov), np.eye(3) * scenario.measurements.sigma_m ** 2, cov)
    rows = []
    if t_now >= T - FINEST_CADENCE_S:
        return {"candidates": [], "best": None, "gain": {}, "wall_time_s": time.perf_counter() - t0,
                "answer": f"nothing left to fly: the data reach {t_now / 3600.0:.2f} h of the "
                          f"{T / 3600.0:g} h campaign"}
    cands = candidate_plans(scenario, t_now, budget_fixes, levers)
    preds = remaining_plans(scenario, state, cov, cands, degree=settings.degree, step_s=settings.step_s,
                            compiled=settings.compiled)
    for cand, pred in zip(cands, preds):
        thr = pred["thrusts"]
        now = {n: pred["sigma_now"][n] for n in thr}
        final = {n: pred["sigma_final"][n] for n in thr}
        curve = {n: pred["curve_sigma"][:, pred["parameters"].index(n)] for n in thr}
        verdict = target_verdict(now, final, pred["curve_times_s"], curve, target)
        rows.append({"name": cand["name"], "fixes": int(cand["times_s"].size), "times_s": cand["times_s"],
                     "segments_h": cand["segments_h"],
                     "sigma_final": final, "target": verdict["answer"],
                     "reached_at_h": None if verdict["reached_at_s"] is None else
                     {n: (None if v is None else v / 3600.0) for n, v in verdict["reached_at_s"].items()},
                     "objective": _objective(verdict, final, target), "wall_time_s": pred["wall_time_s"]})
    best = min(rows, key=lambda r: r["objective"])
    plan = rows[0]
    gain = {n: 1.0 - best["sigma_final"][n] / plan["sigma_final"][n] for n in plan["sigma_final"]}
    if best is plan:
        answer = "keep the plan: no candidate does better"
    elif best["name"] == "stop now":
        answer = "stop now: " + best["target"]
    else:
        lo, hi = min(gain.values()), max(gain.values())
        span = (f"{lo:.1%} to {hi:.1%} smaller" if lo >= 0 else f"from {-lo:.1%} larger to {hi:.1%} smaller" if hi > 0 else
                f"{-hi:.1%} to {-lo:.1%} larger")
        answer = f"fly '{best['name']}': " + best["target"] + f"; final thrust sigmas {span} than the plan's"
    for r in rows:
        r["objective"] = [None if not np.isfinite(x) else float(x) for x in r["objective"]]
    return {"candidates": rows, "best": best["name"], "gain": gain, "answer": answer, "target_sigma_um_s2": target,
            "budget_fixes": budget_fixes, "last_fix_h": t_now / 3600.0, "wall_time_s": time.perf_counter() - t0}

