"""``thrust-oed verify --model full``: the full-dynamics designer's predicted posterior
against the inference on brahe truth data, for the uniform and the optimised schedule.

:func:`inference.information.design.full_model` predicts the posterior 1-sigma of every
estimated parameter for any measurement times, segment layout and thrust direction, with
the scenario's Gaussian-process modelling error in R (seed 001 Eq. 6 with a dense R, seed
000 Eq. 10 kernel, Section 6 priors), linearised about the nominal trajectory.  The check
repeats what a user would do with the design: for ``draws`` truth/noise seeds brahe
simulates the measurements at the schedule (seed 000 Section 4) and the linearised
inference (Gauss-Newton with the same kernel and priors,
:func:`inference.estimation.linearized.linearized`) estimates the parameters; for the
first ``ensemble_draws`` seeds also the ensemble Kalman update (seed 000 Algorithm 1).

What it reports per schedule and acceleration parameter: the predicted sigma, the mean
inferred sigma per method, their ratio predicted / inferred (inside the
:data:`AGREEMENT` band or not) and the normalised errors ``(estimate - true) / sigma``;
and optimised against uniform: the ratio of the mean inferred sigmas and the paired
per-draw change.  Every draw is a sample of
:func:`inference.workflows.campaign.run_campaign` (written when it finishes; a re-run
resumes).  ``ok`` is False when a ratio leaves the band, a draw failed or a Gauss-Newton
fit did not converge.

The normalised errors on one fixed orbit are not independent draws of the model error:
every seed flies the same ground track, so the gravity-truncation error is one realisation
shared by all of them and shifts their mean (docs/how-to/monte-carlo.md, "Fixed orbit or RAAN?").
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from inference.estimation.settings import check_ensemble_size
from inference.workflows.campaign import check_executor, run_campaign
from inference.workflows.figures import pyplot, save_figure
from inference.workflows.verify import optimized_schedule
from oed.parameters import parameter_group
from oed.results import output_dir, plain, write_csv, write_json
from oed.scenario import Scenario, load_scenario, scenario_from_dict

__all__ = [
    "AGREEMENT",
    "SCHEDULES",
    "format_verify_full",
    "layout_scenario",
    "run_draw",
    "schedule_layout",
    "verify_full",
]

AGREEMENT = 0.10
"""Largest accepted relative difference between the predicted and the inferred sigma."""
SCHEDULES = ("uniform", "optimized")
_METHODS = ("linearized", "ensemble")


def schedule_layout(sc: Scenario, result: dict) -> dict:
    """The measurement times and thrust layout of a ``schedule --model full`` result,
    checked against the scenario.

    Args:
        sc: the scenario the schedule is verified on.
        result: the content of ``result.json`` (``model``, ``measurement_times_s``,
            ``segments_h``, ``thrust_pitch_deg``, ``thrust_yaw_deg``).

    Returns:
        ``{"tau_s" (m,), "segments_s" (n, 2), "angles_deg" (n, 2): pitch, yaw}``.

    Raises:
        ValueError: not a full-model result, or a layout that does not fit ``sc`` (times
            outside the maneuver, another measurement count, another number of segments).
    """
    if result.get("model") != "full":
        raise ValueError(f"schedule: expected a result.json of `thrust-oed schedule --model full` (model 'full'), "
                         f"got model {result.get('model')!r}")
    tau, seg = optimized_schedule(sc, result)
    m = sc.uniform_times_s().size
    if tau.size != m:
        raise ValueError(f"schedule measurement_times_s: expected the {m} measurements of scenario '{sc.name}', "
                         f"got {tau.size}")
    n = sc.maneuver.n_segments
    angles = []
    for key in ("thrust_pitch_deg", "thrust_yaw_deg"):
        a = np.asarray(result.get(key, getattr(sc.maneuver, key)), dtype=float).reshape(-1)
        if a.size != n or not np.all(np.isfinite(a)):
            raise ValueError(f"schedule {key}: expected {n} finite angle(s) in deg (one per segment of scenario "
                             f"'{sc.name}'), got {', '.join(f'{x:g}' for x in a)}")
        angles.append(a)
    return {"tau_s": tau, "segments_s": seg, "angles_deg": np.stack(angles, axis=1)}


def layout_scenario(sc: Scenario, segments_s, angles_deg) -> Scenario:
    """The scenario with the given segments (s) and thrust pitch/yaw (deg) per segment."""
    seg_h = np.asarray(segments_s, dtype=float).reshape(-1, 2) / 3600.0
    ang = np.asarray(angles_deg, dtype=float).reshape(-1, 2)
    man = dataclasses.replace(sc.maneuver, segments_h=tuple(map(tuple, seg_h.tolist())),
                              thrust_pitch_deg=tuple(ang[:, 0].tolist()), thrust_yaw_deg=tuple(ang[:, 1].tolist()))
    return sc.replace(maneuver=man)


def _uniform_layout(sc: Scenario) -> dict:
    man = sc.maneuver
    return {"tau_s": sc.uniform_times_s(), "segments_s": man.segments_s,
            "angles_deg": man.thrust_angles_deg}


def _fit_record(post, true: dict) -> dict:
    """Estimate, sigma and normalised error of the accelerations, and the fit's chi^2 (in
    the method's metric: with the GP modelling error in R for the Gauss-Newton fit, white
    noise only for the ensemble, whose chi^2 is then no consistency test)."""
    names = [p for p in post.parameters if parameter_group(p) in ("drag", "thrust")]
    est = {p: post.estimate(p) for p in names}
    fit = post.fit or {}
    chi, bounds = fit.get("chi2_per_dof"), fit.get("chi2_per_dof_bounds_95")
    return {
        "estimate": {p: est[p][0] for p in names}, "sigma": {p: est[p][1] for p in names},
        "normalized_error": {p: (est[p][0] - true[p]) / est[p][1] for p in names},
        "chi2_per_dof": chi, "chi2_per_dof_bounds_95": bounds, "chi2_metric": fit.get("metric"),
        "chi2_in_band": None if chi is None or bounds is None else bool(bounds[0] <= chi <= bounds[1]),
        "converged": post.extra.get("converged"), "verdict": post.verdict["level"], "wall_time_s": post.wall_time_s,
    }


def run_draw(sample: dict) -> dict:
    """One truth/noise draw on one schedule: brahe measurements, the linearised inference
    and (if ``sample["ensemble"]``) the ensemble (module level, for the process pools)."""
    from inference.estimation.methods import infer
    from inference.truth.simulate import simulate_truth

    sc = layout_scenario(scenario_from_dict(sample["scenario_raw"]), sample["segments_s"], sample["angles_deg"])
    t0 = time.perf_counter()
    truth = simulate_truth(sc, seed=sample["seed"], times_s=np.asarray(sample["tau_s"], dtype=float))
    meas = truth.measurements()
    true = {"drag": float(truth.mean_along_track_drag_um_s2)}
    true.update({f"a{k + 1}": float(a) for k, a in enumerate(truth.accelerations_um_s2)})
    out = {"id": sample["id"], "schedule": sample["schedule"], "draw": sample["draw"], "seed": sample["seed"],
           "true": true, "truth_wall_time_s": time.perf_counter() - t0}
    out["linearized"] = _fit_record(infer(sc, meas, method="linearized", seed=sample["seed"], progress=False), true)
    out["ensemble"] = None
    if sample["ensemble"]:
        post = infer(sc, meas, method="ensemble", ensemble_size=sample["ensemble_size"], seed=sample["seed"],
                     progress=False, force=sample.get("force", False))
        out["ensemble"] = _fit_record(post, true)
    return out


def _summary(rows: list[dict], predicted: dict, names) -> dict:
    """Per parameter: predicted, mean inferred sigma per method, ratio and band, normalised errors."""
    out = {}
    for p in names:
        r = {"sigma_predicted": predicted[p]}
        for method in _METHODS:
            recs = [x[method] for x in rows if x.get(method)]
            s = np.array([x["sigma"][p] for x in recs])
            z = np.array([x["normalized_error"][p] for x in recs])
            if not recs:
                r[method] = None
                continue
            mean = float(s.mean())
            r[method] = {"draws": len(recs), "sigma_mean": mean, "sigma_std": float(s.std(ddof=1)) if s.size > 1 else None,
                         "ratio_predicted_to_inferred": predicted[p] / mean,
                         "within_band": bool(abs(predicted[p] / mean - 1.0) <= AGREEMENT),
                         "normalized_error_mean": float(z.mean()),
                         "normalized_error_std": float(z.std(ddof=1)) if z.size > 1 else None}
        out[p] = r
    return out


def _comparison(by_schedule: dict, names) -> dict:
    """Optimised against uniform: mean-sigma ratio and the paired per-draw change, per method."""
    out = {}
    for method in _METHODS:
        u = {x["draw"]: x[method] for x in by_schedule["uniform"] if x.get(method)}
        o = {x["draw"]: x[method] for x in by_schedule["optimized"] if x.get(method)}
        common = sorted(set(u) & set(o))
        if not common:
            continue
        out[method] = {}
        for p in names:
            su = np.array([u[d]["sigma"][p] for d in common])
            so = np.array([o[d]["sigma"][p] for d in common])
            change = 100.0 * (so / su - 1.0)
            mean = float(change.mean())
            out[method][p] = {
                "draws": len(common), "sigma_ratio_of_means": float(so.mean() / su.mean()),
                "paired_change_percent_mean": mean,
                "paired_change_percent_std": float(change.std(ddof=1)) if change.size > 1 else None,
                "draws_optimized_lower": int(np.sum(so < su)),
                "statement": f"optimised inferred sigma({p}) is {abs(mean):.2f} % {'below' if mean < 0 else 'above'} "
                             f"uniform over {len(common)} draws ({int(np.sum(so < su))} of {len(common)} lower)",
            }
    return out


def verify_full(scenario, schedule_result: dict | None = None, out="out/verify_full", draws: int = 20,
                ensemble_draws: int = 3, ensemble_size: int = 1000, seed: int = 0, executor: str = "serial",
                workers: int | None = None, progress: bool = True, model=None, force: bool = False) -> dict:
    """Run (or resume) the check and write ``verify_full.json``, ``draws.csv`` and
    ``verify_full.png`` into ``out``.

    Args:
        scenario: scenario or built-in name (its TOML document is shipped to the draws).
        schedule_result: a ``schedule --model full`` result (default: optimise now with
            :func:`oed.design.schedule.schedule` on the full model).
        out: output folder (re-use it to resume; the draws are in ``out/campaign``).
        draws: truth/noise draws per schedule (seeds ``seed .. seed + draws - 1``), >= 2.
        ensemble_draws: of those, how many also get the ensemble inference (0..draws).
        ensemble_size: members of that ensemble, >= 2.
        seed: first truth, noise and ensemble seed.
        executor, workers: :func:`inference.workflows.campaign.run_campaign`'s.
        model: a prebuilt :func:`inference.information.design.full_model` of ``scenario``.
        force: run the ensemble below its size floor
            (:func:`inference.estimation.settings.check_ensemble_size`).

    Returns:
        dict with per schedule the predicted sigmas and the :func:`_summary`, the
        optimised-vs-uniform comparison, the failed draws, ``warnings`` and ``ok``.
    """
    from inference.information.design import full_model
    from oed.design.schedule import schedule

    t0 = time.perf_counter()
    for name, value, low in (("draws", draws, 2), ("ensemble_draws", ensemble_draws, 0),
                             ("ensemble_size", ensemble_size, 2), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name}: expected an integer >= {low}, got {plain(value)}")
    if ensemble_draws > draws:
        raise ValueError(f"ensemble_draws: expected at most draws ({draws}), got {ensemble_draws}")
    check_executor(executor)
    sc = load_scenario(scenario)
    if ensemble_draws:
        check_ensemble_size(ensemble_size, 3 * sc.measurement_count, len(sc.model_parameters.estimated().names),
                            force=force, option="--ensemble")
    if not sc.raw:
        raise ValueError("scenario: verify --model full needs the scenario's TOML document (load it with load_scenario)")
    if schedule_result is not None:
        schedule_layout(sc, schedule_result)   # a bad result.json fails before the model is built
    if ensemble_draws:  # the ensemble's library builds on the second core while the model is built
        from inference.dynamics.precompile import start_compiles

        start_compiles(sc, ["ensemble"])
    model = full_model(sc) if model is None else model
    if schedule_result is None:
        schedule_result = schedule(sc, out=None, figures=False, model=model)
    layouts = {"uniform": _uniform_layout(sc), "optimized": schedule_layout(sc, schedule_result)}
    names = [p for p in model.names if parameter_group(p) in ("drag", "thrust")]
    predicted = {k: {p: v for p, v in model.sigma(L["tau_s"], L["segments_s"], L["angles_deg"]).items() if p in names}
                 for k, L in layouts.items()}
    samples = [{"id": f"{i:04d}-{k}", "schedule": k, "draw": i, "seed": seed + i, "ensemble": i < ensemble_draws,
                "ensemble_size": ensemble_size, "scenario_raw": sc.raw, **layouts[k],
                **({"force": True} if force else {})}
               for i in range(draws) for k in SCHEDULES]
    d = output_dir(out)
    from inference.dynamics.codegen import wait_compiles

    wait_compiles()  # before the draws (worker processes would wait on the build's lock)
    res = run_campaign(run_draw, samples, d / "campaign", executor=executor, workers=workers, progress=progress,
                       desc="verify --model full")
    rows = list(res.results.values())
    by_schedule = {k: [r for r in rows if r["schedule"] == k] for k in SCHEDULES}
    summary = {k: _summary(by_schedule[k], predicted[k], names) for k in SCHEDULES}
    warnings = [f"draw {sid} (seed {f.get('seed')}) failed" for sid, f in res.failed.items()]
    warnings += [f"{r['schedule']} draw {r['draw']}: the Gauss-Newton fit did not converge"
                 for r in rows if r["linearized"]["converged"] is False]
    warnings += [f"{r['schedule']} draw {r['draw']}: the {m} verdict is FAILED" for r in rows for m in _METHODS
                 if r.get(m) and r[m].get("verdict") == "FAILED"]
    for k in SCHEDULES:
        for p, s in summary[k].items():
            for method in _METHODS:
                if s[method] and not s[method]["within_band"]:
                    warnings.append(f"{k} {p}: predicted / inferred ({method}) sigma = "
                                    f"{s[method]['ratio_predicted_to_inferred']:.3f}, outside 1 +/- {AGREEMENT:g}")
    result = {
        "scenario": sc.name, "kernel": model.kernel, "draws": draws, "ensemble_draws": ensemble_draws,
        "ensemble_size": ensemble_size, "seed": seed, "agreement_band": AGREEMENT,
        "schedule": {"criterion": schedule_result.get("criterion"), "solver_status": schedule_result.get("solver_status"),
                     "measurement_times_s": layouts["optimized"]["tau_s"],
                     "segments_h": layouts["optimized"]["segments_s"] / 3600.0,
                     "thrust_pitch_deg": layouts["optimized"]["angles_deg"][:, 0],
                     "thrust_yaw_deg": layouts["optimized"]["angles_deg"][:, 1]},
        "predicted": predicted, "summary": summary, "comparison": _comparison(by_schedule, names),
        "chi2": {k: {m: _chi2_summary([r[m] for r in by_schedule[k] if r.get(m)]) for m in _METHODS} for k in SCHEDULES},
        "failed": {k: v.get("seed") for k, v in res.failed.items()}, "computed_now": len(res.computed),
        "reused": len(res.reused), "warnings": warnings, "ok": not warnings, "wall_time_s": time.perf_counter() - t0,
    }
    write_json(d / "verify_full.json", result)
    _write_csv(d / "draws.csv", rows)
    if rows:
        _plot(d / "verify_full.png", result, by_schedule, names)
    return result


def _chi2_summary(recs: list[dict]) -> dict | None:
    """Median chi^2/dof of the fits, how many inside their 95 % band, and the metric."""
    if not recs:
        return None
    return {"metric": recs[0]["chi2_metric"], "draws": len(recs),
            "median": float(np.median([r["chi2_per_dof"] for r in recs])),
            "in_band": sum(1 for r in recs if r["chi2_in_band"])}


def _write_csv(path: Path, rows: list[dict]) -> None:
    header = ["schedule", "draw", "seed", "method", "parameter", "true", "estimate", "sigma", "normalized_error",
              "chi2_per_dof", "chi2_in_band", "chi2_metric", "converged"]
    lines = []
    for r in rows:
        for method in _METHODS:
            rec = r.get(method)
            for p in (rec or {}).get("sigma", {}):
                lines.append([r["schedule"], r["draw"], r["seed"], method, p, r["true"][p], rec["estimate"][p],
                              rec["sigma"][p], rec["normalized_error"][p], rec["chi2_per_dof"], rec["chi2_in_band"],
                              rec["chi2_metric"], rec["converged"]])
    write_csv(path, header, lines)


def _plot(path: Path, result: dict, by_schedule: dict, names) -> None:
    """Bars of predicted and mean inferred sigma; predicted / inferred with the band; the
    per-draw inferred sigma relative to the uniform prediction."""
    plt = pyplot()
    fig, (ax, cx, bx) = plt.subplots(1, 3, figsize=(15, 4.2))
    width = 0.8 / (2 * 3)
    x = np.arange(len(names))
    for j, k in enumerate(SCHEDULES):
        s = result["summary"][k]
        bars = [("predicted", [s[p]["sigma_predicted"] for p in names])]
        bars += [(m, [s[p][m]["sigma_mean"] if s[p][m] else np.nan for p in names]) for m in _METHODS]
        for i, (label, y) in enumerate(bars):
            ax.bar(x + (3 * j + i - 2.5) * width, y, width, color=f"C{i}", alpha=1.0 if j else 0.5,
                   label=f"{k} {label}")
            if i:
                ratio = [s[p][label]["ratio_predicted_to_inferred"] if s[p][label] else np.nan for p in names]
                cx.plot(x + (2 * j + i - 2.5) * 0.15, ratio, "o" if j else "s", color=f"C{i}",
                        alpha=1.0 if j else 0.5, label=f"{k} {label}")
    ax.set_xticks(x, names)
    ax.set_ylabel("posterior sigma [um/s$^2$]")
    ax.set_title(f"{result['scenario']}: predicted vs mean inferred sigma", fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    cx.axhspan(1 - AGREEMENT, 1 + AGREEMENT, color="0.9", lw=0)
    cx.axhline(1.0, color="k", lw=0.8)
    cx.set_xticks(x, names)
    cx.set_ylabel("predicted / mean inferred sigma")
    cx.set_title(f"agreement (band 1 +/- {AGREEMENT:g})", fontsize=10)
    cx.legend(fontsize=7)
    for j, k in enumerate(SCHEDULES):
        rows = sorted(by_schedule[k], key=lambda r: r["draw"])
        for i, p in enumerate(names):
            ref = result["predicted"]["uniform"][p]
            bx.plot([r["draw"] for r in rows], [r["linearized"]["sigma"][p] / ref for r in rows],
                    "o-" if j else "s--", color=f"C{i}", ms=3, lw=0.8, label=f"{p} {k} (linearised)")
            ens = [r for r in rows if r.get("ensemble")]
            bx.plot([r["draw"] for r in ens], [r["ensemble"]["sigma"][p] / ref for r in ens], "x" if j else "+",
                    color=f"C{i}", ms=7)
            bx.axhline(result["predicted"][k][p] / ref, color=f"C{i}", ls=":" if j else "-.", lw=0.8)
    bx.set_xlabel("draw (x / +: ensemble; lines: predicted)")
    bx.set_ylabel("inferred sigma / predicted uniform sigma")
    bx.legend(fontsize=7)
    save_figure(fig, path)


def format_verify_full(result: dict) -> str:
    """The terminal table: predicted vs inferred sigma per schedule, then the comparison."""
    lines = [(f"{'schedule':9s} {'param':5s} {'predicted':>9s} {'linearised':>10s} {'ratio':>6s} "
              f"{'ensemble':>9s} {'ratio':>6s} {'z mean':>7s} {'z std':>6s}")]
    for k in SCHEDULES:
        for p, s in result["summary"][k].items():
            lin, ens = s["linearized"], s["ensemble"]
            if lin is None:
                continue
            e = (f"{ens['sigma_mean']:9.5f} {ens['ratio_predicted_to_inferred']:6.3f}" if ens else f"{'-':>9s} {'-':>6s}")
            zs = lin["normalized_error_std"]
            lines.append(f"{k:9s} {p:5s} {s['sigma_predicted']:9.5f} {lin['sigma_mean']:10.5f} "
                         f"{lin['ratio_predicted_to_inferred']:6.3f} {e} {lin['normalized_error_mean']:+7.2f} "
                         f"{zs if zs is None else format(zs, '6.2f')}")
    for method, per in result["comparison"].items():
        for p, c in per.items():
            lines.append(f"{method}: {c['statement']}; ratio of mean sigmas {c['sigma_ratio_of_means']:.4f}")
    for m in _METHODS:
        c = {k: result["chi2"][k][m] for k in SCHEDULES if result["chi2"][k][m]}
        if c:
            lines.append(f"{m} chi^2/dof ({next(iter(c.values()))['metric']}): " + "; ".join(
                f"{k} median {v['median']:.3g}, {v['in_band']} of {v['draws']} inside the 95 % band" for k, v in c.items()))
    return "\n".join(lines)
