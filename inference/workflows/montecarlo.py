"""``thrust-oed montecarlo``: calibration of the thrust error bar (seed 000, Section 7.1).

Each sample draws a maneuver length T ~ U(2, 16) h with the thruster on for the first half
and a thrust a_p ~ U(0, 40) um/s^2 (variant ``fixed``: the scenario's orbit), or also the
right ascension of the ascending node ~ U(0, 360) deg (variant ``raan``); brahe simulates
the measurements every ``measurements.interval_min`` (10 min in ``seed000-example``), the
inference estimates a_p, and the normalised error (mean - true) / sigma is recorded.  If
the error bar is calibrated the normalised errors are standard normal; seed 000 reports
mean 0.177 / std 0.630 (fixed orbit) and -0.115 / 0.722 (RAAN randomised).

A firing campaign (a scenario with ``[maneuver.campaign]`` or several segments) keeps its
firings, arc and true thrusts in every sample (the campaign re-expanded on the sample's orbit);
the RAAN (variant ``raan``) and the noise seed change, every firing's normalised error is
recorded and the summary pools them (``pooled_firings``).

With a designed schedule (``schedule``: a ``thrust-oed schedule`` result.json), every
sample keeps the scenario's duration and thrust magnitude and the schedule's measurement
times, segments and thrust angles (:func:`scheduled_raw`); only the RAAN (variant ``raan``)
and the noise seed change.  This calibrates the error bar of one designed experiment.

Samples run through :func:`inference.workflows.campaign.run_campaign`: in parallel on local
processes or a Dask cluster, each written to disk when it finishes, resumable.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np

from inference.workflows.campaign import check_executor, run_campaign
from inference.workflows.figures import pyplot, save_figure
from oed.results import output_dir, plain, write_csv, write_json
from oed.parameters import thrust_name
from oed.scenario import load_scenario, scenario_from_dict

__all__ = ["VARIANTS", "draw_samples", "scheduled_raw", "is_campaign", "shipped_error_series", "run_sample",
           "summarize_normalized_errors", "montecarlo"]

VARIANTS = ("fixed", "raan")
SEED000_MC = {"fixed": {"mean": 0.177, "std": 0.630}, "raan": {"mean": -0.115, "std": 0.722}}


def draw_samples(n: int, variant: str, seed: int = 0, duration_h=(2.0, 16.0), thrust_um_s2=(0.0, 40.0)) -> list[dict]:
    """The sample list: id, seed and the drawn maneuver of each sample."""
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {', '.join(VARIANTS)}, got {variant!r}")
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"samples: expected a positive integer, got {plain(n)}")
    for key, (lo, hi), low in (("duration_h", duration_h, 0.0), ("thrust_um_s2", thrust_um_s2, None)):
        if not (lo <= hi and (low is None or lo > low)):
            raise ValueError(f"{key}: expected a range low <= high" + (f" with low > {low:g}" if low is not None else "")
                             + f", got ({lo:g}, {hi:g})")
    out = []
    for i in range(n):  # one stream per sample: the first k of n draws are the k draws
        rng = np.random.default_rng([seed, VARIANTS.index(variant), i])
        T, a, raan = rng.uniform(*duration_h), rng.uniform(*thrust_um_s2), rng.uniform(0.0, 360.0)
        out.append({"id": i, "seed": int(seed * 100003 + i), "duration_h": float(T), "thrust_um_s2": float(a),
                    "raan_deg": float(raan) if variant == "raan" else None})
    return out


def scheduled_raw(scenario, schedule_result: dict) -> dict:
    """The scenario document with a ``thrust-oed schedule`` result's measurement times,
    segments and thrust pitch/yaw (deg) written in, checked against the scenario.

    Args:
        scenario: the scenario the schedule was designed for.
        schedule_result: the content of ``result.json`` (``measurement_times_s``,
            ``segments_h``, optional ``thrust_pitch_deg`` / ``thrust_yaw_deg``).

    Returns:
        A new raw scenario dict (``measurements.times_s`` replaces count/interval).

    Raises:
        ValueError: the schedule has another measurement count or period than the
            scenario, another number of segments or angles, or times outside ``[0, T]``.
    """
    from inference.workflows.verify import optimized_schedule

    tau, seg = optimized_schedule(scenario, schedule_result)
    m, T = scenario.measurement_count, scenario.maneuver.duration_s
    if tau.size != m:
        raise ValueError(f"schedule measurement_times_s: expected {m} times (the measurement count of scenario "
                         f"'{scenario.name}'), got {tau.size}")
    if "uniform_times_s" in schedule_result:  # the period the schedule was designed over
        u = np.asarray(schedule_result["uniform_times_s"], dtype=float)
        if u.size and abs(u[-1] - u[0] - T) > 1e-6 * T:
            raise ValueError(f"schedule uniform_times_s: designed over a period of {(u[-1] - u[0]) / 3600:g} h, "
                             f"scenario '{scenario.name}' lasts {T / 3600:g} h")
    d = copy.deepcopy(scenario.raw)
    for k in ("count", "interval_min"):
        d["measurements"].pop(k, None)
    d["measurements"]["times_s"] = [float(t) for t in tau]
    d["maneuver"]["segments_h"] = (seg / 3600.0).tolist()
    n = scenario.maneuver.n_segments
    for k in ("thrust_pitch_deg", "thrust_yaw_deg"):
        if k in schedule_result:
            a = np.asarray(schedule_result[k], dtype=float).reshape(-1)
            if a.size != n:
                raise ValueError(f"schedule {k}: expected {n} angle(s) (one per segment of scenario "
                                 f"'{scenario.name}'), got {a.size}")
            d["maneuver"][k] = a.tolist()
    scenario_from_dict(d, source=f"{scenario.name} with the schedule")  # validates spacing, segments, angles
    return d


def sample_scenario(raw: dict, sample: dict):
    d = copy.deepcopy(raw)
    if not sample.get("scheduled"):  # drawn maneuver; a designed schedule keeps the scenario's maneuver
        T = sample["duration_h"]
        d["maneuver"]["duration_h"] = T
        d["maneuver"]["segments_h"] = [[0.0, T / 2.0]]
        d["maneuver"]["true_acceleration_um_s2"] = [sample["thrust_um_s2"]]
    if sample.get("raan_deg") is not None:
        d["orbit"]["raan_deg"] = sample["raan_deg"]
    return scenario_from_dict(d, source=f"montecarlo sample {sample['id']}")


def _threads_per_worker() -> int:
    """Cores per worker (set by :func:`montecarlo` for its local workers), default 2."""
    import os

    return max(1, int(os.environ.get("THRUST_OED_WORKER_THREADS", "2")))


def is_campaign(scenario) -> bool:
    """A firing campaign (``[maneuver.campaign]`` or several segments): its samples keep the firings."""
    return scenario.maneuver.n_segments > 1 or "campaign" in (scenario.raw or {}).get("maneuver", {})


def shipped_error_series(scenario) -> dict:
    """What a worker needs of the scenario's calibration (``campaign.run_campaign``'s ``shared``):
    the bytes of its error-series file (``inference.error_series``; the workers of a cluster
    cannot read the calibrating machine's cache), or nothing without one."""
    path = scenario.inference.error_series
    return {"error_series_npz": Path(path).read_bytes()} if path else {}


def _local_error_series(data: bytes) -> str:
    """The shipped error series written once into this machine's kernel cache (by content)."""
    import hashlib
    import os

    from inference.workflows.auto_kernel import kernel_cache_dir

    d = kernel_cache_dir() / "shipped"
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"{hashlib.sha256(data).hexdigest()[:16]}.npz"
    if not path.is_file():
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
        tmp.write_bytes(data)
        tmp.replace(path)
    return str(path)


def run_sample(sample: dict) -> dict:
    """One Monte Carlo sample (module level so process pools and Dask can ship it); a
    ``truth_forces`` dict in the sample changes the truth (:class:`inference.truth.forces.ForceToggles`);
    an ``error_series_npz`` (:func:`shipped_error_series`) replaces the scenario's error-series path."""
    from inference.estimation.methods import infer
    from inference.truth.simulate import simulate_truth

    t0, c0 = time.perf_counter(), time.process_time()
    raw = sample["scenario_raw"]
    if sample.get("error_series_npz"):
        raw = {**raw, "inference": {**raw.get("inference", {}),
                                    "error_series": _local_error_series(sample["error_series_npz"])}}
    sc = sample_scenario(raw, sample)
    truth = simulate_truth(sc, seed=sample["seed"], include=sample.get("truth_forces"))
    post = infer(sc, truth.measurements(), ensemble_size=sample["ensemble_size"], seed=sample["seed"],
                 method=sample.get("method", "ensemble"), progress=False, residuals=False,
                 threads=_threads_per_worker(), force=sample.get("force", False))
    mean, sigma = post.estimate("a1")
    dmean, dsig = post.estimate("drag")
    true = sc.maneuver.true_acceleration_um_s2 if sample.get("scheduled") else (sample["thrust_um_s2"],)
    firings = [post.estimate(thrust_name(j)) for j in range(len(true))]
    return {
        "id": sample["id"], "seed": sample["seed"], "duration_h": sample["duration_h"],
        "raan_deg": sample.get("raan_deg"), "true_thrust_um_s2": float(true[0]),
        "thrust_mean_um_s2": mean, "thrust_sigma_um_s2": sigma,
        "normalized_error": (mean - true[0]) / sigma,
        "normalized_errors": [(m - a) / s for (m, s), a in zip(firings, true)],
        "drag_mean_um_s2": dmean, "drag_sigma_um_s2": dsig,
        "true_drag_um_s2": float(truth.mean_along_track_drag_um_s2),
        "measurements": int(truth.times_s.size), "verdict": post.verdict["level"],
        "verdict_direction": post.verdict.get("direction"), "wall_time_s": time.perf_counter() - t0,
        "cpu_time_s": time.process_time() - c0,
    }


def summarize_normalized_errors(z) -> dict:
    """Mean, std and 1/2/3-sigma coverage of normalised errors, and a KS test against N(0,1)."""
    z = np.asarray(z, dtype=float)
    z = z[np.isfinite(z)]
    if z.size == 0:
        return {"count": 0}
    cover = {f"{k}sigma": float(np.mean(np.abs(z) <= k)) for k in (1, 2, 3)}
    from scipy import stats  # ~1 s to import: not at import time (the CLI imports this module for every command)

    expected = {f"{k}sigma": float(2 * stats.norm.cdf(k) - 1) for k in (1, 2, 3)}
    ks = stats.kstest(z, "norm")
    out = {"count": int(z.size), "mean": float(z.mean()), "std": float(z.std(ddof=1)) if z.size > 1 else None,
           "coverage": cover, "coverage_expected": expected, "ks_statistic": float(ks.statistic),
           "ks_p_value": float(ks.pvalue),
           "mean_standard_error": float(z.std(ddof=1) / np.sqrt(z.size)) if z.size > 1 else None}
    if z.size > 1:  # 95 % intervals: mean +- 1.96 SE; std from (n-1) s^2 / sigma^2 ~ chi^2(n-1)
        from inference.estimation.enkf import chi2_interval

        lo, hi = chi2_interval(z.size - 1, 0.05)
        half = stats.norm.ppf(0.975) * out["mean_standard_error"]
        out["mean_interval_95"] = [out["mean"] - half, out["mean"] + half]
        out["std_interval_95"] = [out["std"] * np.sqrt((z.size - 1) / hi), out["std"] * np.sqrt((z.size - 1) / lo)]
    return out


def montecarlo(scenario="seed000-example", variant: str = "fixed", samples: int = 500, out="out/montecarlo",
               ensemble_size: int | None = None, seed: int = 0, executor: str = "local", workers: int | None = None,
               method: str | None = None, progress: bool = True, duration_h=(2.0, 16.0),
               schedule: dict | None = None, force: bool = False) -> dict:
    """Run (or resume) the study and write ``montecarlo.json``, ``samples.csv`` and
    ``normalized_errors.png``.

    Args:
        scenario: base scenario or built-in name (orbit, measurements, priors).
        variant: ``"fixed"`` (the scenario's orbit) or ``"raan"`` (RAAN drawn too).
        samples: number of samples (the first k of n draws are the k draws).
        out: output folder (re-use it to resume).
        ensemble_size: members per inference (default ``inference.ensemble_size``), >= 2.
        seed: seed of the draws.
        executor, workers: see :func:`inference.workflows.campaign.run_campaign`.
        method: inference method (``inference.estimation.methods.METHODS``; ``None``: the
            scenario's :func:`inference.estimation.methods.default_method`, the ensemble when
            ``ensemble_size`` is given, as in ``infer``).
        duration_h: range of the drawn maneuver length, h (ignored with ``schedule``).
        schedule: a ``thrust-oed schedule`` result (dict): keep the scenario's maneuver and
            the schedule's times, segments and angles in every sample (:func:`scheduled_raw`).
        force: run ensembles below their size floor
            (:func:`inference.estimation.settings.check_ensemble_size`, checked for the
            longest sample before any is simulated).

    Returns:
        dict with the normalised-error summary (:func:`summarize_normalized_errors`),
        seed 000's figures, the samples per verdict, failed samples and counts.
    """
    from inference.estimation.methods import ENSEMBLE_METHODS, resolve_method
    from inference.estimation.settings import check_ensemble_size

    if ensemble_size is not None and not (isinstance(ensemble_size, (int, np.integer)) and ensemble_size >= 2):
        raise ValueError(f"ensemble_size: expected an integer >= 2, got {plain(ensemble_size)}")
    if workers is not None and not (isinstance(workers, (int, np.integer)) and workers >= 1):
        raise ValueError(f"workers: expected a positive integer, got {plain(workers)}")
    check_executor(executor)
    sc = load_scenario(scenario)
    method = resolve_method(sc, method, ("ensemble_size",) if ensemble_size is not None else ())
    N = ensemble_size or sc.inference.ensemble_size
    base = draw_samples(samples, variant, seed, duration_h=duration_h)
    raw = sc.raw
    if schedule is not None:
        if sc.maneuver.true_acceleration_um_s2 is None:
            raise ValueError(f"scenario '{sc.name}': --schedule needs maneuver.true_acceleration_um_s2 (the thrust "
                             "every sample simulates)")
        raw = scheduled_raw(sc, schedule)
    if schedule is not None or is_campaign(sc):
        if sc.maneuver.true_acceleration_um_s2 is None:
            raise ValueError(f"scenario '{sc.name}': a Monte Carlo of its firings needs "
                             "maneuver.true_acceleration_um_s2 (the thrusts every sample simulates)")
        for s in base:  # the RAAN and the noise seed stay the draws of the variant
            s.update({"scheduled": True, "duration_h": sc.maneuver.duration_s / 3600.0,
                      "thrust_um_s2": float(sc.maneuver.true_acceleration_um_s2[0])})
    for s in base:
        s.update({"scenario_raw": raw, "ensemble_size": N, "method": method, **({"force": True} if force else {})})
    if method in ENSEMBLE_METHODS:  # the floor of the longest sample, before any is simulated
        m = max(sample_scenario(raw, s).measurement_count for s in base)
        check_ensemble_size(N, 3 * m, len(sc.model_parameters.estimated().names), force=force, option="--ensemble")
    d = output_dir(out)
    import os

    n_workers = workers or os.cpu_count() or 1
    previous = os.environ.get("THRUST_OED_WORKER_THREADS")
    if executor == "local":  # share the cores among the local workers (spawned workers inherit this)
        os.environ["THRUST_OED_WORKER_THREADS"] = str(max(1, (os.cpu_count() or 1) // n_workers))
    try:
        res = run_campaign(run_sample, base, d / "campaign", executor=executor, workers=workers,
                           progress=progress, desc=f"montecarlo {variant}", shared=shipped_error_series(sc))
    finally:
        if previous is None:
            os.environ.pop("THRUST_OED_WORKER_THREADS", None)
        else:
            os.environ["THRUST_OED_WORKER_THREADS"] = previous
    rows = list(res.results.values())
    pooled = schedule is None and is_campaign(sc)
    z_all = ([z for r in rows for z in r.get("normalized_errors", [r["normalized_error"]])] if pooled
             else [r["normalized_error"] for r in rows])
    summary = summarize_normalized_errors(z_all)
    verdicts = {}
    for r in rows:  # samples of an older campaign folder have no verdict
        verdicts[r.get("verdict", "unrecorded")] = verdicts.get(r.get("verdict", "unrecorded"), 0) + 1
    result = {"scenario": sc.name, "variant": variant, "schedule": None if schedule is None else {
                  "model": schedule.get("model"), "measurements": len(schedule["measurement_times_s"]),
                  "segments_h": schedule["segments_h"]},
              "samples_requested": samples, "ensemble_size": N,
              "pooled_firings": sc.maneuver.n_segments if pooled else None,
              "method": method, "summary": summary, "verdicts": verdicts, "seed000": SEED000_MC[variant],
              "thrust_sigma_median_um_s2": float(np.median([r["thrust_sigma_um_s2"] for r in rows])) if rows else None,
              "failed": {k: v.get("seed") for k, v in res.failed.items()},
              "failure_reasons": {k: v["error"].strip().splitlines()[-1] for k, v in res.failed.items()},
              "computed_now": len(res.computed), "reused": len(res.reused), "wall_time_s": res.wall_time_s}
    write_json(d / "montecarlo.json", result)
    if rows:
        keys = list(rows[0])
        cell = lambda v: " ".join(f"{x:.6g}" for x in v) if isinstance(v, list) else v  # noqa: E731
        write_csv(d / "samples.csv", keys, ([cell(r.get(k)) for k in keys] for r in rows))
        _plot(d / "normalized_errors.png", z_all, summary, variant)
    return result


def _plot(path: Path, z, summary, variant):
    plt = pyplot()
    z = np.asarray(z)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(z, bins=max(10, int(np.sqrt(z.size))), density=True, alpha=0.6, label="normalised error")
    x = np.linspace(-4, 4, 400)
    from scipy import stats

    ax.plot(x, stats.norm.pdf(x), "-.", color="k", label="standard normal")
    ref = SEED000_MC[variant]
    ax.set_title(f"{variant}: mean {summary['mean']:.3f}, std {summary.get('std') or float('nan'):.3f} "
                 f"(seed 000: {ref['mean']}, {ref['std']}), n = {summary['count']}", fontsize=9)
    ax.set_xlabel("normalised thrust error (mean - true) / sigma [-]")
    ax.set_ylabel("probability density [-]")
    ax.legend(fontsize=8)
    save_figure(fig, path)
