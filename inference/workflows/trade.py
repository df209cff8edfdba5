"""``thrust-oed trade``: sweep one scenario quantity and see how the thrust sigma scales.

Each point is the scenario with one key changed and re-validated; the analytic posterior
sigma (seed 001, Eq. 6) is computed at the scenario's uniform schedule and, with
``optimize=True``, at the optimised one; with ``model="full"`` also the full-dynamics
model's (:func:`inference.information.design.full_model`: the scenario's GP modelling error
in R, seed 000 priors, linearised about the nominal trajectory) at the uniform schedule,
seconds per point where ``infer=True`` takes minutes.  A power law ``sigma = c * x^k`` is fitted on
log-log axes (seed 000, Figs. 11-13 report k ~ -0.8 for the maneuver length and ~0.05 for
the measurement interval).

Keys are dotted TOML keys (``maneuver.duration_h``, ``measurements.count``,
``measurements.interval_min``, ``measurements.sigma_m``, ``measurements.min_spacing_min``,
``orbit.altitude_km``, ``maneuver.true_acceleration_um_s2``) plus two derived ones:

* ``maneuver.duration_h``: the segments scale with the period (same fractions), as in
  seed 000 Section 7.2 where the thruster is on for the first half whatever the length;
* ``maneuver.segments``: the thrust-on span is split into that many equal segments.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np

from inference.workflows.figures import pyplot, save_figure
from oed.parameters import parameter_group
from oed.results import output_dir, plain, write_csv, write_json
from oed.scenario import (
    DESIGN_MODELS,
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
)

__all__ = ["parse_vary", "vary_scenario", "trade", "fit_power_law"]

SHARED_MODEL_KEYS = ("maneuver.duration_h", "measurements.interval_min", "measurements.count", "measurements.sigma_m")
"""Sweeps whose points differ only in the times, the segment layout and the GPS noise: with
``model="full"`` one full model (of the longest arc) serves them all.  For the duration the
shorter arcs are linearised about the longest arc's nominal trajectory (its thrust lasts
longer), a second-order difference (2e-6 relative on sigma(a1), 2 h against 4 h).  With
``kernel = "auto"`` every point's kernel is calibrated for its own orbit and arc
(:func:`inference.workflows.auto_kernel.resolve_kernel`), so a duration sweep shares no model."""

_KINDS = ("sigma_uniform", "sigma_optimized", "sigma_full", "sigma_inferred")
"""The sigma kinds of a point: analytic uniform / optimised, full model, inferred."""


def parse_vary(spec: str) -> tuple[str, list[float]]:
    """``"KEY=V1,V2,..."`` -> (key, values)."""
    if "=" not in spec:
        raise ScenarioError(f"--vary: expected KEY=V1,V2,..., got {spec!r}")
    key, vals = spec.split("=", 1)
    try:
        values = [float(v) for v in vals.split(",") if v.strip()]
    except ValueError:
        raise ScenarioError(f"--vary {key}: values must be numbers, got {vals!r}") from None
    if len(values) < 2:
        raise ScenarioError(f"--vary {key}: give at least two values")
    return key.strip(), values


def vary_scenario(sc: Scenario, key: str, value: float) -> Scenario:
    """The scenario with ``key`` set to ``value``, re-validated."""
    raw = copy.deepcopy(sc.raw)
    if not raw:
        raise ScenarioError("trade: the scenario has no TOML document to vary (load it with load_scenario)")
    if key == "maneuver.segments":
        n = int(value)
        if n != value or n < 1:
            raise ScenarioError(f"--vary maneuver.segments: expected whole numbers >= 1, got {value}")
        segs = sc.maneuver.segments_h
        a, b = segs[0][0], segs[-1][1]
        edges = np.linspace(a, b, n + 1)
        raw["maneuver"]["segments_h"] = [[float(edges[i]), float(edges[i + 1])] for i in range(n)]
        true = sc.maneuver.true_acceleration_um_s2
        if true is not None:
            raw["maneuver"]["true_acceleration_um_s2"] = [float(true[0])] * n
        return scenario_from_dict(raw, source=sc.source)
    if "." not in key:
        raise ScenarioError(f"--vary: expected a dotted key such as maneuver.duration_h, got {key!r}")
    table, name = key.split(".", 1)
    if table not in raw or not isinstance(raw[table], dict):
        raw.setdefault(table, {})
    if key == "maneuver.duration_h":
        old = sc.maneuver.duration_h
        raw["maneuver"]["segments_h"] = [[s * value / old, e * value / old] for s, e in sc.maneuver.segments_h]
        if "measurements" in raw and "times_s" in raw["measurements"]:
            raise ScenarioError("--vary maneuver.duration_h: the scenario lists explicit times_s; use count or interval_min")
    if key == "maneuver.true_acceleration_um_s2":
        raw["maneuver"][name] = [value] * sc.maneuver.n_segments
    elif key in ("measurements.count", "measurements.interval_min"):
        for other in ("count", "interval_min", "times_s"):
            raw["measurements"].pop(other, None)
        raw["measurements"][name] = int(value) if name == "count" else value
    elif key == "orbit.altitude_km" and "altitude_km" not in raw["orbit"]:
        raise ScenarioError("--vary orbit.altitude_km: the scenario's orbit is Keplerian; vary orbit.semi_major_axis_km")
    else:
        cur = raw[table].get(name)
        raw[table][name] = int(value) if isinstance(cur, int) and not isinstance(cur, bool) and value == int(value) else value
    return scenario_from_dict(raw, source=sc.source)


def fit_power_law(x, y) -> dict:
    """Least-squares fit of log y = log c + k log x; returns k, c and the fit's R^2."""
    lx, ly = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    k, lc = np.polyfit(lx, ly, 1)
    resid = ly - (lc + k * lx)
    r2 = 1.0 - resid.var() / ly.var() if ly.var() > 0 else 1.0
    return {"exponent": float(k), "coefficient": float(np.exp(lc)), "r2": float(r2)}


def _inferred_sigma(sc, ensemble_size: int, seed: int, method: str = "ensemble") -> dict:
    """Thrust/drag sigma of the full inference (seed 000) on brahe data for one point."""
    from inference.estimation.methods import infer
    from inference.truth.simulate import simulate_truth

    truth = simulate_truth(sc, seed=seed)
    post = infer(sc, truth.measurements(), ensemble_size=ensemble_size, seed=seed, method=method, progress=False,
                 residuals=False)
    return {p: post.estimate(p)[1] for p in post.parameters if parameter_group(p) in ("drag", "thrust")}


def _reported_parameters(scenarios, parameters, infer: bool) -> list[str]:
    """The parameters the trade reports: ``parameters`` (checked: a parameter of every
    point, and drag or a thrust with ``infer``) or the drag and thrusts of the first point."""
    if not parameters:
        return scenarios[0].design_parameters.accelerations
    names = list(parameters)
    for s in scenarios:
        have = s.design_parameters.names
        missing = [p for p in names if p not in have]
        if missing:
            raise ValueError(f"--parameters: {', '.join(missing)} not a parameter of every point "
                                f"(a point has {', '.join(have)})")
    if infer:
        other = [p for p in names if parameter_group(p) not in ("drag", "thrust")]
        if other:
            raise ValueError(f"--parameters: with --infer only drag and thrusts are reported, got {', '.join(other)}")
    return names


def trade(scenario, vary: str, out=None, optimize: bool = False, parameters=None, progress: bool = True,
          infer: bool = False, ensemble_size: int = 1000, seed: int = 0, method: str | None = None,
          model: str = "cw") -> dict:
    """Sweep ``vary`` (``"KEY=V1,V2,..."``) with the analytic model (and, with ``infer``,
    the full inference of seed 000 on brahe data at every point: the trends of seed 000
    Figs. 11-13); write ``trade.json``, ``trade.csv`` and ``trade.png`` into ``out``.

    Args:
        scenario: scenario or built-in name (with its TOML document, to vary).
        vary: ``"KEY=V1,V2,..."`` (see the module docstring for the keys).
        out: output folder, or ``None`` to write nothing.
        optimize: also optimise the schedule at every point (seed 001 Eq. 7).
        parameters: names reported and fitted (default: drag and the thrusts).
        infer: also run the full inference on brahe data at every point.
        ensemble_size, seed, method: of that inference (``method`` None: the scenario's
            :func:`inference.estimation.methods.default_method`).
        model: ``"cw"`` (the analytic model only) or ``"full"`` (also the full-dynamics
            model's sigma at the uniform schedule, ``sigma_full``).

    Returns:
        dict with the points (sigmas in the parameters' units, um/s^2 for accelerations)
        and the power law ``sigma = c x^k`` fitted per kind and parameter; ``timings_s``
        the wall time of each kind summed over the points.
    """
    from tqdm.auto import tqdm

    from oed.design.problem import design_problem

    t0 = time.perf_counter()
    if model not in DESIGN_MODELS:
        raise ValueError(f"model: expected one of {', '.join(DESIGN_MODELS)}, got {model!r}")
    if infer:
        if not (isinstance(ensemble_size, (int, np.integer)) and ensemble_size >= 2):
            raise ValueError(f"ensemble_size: expected an integer >= 2, got {plain(ensemble_size)}")
    sc = load_scenario(scenario)
    if infer:
        from inference.estimation.methods import resolve_method

        method = resolve_method(sc, method)
    key, values = parse_vary(vary)
    scenarios = [vary_scenario(sc, key, v) for v in values]  # every point validated before any solve
    names = _reported_parameters(scenarios, parameters, infer)
    points, timings, kernel, kernels = [], {"sigma_uniform": 0.0}, None, None
    if model == "full" or infer:  # each point's own kernel (kernel = "auto": calibrated on its orbit and arc)
        from inference.workflows.auto_kernel import resolve_kernel

        resolved = [resolve_kernel(s, progress=progress) for s in scenarios]
        scenarios, kernels = [s for s, _ in resolved], [r for _, r in resolved]
    shared = None
    if model == "full" and key in SHARED_MODEL_KEYS and len({r.get("hash") for r in kernels}) == 1:
        from inference.information.design import full_model

        t1 = time.perf_counter()  # one model of the longest arc serves every point
        shared = full_model(scenarios[int(np.argmax(values))] if key == "maneuver.duration_h" else scenarios[0])
        timings["sigma_full"] = time.perf_counter() - t1
    for v, s in tqdm(list(zip(values, scenarios)), desc=f"trade {key}", disable=not progress):
        t1 = time.perf_counter()
        pr = design_problem(s)
        row = {"value": v, "sigma_uniform": pr.sigma(pr.tau_nominal_s), "measurements": pr.m}
        timings["sigma_uniform"] += time.perf_counter() - t1
        if model == "full":
            from inference.information.design import full_model

            t1 = time.perf_counter()
            fm = shared if shared is not None else full_model(s)
            fm.sigma_m = s.measurements.sigma_m
            man = s.maneuver
            sig = fm.sigma(s.uniform_times_s(), man.segments_s, man.thrust_angles_deg)
            row["sigma_full"] = {p: x for p, x in sig.items() if p in names}
            timings["sigma_full"] = timings.get("sigma_full", 0.0) + time.perf_counter() - t1
            kernel = fm.kernel
        if optimize:
            from oed.design.local import optimize_design

            res = optimize_design(pr)
            row["sigma_optimized"] = pr.sigma(res.tau_s, res.segments_s)
            row["solver_status"] = res.status
            row["gap"] = res.gap
        if infer:
            t1 = time.perf_counter()
            row["sigma_inferred"] = _inferred_sigma(s, ensemble_size, seed, method)
            timings["sigma_inferred"] = timings.get("sigma_inferred", 0.0) + time.perf_counter() - t1
        points.append(row)
    fits = {}
    for kind in _KINDS:
        if kind not in points[0]:
            continue
        fits[kind] = {}
        for p in names:
            if all(p in r[kind] for r in points) and all(r["value"] > 0 for r in points):
                fits[kind][p] = fit_power_law([r["value"] for r in points], [r[kind][p] for r in points])
    result = {"scenario": sc.name, "key": key, "values": values, "model": model, "points": points, "power_law": fits,
              "inference_method": method if infer else None, "timings_s": timings, "wall_time_s": time.perf_counter() - t0}
    if kernel is not None:
        result["kernel"] = kernel
    if kernels is not None:
        result["kernels"] = kernels
    if out is not None:
        d = output_dir(out)
        write_json(d / "trade.json", result)
        cols = [(kind, p) for kind in fits for p in names]
        write_csv(d / "trade.csv", [key] + [f"{kind}_{p}" for kind, p in cols],
                  ([r["value"]] + [r[kind][p] for kind, p in cols] for r in points))
        _plot(d / "trade.png", result, names)
    return result


def _plot(path: Path, result: dict, names) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    x = np.array(result["values"])
    for kind, style in zip(_KINDS, ("o-", "s--", "d-", "^-.")):
        if kind not in result["power_law"]:
            continue
        for i, p in enumerate(names):
            y = np.array([r[kind][p] for r in result["points"]])
            fit = result["power_law"][kind].get(p)
            label = f"{p} ({kind.split('_')[1]})"
            if fit:
                label += f": ~x^{fit['exponent']:.2f}"
                ax.plot(x, fit["coefficient"] * x ** fit["exponent"], ":", color=f"C{i}", lw=1)
            ax.plot(x, y, style, color=f"C{i}", ms=4, label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(result["key"])
    ax.set_ylabel("posterior sigma [um/s$^2$]")
    ax.set_title(f"{result['scenario']}: posterior sigma vs {result['key']}", fontsize=10)
    ax.legend(fontsize=7)
    save_figure(fig, path)
