"""The in-flight loop: a campaign flown downlink by downlink on brahe truths, updated after each
downlink and either kept on its pre-launch plan or re-planned.

Each truth draws a RAAN and a noise seed; its thrusts are the plan's nominal ones times
``--thrust-scale`` (default 0.8: 20 % low). brahe simulates fixes every minute over the whole
campaign once per truth, and each strategy downlinks the ones its plan asks for:

* ``fixed``: the scenario's schedule (uniform), updated after every downlink;
* ``replanned``: after every downlink, ``replan`` with the same number of fixes still to come
  (the fixes may move, not grow) and the best candidate flown until the next downlink.

Per truth and downlink it records every thrust's estimate, sigma and normalised error (thrusts
whose firing has ended), the predicted end-of-campaign sigma, and the time the target is first
met (every thrust).  The target defaults to the largest final thrust sigma the pre-launch plan
predicts at the nominal thrusts, plus 5 %.  The summary gives the predicted against the realised
final sigma after each downlink (mean ratio over the truths), the normalised errors' mean, std
and coverage, and the time to the target of each strategy.  Resumable: one JSON per truth in
``OUT/truths``.

    python studies/inflight_loop.py [--scenario campaign-4day] [--interval-min 10] [--truths 20]
        [--downlink-h 24] [--thrust-scale 0.8] [--target S] [--out studies/out/inflight_loop]
"""

from __future__ import annotations

import argparse
import copy
import json
import sys

import numpy as np

from inference.information.chained_prediction import predict_chained
from inference.truth.simulate import simulate_truth
from inference.workflows.auto_kernel import resolve_kernel
from inference.workflows.figures import pyplot, save_figure
from inference.workflows.inflight import update
from inference.workflows.montecarlo import summarize_normalized_errors
from inference.workflows.replan import replan
from oed.measurements import MeasuredPositions
from oed.parameters import is_thrust
from oed.results import output_dir, write_json
from oed.scenario import load_scenario, scenario_from_dict

STRATEGIES = ("fixed", "replanned")


def base_scenario(name: str, interval_min: float):
    """The campaign with its modelling error resolved and its fix interval set."""
    sc, _ = resolve_kernel(load_scenario(name))
    raw = copy.deepcopy(sc.raw)
    raw["measurements"] = {**raw["measurements"], "interval_min": float(interval_min)}
    raw["measurements"].pop("count", None)
    return scenario_from_dict(raw, source=f"{name} at {interval_min:g} min")


def truth_scenarios(base, raan_deg: float, thrust_scale: float):
    """``(inference scenario, truth scenario)`` of one truth: the RAAN moved in both; the truth's
    thrusts scaled and its fixes every minute."""
    raw = copy.deepcopy(base.raw)
    raw["orbit"] = {**raw["orbit"], "raan_deg": float(raan_deg)}
    inf = scenario_from_dict(raw, source=f"{base.name} at RAAN {raan_deg:.1f}")
    traw = copy.deepcopy(raw)
    traw["maneuver"] = {**traw["maneuver"], "true_acceleration_um_s2":
                        [thrust_scale * a for a in base.maneuver.true_acceleration_um_s2]}
    traw["maneuver"].pop("campaign", None)
    traw["maneuver"]["segments_h"] = [list(s) for s in base.maneuver.segments_h]
    traw["measurements"] = {**traw["measurements"], "interval_min": 1.0}
    return inf, scenario_from_dict(traw, source="truth")


def fly(inf, truth, strategy: str, downlinks_s, target: float) -> list[dict]:
    """One strategy on one truth: a record per downlink."""
    T = inf.maneuver.duration_s
    dense_t = truth.times_s
    plan = inf.uniform_times_s()
    state, prev, out = None, -1.0, []
    thr_true = dict(zip([n for n in inf.model_parameters.estimated().names if is_thrust(n)],
                        truth.accelerations_um_s2))
    ends = inf.maneuver.segments_s[:, 1]
    for t_d in downlinks_s:
        take = plan[(plan > prev + 1e-6) & (plan <= t_d + 1e-6)]
        idx = np.searchsorted(dense_t, take - 1e-6)
        if not np.allclose(dense_t[idx], take, atol=1e-6):
            raise ValueError("a planned fix is not on the truth's one-minute grid")
        fixes = MeasuredPositions(take, truth.measured_positions_m[idx], f"downlink to {t_d / 3600:g} h")
        u = update(inf, fixes, state=state, target_sigma_um_s2=target, plan_times_s=plan[plan > t_d + 1e-6])
        state, prev = u.state, t_d
        rec = {"downlink_h": t_d / 3600.0, "update_s": u.timings_s["update_s"], "prediction_s":
               u.timings_s["prediction_s"], "thrusts": {}}
        for k, (n, a) in enumerate(thr_true.items()):
            m, s = u.posterior.estimate(n)
            rec["thrusts"][n] = {"mean": m, "sigma": s, "true": a, "flown": bool(ends[k] <= t_d + 1e-6),
                                 "z": (m - a) / s, "predicted_final": u.prediction["sigma_final"][n]}
        rec["target_met"] = all(v["sigma"] <= target for v in rec["thrusts"].values())
        rec["target_answer"] = u.target["answer"]
        if strategy == "replanned" and t_d < T - 1e-6:
            r = replan(inf, state, target_sigma_um_s2=target, levers=("fixes",))
            best = next(c for c in r["candidates"] if c["name"] == r["best"])
            if best["name"] != "stop now":
                plan = np.concatenate([plan[plan <= t_d + 1e-6], np.asarray(best["times_s"], dtype=float)])
            rec["replan"] = {"best": r["best"], "answer": r["answer"], "seconds": r["wall_time_s"]}
        out.append(rec)
    return out


def summarize(results: list[dict], target: float) -> dict:
    summary = {"truths": len(results), "target_sigma_um_s2": target, "strategies": {}}
    for strat in STRATEGIES:
        runs = [r[strat] for r in results]
        n_d = len(runs[0])
        ratios, z, first = [], [], []
        for run in runs:
            final = run[-1]["thrusts"]
            ratios.append([np.mean([d["thrusts"][n]["predicted_final"] / final[n]["sigma"] for n in final])
                           for d in run])
            z += [v["z"] for d in run for v in d["thrusts"].values() if v["flown"]]
            met = [d["downlink_h"] for d in run if d["target_met"]]
            first.append(met[0] if met else np.inf)
        ratios = np.asarray(ratios)
        reached = np.isfinite(first)
        summary["strategies"][strat] = {
            "predicted_over_realised_final_sigma": {f"{runs[0][k]['downlink_h']:g} h": float(ratios[:, k].mean())
                                                    for k in range(n_d)},
            "normalized_errors": summarize_normalized_errors(z),
            "time_to_target_h": {"mean_where_reached": float(np.mean(np.asarray(first)[reached])) if reached.any()
                                 else None, "reached": int(reached.sum())},
            "final_largest_sigma": float(np.mean([max(v["sigma"] for v in run[-1]["thrusts"].values())
                                                  for run in runs])),
        }
    return summary


def figure(results, summary, path):
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for strat, color in zip(STRATEGIES, ("C0", "C1")):
        s = summary["strategies"][strat]
        h = [float(k[:-2]) for k in s["predicted_over_realised_final_sigma"]]
        axes[0].plot(h, list(s["predicted_over_realised_final_sigma"].values()), "o-", color=color, label=strat)
        z = [v["z"] for r in results for d in r[strat] for v in d["thrusts"].values() if v["flown"]]
        axes[1].hist(z, bins=20, range=(-4, 4), histtype="step", density=True, color=color, label=strat)
        big = np.array([[max([v["sigma"] for v in d["thrusts"].values() if v["flown"]] or [np.nan])
                         for d in r[strat]] for r in results])
        axes[2].plot(h, np.nanmedian(big, axis=0), "o-", color=color, label=strat)
    xs = np.linspace(-4, 4, 200)
    axes[1].plot(xs, np.exp(-xs**2 / 2) / np.sqrt(2 * np.pi), "k:", lw=1, label="N(0, 1)")
    axes[0].axhspan(0.9, 1.1, color="0.9")
    axes[0].set(xlabel="downlink, h", ylabel="predicted / realised final sigma", title="the end predicted in flight")
    axes[1].set(xlabel="(estimate - truth) / sigma", title="the update's error bar")
    axes[2].axhline(summary["target_sigma_um_s2"], color="k", ls="--", lw=1, label="target")
    axes[2].set(xlabel="downlink, h", ylabel="largest flown-thrust sigma, um/s^2",
                title="toward the target (median over truths)")
    for ax in axes:
        ax.legend(fontsize=7)
    return save_figure(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="campaign-4day")
    ap.add_argument("--interval-min", type=float, default=10.0, help="the plan's fix interval, min")
    ap.add_argument("--truths", type=int, default=20)
    ap.add_argument("--first", type=int, default=0,
                    help="fly only the truths from this index on (a shard: several processes share --out, "
                         "each with its own --first/--truths range; a run over all of them then summarises)")
    ap.add_argument("--downlink-h", type=float, default=24.0)
    ap.add_argument("--thrust-scale", type=float, default=0.8)
    ap.add_argument("--target", type=float, default=None, help="target thrust sigma, um/s^2")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="studies/out/inflight_loop")
    a = ap.parse_args(argv)
    if not 0 <= a.first < a.truths:
        ap.error(f"--first: expected an index in [0, {a.truths - 1}] (below --truths), got {a.first}")
    out = output_dir(a.out)
    base = base_scenario(a.scenario, a.interval_min)
    T = base.maneuver.duration_s
    downlinks = np.arange(a.downlink_h * 3600.0, T + 1e-6, a.downlink_h * 3600.0)
    if downlinks[-1] < T - 1e-6:
        downlinks = np.append(downlinks, T)
    target = a.target
    if target is None:
        pre = predict_chained(base)
        target = 1.05 * max(v for n, v in pre["sigma"].items() if is_thrust(n))
        print(f"target: the pre-launch plan's largest final thrust sigma + 5 %: {target:.4f} um/s^2", flush=True)
    rng = np.random.default_rng(a.seed)
    draws = [(float(rng.uniform(0, 360)), int(rng.integers(1, 2**31 - 1))) for _ in range(a.truths)]
    (out / "truths").mkdir(exist_ok=True)
    results = []
    from tqdm import tqdm

    for i, (raan, seed) in enumerate(tqdm(draws, desc="truths", file=sys.stderr)):
        if i < a.first:
            continue
        f = out / "truths" / f"{i:03d}.json"
        if f.exists():
            results.append(json.loads(f.read_text()))
            continue
        inf, tsc = truth_scenarios(base, raan, a.thrust_scale)
        truth = simulate_truth(tsc, seed=seed)
        rec = {"raan_deg": raan, "seed": seed}
        for strat in STRATEGIES:
            rec[strat] = fly(inf, truth, strat, downlinks, target)
        write_json(f, rec)
        results.append(json.loads(f.read_text()))
    summary = summarize(results, target)
    write_json(out / "summary.json", summary)
    figure(results, summary, out / "inflight_loop.png")
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
