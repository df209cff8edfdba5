"""In flight: the posterior of the fixes downlinked so far, and what the rest of the plan will give.

:func:`update` takes a campaign's scenario and a downlink (or every fix so far) and returns

* the posterior of the data so far (the linearised fit with the chained modelling-error
  covariance, :mod:`inference.estimation.linearized`; after the first downlink as a sequential
  update, :mod:`inference.estimation.sequential`, whose cost is that of the new data: on the
  four-day campaign the 96 h update took 5.6 s against 74 s for the full fit of the same fixes,
  with the same estimate to 0.06 sigma and the same sigmas to 0.3 %);
* the predicted posterior at the end of the campaign if the current plan is flown, and each
  thrust's sigma against time (:mod:`inference.information.remaining_plan`);
* the verdict on a target sigma (``[design] target_sigma_um_s2``): met now (stop), reached at a
  given time, or not in this campaign; and whether the rest of the plan still adds 2 % or more.

Repeated calls pass the previous update's :class:`~inference.estimation.sequential.ChainState`
(``thrust-oed update`` keeps it in its output folder as ``inflight_state.npz``).

Example:
    >>> from inference.workflows.inflight import target_verdict
    >>> target_verdict({"a1": 0.05}, {"a1": 0.04}, [0.0, 3600.0], {"a1": [0.05, 0.04]}, 0.045)["answer"]
    'the target is reached at 1.0 h if the plan is flown'
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from inference.estimation.chained import CHAIN_ARC_H
from inference.estimation.continuation import GROWTH
from inference.estimation.fit import fit_statistics
from inference.estimation.linearized import gauss_newton_fit
from inference.estimation.observations import Observations, observations
from inference.estimation.posterior import Posterior, gaussian_summary
from inference.estimation.priors import prior_provenance, prior_spec
from inference.estimation.sequential import (
    STATE_FILE,
    ChainState,
    campaign_boundaries_s,
    sequential_fit,
)
from inference.estimation.settings import EstimationSettings
from inference.estimation.trajectory import fitted_trajectory
from inference.estimation.verdicts import posterior_verdict
from inference.information.remaining_plan import remaining_plan
from oed.measurements import MeasuredPositions
from oed.results import write_json

__all__ = ["SMALL_GAIN", "InFlightUpdate", "merge_downlink", "target_verdict", "update"]

SMALL_GAIN = 0.02
"""A remaining plan that lowers no thrust's sigma by this fraction or more "adds < 2 %"."""


def merge_downlink(state: ChainState | None, measurements, duration_s: float) -> tuple[MeasuredPositions, int, int]:
    """Every fix so far: the state's and the downlink's new ones.

    A downlink may repeat the fixes already used (a receiver file that grows): those must be the
    same fixes and are skipped.  Returns ``(fixes, new, repeated)``, ``fixes`` a
    :class:`~oed.measurements.MeasuredPositions` whose covariances are NaN where a fix carries none.

    Raises:
        ValueError: a fix after the campaign's end, a downlink that overlaps the previous one with
            other fixes, or nothing new.
    """
    src = str(getattr(measurements, "source", "") or "the downlink")
    t = np.asarray(measurements.times_s, dtype=float).reshape(-1)
    r = np.asarray(measurements.positions_m, dtype=float).reshape(-1, 3)
    cov = getattr(measurements, "covariance_m2", None)
    cov = np.full((t.size, 3, 3), np.nan) if cov is None else np.asarray(cov, dtype=float)
    if t.size and t.max() > duration_s + 1e-6:
        raise ValueError(f"{src}: a fix at {t.max() / 3600.0:.3f} h lies past the campaign's end "
                         f"({duration_s / 3600.0:g} h, maneuver.duration_h)")
    if state is None or state.times_s.size == 0:
        labels = tuple(getattr(measurements, "labels", ()) or ())
        return MeasuredPositions(t, r, src, covariance_m2=cov, labels=labels), int(t.size), 0
    last = float(state.times_s[-1])
    old = t <= last + 1e-6
    if np.any(old):
        idx = np.searchsorted(state.times_s, t[old] - 1e-6)
        same = (idx < state.times_s.size)
        same[same] &= np.abs(state.times_s[idx[same]] - t[old][same]) <= 1e-6
        same[same] &= np.max(np.abs(state.positions_m[idx[same]] - r[old][same]), axis=1) <= 1e-6
        if not np.all(same):
            first = float(t[old][~same][0])
            raise ValueError(f"{src}: the fix at {first / 3600.0:.4f} h overlaps the previous downlink, which ended "
                             f"at {last / 3600.0:.4f} h, and is not one of its fixes (a downlink starts after the "
                             f"last fix used; pass every fix so far or only the new ones)")
    new = ~old
    if not np.any(new):
        raise ValueError(f"{src}: nothing new: its {t.size} fixes were all used by the previous update "
                         f"(last fix {last / 3600.0:.4f} h)")
    return (MeasuredPositions(np.concatenate([state.times_s, t[new]]), np.vstack([state.positions_m, r[new]]), src,
                              covariance_m2=np.concatenate([state.covariance_m2, cov[new]]), labels=()),
            int(np.count_nonzero(new)), int(np.count_nonzero(old)))


def _flagged(times_s, chi2, threshold_sigma: float) -> list[dict]:
    """The new fixes whose whitened residual after the update (chi^2 of 3 dof) is beyond
    ``threshold_sigma`` in equivalent normal sigmas: flagged, not removed."""
    from scipy.special import chdtrc, ndtri

    chi2 = np.asarray(chi2, dtype=float)
    sigma = ndtri(1.0 - 0.5 * chdtrc(3, chi2))
    return [{"time_h": float(t) / 3600.0, "chi2": float(c), "sigma": float(z)}
            for t, c, z in zip(times_s, chi2, sigma) if z > threshold_sigma]


def target_verdict(sigma_now: dict, sigma_final: dict, curve_times_s, curve: dict, target: float | None) -> dict:
    """The answer to "can we stop, and when is each thrust known to ``target``" (um/s^2).

    Args:
        sigma_now, sigma_final: thrust -> 1-sigma now and at the end of the plan.
        curve_times_s, curve: the predicted sigma of each thrust at those times.
        target: the target 1-sigma, or ``None``.

    Returns:
        dict: ``answer`` (one sentence), ``met_now``, ``reached_at_s`` (thrust -> time or
        ``None``), ``gain`` (thrust -> fractional sigma reduction still ahead) and ``small_gain``.
    """
    gain = {n: 1.0 - sigma_final[n] / sigma_now[n] for n in sigma_now}
    small = all(g < SMALL_GAIN for g in gain.values())
    out = {"target_sigma_um_s2": target, "gain": gain, "small_gain": small, "met_now": None, "reached_at_s": None}
    rest = "; the remaining plan adds < 2 % to every thrust's sigma" if small else ""
    if target is None:
        out["answer"] = "no target sigma (design.target_sigma_um_s2 or --target)" + rest
        return out
    t = np.asarray(curve_times_s, dtype=float)
    reached = {}
    for n, s in curve.items():
        ok = np.nonzero(np.asarray(s) <= target)[0]
        reached[n] = float(t[ok[0]]) if ok.size else None
    met_now = all(sigma_now[n] <= target for n in sigma_now)
    out.update(met_now=met_now, reached_at_s=reached)
    missing = [n for n, v in reached.items() if v is None]
    if met_now:
        out["answer"] = f"stop now: every thrust is known to {target:g} um/s^2 or better"
    elif missing:
        worst = max(missing, key=lambda n: sigma_final[n])
        verb = "ends" if len(missing) == 1 else "end"
        out["answer"] = (f"the target {target:g} um/s^2 is not reached in this campaign: {', '.join(missing)} "
                         f"{verb} at {', '.join(f'{sigma_final[n]:.3g}' for n in missing)} um/s^2 (worst {worst})")
    else:
        when = max(reached.values())
        out["answer"] = f"the target is reached at {when / 3600.0:.1f} h if the plan is flown"
    out["answer"] += rest
    return out


@dataclass
class InFlightUpdate:
    """The result of :func:`update`: ``posterior`` (the data so far), ``state`` (for the next
    update), ``prediction`` (:func:`~inference.information.remaining_plan.remaining_plan`),
    ``target`` (:func:`target_verdict`) and the downlink's bookkeeping."""

    posterior: Posterior
    state: ChainState
    prediction: dict
    target: dict
    downlink: dict
    timings_s: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        p = self.prediction
        thr = p["thrusts"]
        return {
            "scenario": self.posterior.scenario_name, "downlink": self.downlink,
            "now": {n: {"mean": self.posterior.estimate(n)[0], "sigma": self.posterior.estimate(n)[1]}
                    for n in self.posterior.parameters if n in p["parameters"]},
            "verdict": self.posterior.verdict,
            "predicted_final": {"end_h": p["end_s"] / 3600.0, "planned_fixes": p["planned_fixes"],
                                "sigma": p["sigma_final"]},
            "predicted_now": p["sigma_now"],
            "sigma_vs_time": {"times_h": (p["curve_times_s"] / 3600.0).tolist(),
                              **{n: p["curve_sigma"][:, p["parameters"].index(n)].tolist() for n in thr}},
            "target": self.target, "timings_s": self.timings_s,
        }

    def write(self, out) -> dict:
        """``posterior.json``, ``posterior_ensemble.csv``, ``update.json``, ``sigma_vs_time.png`` and
        the state for the next update, :data:`~inference.estimation.sequential.STATE_FILE`."""
        from inference.workflows.inflight_figure import plot_sigma_vs_time

        out = Path(out)
        files = self.posterior.write(out)
        files["update"] = write_json(out / "update.json", self.to_dict())
        files["state"] = self.state.save(out / STATE_FILE)
        files["figure"] = plot_sigma_vs_time(self.to_dict(), out / "sigma_vs_time.png")
        return files


def _posterior(scenario, obs: Observations, settings, fit, wall) -> Posterior:
    names, lin, psi, cov = fit["state"].parameters, fit["lin"], fit["psi"], fit["covariance"]
    spec = fit["prior"]
    free = fit["state"].free
    m = obs.count
    states, S = (a[lin.grid.measurement_index] for a in lin.node_sensitivities(psi)[:2])
    r_xyz = fit["residual_m"].reshape(3, m).T
    fit_stats, resid = fit_statistics(obs.times_s, r_xyz, states, chi2=fit["chi2"], free_parameters=int(free.sum()),
                                      metric=f"{obs.metric} + GP modelling error")
    prior = {**spec.to_dict(), "treatment": "uniform priors moment-matched to Gaussians", "ensemble_mean": None,
             "ensemble_sigma": None, **prior_provenance(scenario, spec)}
    res = fit["result"]
    verdict = posterior_verdict("linearized", fit_chi2=(fit_stats["chi2"], fit_stats["dof"]), prior=prior, mean=psi,
                                converged=bool(res.converged), fit_status=res.status)
    rng = np.random.default_rng(settings.seed)
    ens = rng.multivariate_normal(psi, cov, size=settings.samples, method="cholesky")
    return Posterior(
        scenario_name=scenario.name, parameters=list(names), ensemble=ens, summary=gaussian_summary(psi, cov),
        method="linearized", seed=settings.seed, ensemble_size=None, measurement_count=m, wall_time_s=wall,
        nis=None, prior=prior, timings_s=fit["timings_s"], fit=fit_stats, outliers=None, history=[res.history],
        residuals=resid, trajectory=fitted_trajectory(obs.times_s, states, S[:, :, :len(names)], cov),
        verdict=verdict, spacecraft=scenario.spacecraft,
        extra={"converged": bool(res.converged), "fit_status": res.status, "iterations": res.iterations,
               "sequential": fit["chunks"], "process_noise_in_R": True,
               "modelling_error_covariance": {"representation": "chained, sequential", "chunk_h": CHAIN_ARC_H,
                                              "chunks": len(fit["state"].boundaries_s) - 1},
               "noise_sigma_m": obs.sigma_m, "gaussian_samples": settings.samples, "measurement_source": obs.source})


def update(scenario, measurements, *, state: ChainState | None = None, target_sigma_um_s2: float | None = None,
           plan_times_s=None, settings: EstimationSettings | None = None) -> InFlightUpdate:
    """The posterior of the fixes so far and the prediction of the rest of the plan (module docstring).

    Args:
        scenario: the campaign's scenario (its modelling error resolved, as ``infer`` needs).
        measurements: the downlink (``times_s``, ``positions_m``, optional ``covariance_m2``), or
            every fix so far (the fixes ``state`` holds are recognised and skipped).
        state: the previous update's state (``None``: the first downlink).
        target_sigma_um_s2: the thrust sigma to reach (default ``scenario.design.target_sigma_um_s2``).
        plan_times_s: the fixes still planned (default the scenario's schedule after the last fix).
        settings: estimation settings (default the scenario's).

    Returns:
        :class:`InFlightUpdate`.
    """
    t_start = time.perf_counter()
    settings = (settings or EstimationSettings()).resolved(scenario)
    T = scenario.maneuver.duration_s
    fixes, n_new, n_rep = merge_downlink(state, measurements, T)
    obs_all = observations(scenario, fixes)
    timings = {}
    if state is None:
        # the first downlink: the full fit (arc continuation from the prior centre) starts the chain
        t0 = time.perf_counter()
        first = gauss_newton_fit(scenario, obs_all, settings, modelling_error=True)
        spec = prior_spec(scenario, obs_all.times_s, obs_all.positions_m, names=first.parameters)
        free = np.array([k != "fixed" for k in spec.kinds])
        state = ChainState.empty(first.parameters, free, spec.sigma[free], first.summary.mean,
                                 campaign_boundaries_s(T))
        timings["first_fit_s"] = time.perf_counter() - t0
    # a downlink that more than doubles the arc is taken in steps that each at most double it (the
    # growth of the arc continuation, from the previous estimate)
    ends, last = [], float(state.times_s[-1]) if state.times_s.size else 0.0
    while last and last * GROWTH < obs_all.times_s[-1] / 1.25:
        last *= GROWTH
        ends.append(int(np.searchsorted(obs_all.times_s, last + 1e-6)))
    ends = [k for k in ends if k > state.times_s.size] + [obs_all.count]
    t0 = time.perf_counter()
    screened_t, screened_chi2 = [], []
    for k in ends:
        obs_k = obs_all if k == obs_all.count else obs_all.subset(np.arange(k))
        fit = sequential_fit(scenario, obs_k, settings, state)
        state = fit["state"]
        c = fit["new_fix_chi2"]  # this step's new fixes, whitened after it
        screened_t.append(obs_k.times_s[obs_k.count - c.size:])
        screened_chi2.append(c)
    timings["update_s"] = time.perf_counter() - t0
    post = _posterior(scenario, obs_all, settings, fit, time.perf_counter() - t_start)
    t0 = time.perf_counter()
    plan = scenario.uniform_times_s() if plan_times_s is None else np.asarray(plan_times_s, dtype=float)
    plan = plan[plan > obs_all.times_s[-1] + 1e-6]
    pred = remaining_plan(scenario, state, obs_all.covariance_m2, plan, degree=settings.degree,
                          step_s=settings.step_s, compiled=settings.compiled)
    timings["prediction_s"] = time.perf_counter() - t0
    thr = pred["thrusts"]
    target = scenario.design.target_sigma_um_s2 if target_sigma_um_s2 is None else target_sigma_um_s2
    if target is not None and not target > 0:
        raise ValueError(f"target_sigma_um_s2: expected a positive 1-sigma in um/s^2, got {target!r}")
    now = {n: post.estimate(n)[1] for n in thr}
    curve = {n: pred["curve_sigma"][:, pred["parameters"].index(n)] for n in thr}
    verdict = target_verdict(now, {n: pred["sigma_final"][n] for n in thr}, pred["curve_times_s"], curve, target)
    downlink = {"new_fixes": n_new, "repeated_fixes": n_rep, "fixes_so_far": obs_all.count,
                "last_fix_h": float(obs_all.times_s[-1] / 3600.0), "stages": len(ends),
                "worst_new_fix_chi2": float(np.max(np.concatenate(screened_chi2), initial=0.0)),
                "flagged_new_fixes": _flagged(np.concatenate(screened_t), np.concatenate(screened_chi2),
                                              settings.outlier_sigma)}
    state.updates.append({"last_fix_h": downlink["last_fix_h"], "fixes": obs_all.count,
                          "update_s": round(timings["update_s"], 3)})
    timings["total_s"] = time.perf_counter() - t_start
    return InFlightUpdate(post, state, pred, verdict, downlink, timings)
