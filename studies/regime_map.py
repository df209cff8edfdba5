"""Regime map: when is the analytic Clohessy-Wiltshire designer (seed 001, white GPS noise)
enough, and when does the modelling error of the full dynamics decide the design?

For ``seed000-calibrated`` and ``single-segment`` (with the seed000-calibrated ``[inference]``
kernel copied in: 425 km / 52 deg, 10 h, 5 h firing, 50 measurements) and at each point of

* the GPS noise sigma_m in {0.3, 1, 3.33, 10, 30, 100} m at the scenario's count, and
* the measurement count in {20, 50, 97, 200} at sigma_m = 3.33 m (``measurements.count``:
  uniform over the period; the minimum spacing scaled with the uniform spacing where the
  count exceeds the scenario's, :func:`point_scenario`),

three schedules -- uniform, CW-optimised (``schedule``, default model) and full-optimised
(``schedule(sc, model=full_model(sc))``) -- are simulated on brahe truth and inferred
(linearised, the scenario's kernel) for a few noise seeds; the mean inferred sigma(a1) is
recorded with both designers' predicted sigma(a1) of every schedule.  One JSON per point
in ``OUT/points`` (skipped when present: resumable); then ``regime_map.json``,
``regime_map.csv``, ``regime_map.png`` and ``regime_table.md``.

The CW design "stops being enough" at a sigma_m where its schedule infers worse than uniform
*and* its own prediction is more than 2x too optimistic (inferred / predicted > 2).

    python studies/regime_map.py [--seeds 3] [--out studies/out/regime_map]
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from oed.results import read_json, write_csv, write_json
from oed.scenario import load_scenario, scenario_from_dict

SIGMAS_M = (0.3, 1.0, 3.3333333333333335, 10.0, 30.0, 100.0)
COUNTS = (20, 50, 97, 200)
COUNT_SIGMA_M = 3.3333333333333335
SCHEDULES = ("uniform", "cw", "full")
DESIGNERS = ("cw", "full")
OPTIMISM = 2.0
"""The CW prediction is "too optimistic" when the inferred sigma exceeds it by this factor."""


def base_scenarios() -> dict:
    """``{name: Scenario}``: seed000-calibrated and single-segment with its kernel tables."""
    cal = load_scenario("seed000-calibrated")
    raw = copy.deepcopy(load_scenario("single-segment").raw)
    raw["inference"] = copy.deepcopy(cal.raw["inference"])
    raw["name"] = "single-segment-calibrated"
    return {"seed000-calibrated": cal, "single-segment": scenario_from_dict(raw, source="single-segment + kernel")}


def point_scenario(sc, sigma_m: float, count: int):
    """The scenario at one point: GPS noise ``sigma_m`` (m per axis) and ``count`` uniform
    measurements over the period; the minimum spacing (min) is the scenario's, scaled by
    (uniform spacing at ``count``) / (at the scenario's count) where that is smaller."""
    d = copy.deepcopy(sc.raw)
    m = d["measurements"]
    base_count = sc.measurement_count
    for k in ("count", "interval_min", "times_s"):
        m.pop(k, None)
    m["count"] = int(count)
    m["sigma_m"] = float(sigma_m)
    m["min_spacing_min"] = sc.measurements.min_spacing_min * min(1.0, (base_count - 1) / (count - 1))
    return scenario_from_dict(d, source=f"{sc.name} sigma {sigma_m:g} m, {count} measurements")


def points(scenarios: dict) -> list[tuple[str, float, int]]:
    """``(scenario, sigma_m, count)`` of the map, the sigma sweeps first, shared points once."""
    out = []
    for name, sc in scenarios.items():
        out += [(name, s, sc.measurement_count) for s in SIGMAS_M]
    for name, sc in scenarios.items():
        out += [(name, COUNT_SIGMA_M, n) for n in COUNTS if (name, COUNT_SIGMA_M, n) not in out]
    return out


def point_file(out: Path, name: str, sigma_m: float, count: int) -> Path:
    return out / "points" / f"{name}__sigma{sigma_m:.4g}m__{count}.json"


def run_point(sc, seeds: int) -> dict:
    """Design, predict and infer one point (see the module docstring).

    Args:
        sc: the point's scenario (:func:`point_scenario`).
        seeds: noise seeds of the brahe truth per schedule (inferred sigma is their mean).

    Returns:
        dict: per schedule the times, segments, angles, inferred a1 means/sigmas per seed and
        their mean sigma, and each designer's predicted sigma(a1) (um/s^2); wall times (s).
    """
    from inference.estimation.methods import infer
    from inference.information.design import full_model
    from inference.truth.simulate import simulate_truth
    from inference.workflows.montecarlo import scheduled_raw
    from oed.design.problem import design_problem
    from oed.design.schedule import schedule

    t0 = time.perf_counter()
    cw = schedule(sc, figures=False)
    t_cw = time.perf_counter()
    model = full_model(sc)
    full = schedule(sc, model=model, figures=False)
    t_full = time.perf_counter()
    problem = design_problem(sc)
    layouts = {"uniform": {"measurement_times_s": sc.uniform_times_s(), "segments_h": sc.maneuver.segments_s / 3600.0},
               "cw": {k: cw[k] for k in ("measurement_times_s", "segments_h")},  # the scenario's thrust angles
               "full": {k: full[k] for k in ("measurement_times_s", "segments_h", "thrust_pitch_deg", "thrust_yaw_deg")}}
    res = {"source": sc.source, "sigma_m": sc.measurements.sigma_m, "count": sc.measurement_count,
           "min_spacing_min": sc.measurements.min_spacing_min, "seeds": seeds, "schedules": {},
           "design_wall_time_s": {"cw": t_cw - t0, "full": t_full - t_cw}}
    for key, lay in layouts.items():
        ssc = scenario_from_dict(scheduled_raw(sc, lay), source=f"{sc.name} {key}")
        tau, seg = ssc.uniform_times_s(), ssc.maneuver.segments_s
        ang = ssc.maneuver.thrust_angles_deg
        ti = time.perf_counter()
        est, error = [], None
        for s in range(seeds):
            truth = simulate_truth(ssc, seed=s, times_s=tau)
            try:
                post = infer(ssc, truth.measurements(), method="linearized", progress=False, residuals=False,
                             threads=1)
            except ValueError as exc:  # a schedule the inference cannot start from: recorded, not dropped
                error = str(exc)
                break
            est.append(post.estimate("a1"))
        mean, sig = np.array(est).T if est and error is None else (np.array([]), np.array([]))
        res["schedules"][key] = {
            "measurement_times_s": tau, "segments_h": seg / 3600.0, "angles_deg": ang,
            "a1_mean_um_s2": mean, "a1_sigma_um_s2": sig, "inference_error": error,
            "sigma_inferred": float(sig.mean()) if error is None else None,
            "error_over_sigma": (mean - sc.maneuver.true_acceleration_um_s2[0]) / sig,
            "predicted": {"cw": problem.sigma(tau, seg)["a1"], "full": model.sigma(tau, seg, ang)["a1"]},
            "inference_wall_time_s": time.perf_counter() - ti}
    res["wall_time_s"] = time.perf_counter() - t0
    return res


def regime_rows(results: list[dict]) -> list[dict]:
    """The sigma sweep of each scenario as table rows: inferred sigma(a1) per schedule, the
    designers' predictions of their own optimum, and whether the CW design is enough."""
    rows = []
    for r in results:
        s = r["schedules"]
        cw_inf, uni_inf = s["cw"]["sigma_inferred"], s["uniform"]["sigma_inferred"]
        known = cw_inf is not None and uni_inf is not None  # None: the inference failed on that schedule
        ratio = cw_inf / s["cw"]["predicted"]["cw"] if cw_inf is not None else None
        worse = cw_inf > uni_inf if known else None
        rows.append({"scenario": r["name"], "sigma_m": r["sigma_m"], "count": r["count"],
                     "uniform": uni_inf, "cw": cw_inf, "full": s["full"]["sigma_inferred"],
                     "cw_predicted": s["cw"]["predicted"]["cw"], "full_predicted": s["full"]["predicted"]["full"],
                     "cw_optimism": ratio, "cw_worse_than_uniform": worse,
                     "cw_enough": not (worse and ratio > OPTIMISM) if known else None,
                     "max_abs_z": {k: float(np.max(np.abs(v["error_over_sigma"]))) if len(v["error_over_sigma"])
                                   else None for k, v in s.items()}})
    return rows


def threshold(rows: list[dict]) -> float | None:
    """The largest sigma_m (m) of a scenario's sweep where the CW design is not enough."""
    bad = [r["sigma_m"] for r in rows if r["cw_enough"] is False]
    return max(bad) if bad else None


def markdown_table(rows: list[dict], seeds: int) -> str:
    lines = [f"sigma(a1) in um/s^2, inferred: linearised on brahe truth, mean over {seeds} noise seeds; predicted: "
             "each designer on its own optimum. CW enough = not (CW-optimised infers worse than uniform and "
             f"inferred / CW-predicted > {OPTIMISM:g}). The last column: the largest |mean - true| / sigma "
             "over the seeds (> 5: the fit did not converge to the truth).", "",
             "| scenario | sigma_m (m) | m | uniform | CW-opt | full-opt | CW pred. | full pred. | "
             "CW-opt inferred / CW pred. | CW enough | max abs(error)/sigma uniform / CW / full |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    def num(x, fmt=".4g"):
        return "inference failed" if x is None else format(x, fmt)

    for r in rows:
        lines.append(f"| {r['scenario']} | {r['sigma_m']:.3g} | {r['count']} | {num(r['uniform'])} | {num(r['cw'])} | "
                     f"{num(r['full'])} | {r['cw_predicted']:.4g} | {r['full_predicted']:.4g} | "
                     f"{num(r['cw_optimism'], '.2f')} | "
                     f"{ {True: 'yes', False: 'no', None: 'n/a'}[r['cw_enough']]} | "
                     + " / ".join("-" if r["max_abs_z"][k] is None else f"{r['max_abs_z'][k]:.1f}" for k in SCHEDULES)
                     + " |")
    lines.append("")
    for name in dict.fromkeys(r["scenario"] for r in rows):
        mine = [r for r in rows if r["scenario"] == name]
        t, undecided = threshold(mine), [f"{r['sigma_m']:.3g}" for r in mine if r["cw_enough"] is None]
        lines.append(f"- {name}: " + ("the CW design is enough at every sigma_m of the sweep" if t is None else
                                      f"the CW design stops being enough at sigma_m <= {t:.3g} m")
                     + (f" (undecided at {', '.join(undecided)} m: the inference failed)" if undecided else ""))
    return "\n".join(lines) + "\n"


def plot(path: Path, results: list[dict], scenarios: dict):
    """sigma(a1) against sigma_m (top) and the count (bottom), one column per scenario."""
    from inference.workflows.figures import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(2, len(scenarios), figsize=(5.5 * len(scenarios), 8), squeeze=False)
    style = {"uniform": ("k", "o", "uniform"), "cw": ("tab:blue", "s", "CW-optimised"),
             "full": ("tab:red", "^", "full-optimised")}
    for j, (name, sc) in enumerate(scenarios.items()):
        mine = [r for r in results if r["name"] == name]
        base = sc.measurement_count
        for i, (axis, sel, label) in enumerate((
                ("sigma_m", [r for r in mine if r["count"] == base], "GPS noise sigma_m, m"),
                ("count", [r for r in mine if abs(r["sigma_m"] - COUNT_SIGMA_M) < 1e-9], "measurement count"))):
            sel = sorted(sel, key=lambda r: r[axis])
            ax, x = axes[i, j], [r[axis] for r in sel]
            if not sel:
                continue
            for key, (c, mk, lab) in style.items():
                ax.plot(x, [r["schedules"][key]["sigma_inferred"] or np.nan for r in sel], marker=mk, color=c,
                        label=f"{lab}, inferred")
            ax.plot(x, [r["schedules"]["cw"]["predicted"]["cw"] for r in sel], "--", color="tab:blue",
                    label="CW designer's prediction (CW-opt)")
            ax.plot(x, [r["schedules"]["full"]["predicted"]["full"] for r in sel], ":", color="tab:red",
                    label="full designer's prediction (full-opt)")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(label)
            ax.set_ylabel("sigma(a1), um/s^2")
            ax.set_title(f"{name}: " + (f"{base} measurements" if axis == "sigma_m" else f"sigma_m {COUNT_SIGMA_M:.3g} m"),
                         fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    save_figure(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="noise seeds per schedule (default 3)")
    ap.add_argument("--out", default="studies/out/regime_map")
    ap.add_argument("--scenarios", default="seed000-calibrated,single-segment",
                    help="comma-separated subset of seed000-calibrated, single-segment")
    ap.add_argument("--report", action="store_true",
                    help="compute nothing: write the figure and table from the points already in OUT/points")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        raise SystemExit(f"--seeds: expected a positive integer, got {args.seeds}")
    scenarios = base_scenarios()
    wanted = args.scenarios.split(",")
    unknown = [n for n in wanted if n not in scenarios]
    if unknown:
        raise SystemExit(f"--scenarios: unknown {', '.join(unknown)}; expected some of {', '.join(scenarios)}")
    scenarios = {n: scenarios[n] for n in wanted}
    out = Path(args.out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    results = []
    todo = points(scenarios)
    for name, sigma_m, count in tqdm(todo, desc="regime map", unit="point"):
        f = point_file(out, name, sigma_m, count)
        if f.exists():
            r = read_json(f)
            if r["seeds"] != args.seeds:
                raise SystemExit(f"{f}: computed with {r['seeds']} seeds, not {args.seeds}; use another --out")
        elif args.report:
            continue
        else:
            r = {"name": name, **run_point(point_scenario(scenarios[name], sigma_m, count), args.seeds)}
            write_json(f, r)
        results.append(r)
    rows = []
    for name, sc in scenarios.items():
        rows += regime_rows([r for r in results if r["name"] == name and r["count"] == sc.measurement_count])
    write_json(out / "regime_map.json", {"seeds": args.seeds, "rows": rows, "points": results})
    keys = ["scenario", "sigma_m", "count", "schedule", "sigma_inferred", "predicted_cw", "predicted_full",
            "wall_time_s"]
    write_csv(out / "regime_map.csv", keys, ([r["name"], r["sigma_m"], r["count"], k, s["sigma_inferred"],
                                              s["predicted"]["cw"], s["predicted"]["full"], r["wall_time_s"]]
                                             for r in results for k, s in r["schedules"].items()))
    (out / "regime_table.md").write_text(markdown_table(rows, args.seeds))
    plot(out / "regime_map.png", results, scenarios)
    print((out / "regime_table.md").read_text())
    print(f"{len(results)} of {len(todo)} points; their wall time {sum(r['wall_time_s'] for r in results):.0f} s -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
