"""``thrust-oed montecarlo``: calibration of the thrust error bar (seed 000, Section 7.1).

Each sample draws a maneuver length T ~ U(2, 16) h with the thruster on for the first half
and a thrust a_p ~ U(0, 40) um/s^2 (variant ``fixed``: the scenario's orbit), or also the
right ascension of the ascending node ~ U(0, 360) deg (variant ``raan``); brahe simulates
the measurements every ``measurements.interval_min`` (10 min in ``seed000-example``), the
inference estimates a_p, and the normalised error (mean - true) / sigma is recorded.  If
the error bar is calibrated the normalised errors are standard normal; seed 000 reports
mean 0.177 / std 0.630 (fixed orbit) and -0.115 / 0.722 (RAAN randomised).

Samples run through :func:`inference.workflows.campaign.run_campaign`: in parallel on local
processes or a Dask cluster, each written to disk when it finishes, resumable.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np
from scipy import stats

from inference.workflows.campaign import parse_executor, run_campaign
from inference.workflows.figures import pyplot, save_figure
from oed.results import output_dir, write_csv, write_json
from oed.scenario import load_scenario, scenario_from_dict

__all__ = ["VARIANTS", "draw_samples", "run_sample", "summarize_normalized_errors", "montecarlo"]

VARIANTS = ("fixed", "raan")
SEED000_MC = {"fixed": {"mean": 0.177, "std": 0.630}, "raan": {"mean": -0.115, "std": 0.722}}


def draw_samples(n: int, variant: str, seed: int = 0, duration_h=(2.0, 16.0), thrust_um_s2=(0.0, 40.0)) -> list[dict]:
    """The sample list: id, seed and the drawn maneuver of each sample."""
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {', '.join(VARIANTS)}, got {variant!r}")
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"samples: expected a positive integer, got {n!r}")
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


def sample_scenario(raw: dict, sample: dict):
    d = copy.deepcopy(raw)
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


def run_sample(sample: dict) -> dict:
    """One Monte Carlo sample (module level so process pools and Dask can ship it)."""
    from inference.estimation.methods import infer
    from inference.truth.simulate import simulate_truth

    t0 = time.perf_counter()
    sc = sample_scenario(sample["scenario_raw"], sample)
    truth = simulate_truth(sc, seed=sample["seed"])
    post = infer(sc, truth.measurements(), ensemble_size=sample["ensemble_size"], seed=sample["seed"],
                 method=sample.get("method", "ensemble"), progress=False, residuals=False,
                 threads=_threads_per_worker())
    mean, sigma = post.estimate("a1")
    dmean, dsig = post.estimate("drag")
    return {
        "id": sample["id"], "seed": sample["seed"], "duration_h": sample["duration_h"],
        "raan_deg": sample.get("raan_deg"), "true_thrust_um_s2": sample["thrust_um_s2"],
        "thrust_mean_um_s2": mean, "thrust_sigma_um_s2": sigma,
        "normalized_error": (mean - sample["thrust_um_s2"]) / sigma,
        "drag_mean_um_s2": dmean, "drag_sigma_um_s2": dsig,
        "true_drag_um_s2": float(truth.mean_along_track_drag_um_s2),
        "measurements": int(truth.times_s.size), "wall_time_s": time.perf_counter() - t0,
    }


def summarize_normalized_errors(z) -> dict:
    """Mean, std and 1/2/3-sigma coverage of normalised errors, and a KS test against N(0,1)."""
    z = np.asarray(z, dtype=float)
    z = z[np.isfinite(z)]
    if z.size == 0:
        return {"count": 0}
    cover = {f"{k}sigma": float(np.mean(np.abs(z) <= k)) for k in (1, 2, 3)}
    expected = {f"{k}sigma": float(2 * stats.norm.cdf(k) - 1) for k in (1, 2, 3)}
    ks = stats.kstest(z, "norm")
    return {"count": int(z.size), "mean": float(z.mean()), "std": float(z.std(ddof=1)) if z.size > 1 else None,
            "coverage": cover, "coverage_expected": expected, "ks_statistic": float(ks.statistic),
            "ks_p_value": float(ks.pvalue),
            "mean_standard_error": float(z.std(ddof=1) / np.sqrt(z.size)) if z.size > 1 else None}


def montecarlo(scenario="seed000-example", variant: str = "fixed", samples: int = 500, out="out/montecarlo",
               ensemble_size: int | None = None, seed: int = 0, executor: str = "local", workers: int | None = None,
               method: str = "ensemble", progress: bool = True, duration_h=(2.0, 16.0)) -> dict:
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
        method: inference method (``inference.estimation.ensemble.METHODS``).
        duration_h: range of the drawn maneuver length, h.

    Returns:
        dict with the normalised-error summary (:func:`summarize_normalized_errors`),
        seed 000's figures, failed samples and counts.
    """
    from inference.estimation.methods import METHODS

    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if ensemble_size is not None and not (isinstance(ensemble_size, (int, np.integer)) and ensemble_size >= 2):
        raise ValueError(f"ensemble_size: expected an integer >= 2, got {ensemble_size!r}")
    if workers is not None and not (isinstance(workers, (int, np.integer)) and workers >= 1):
        raise ValueError(f"workers: expected a positive integer, got {workers!r}")
    parse_executor(executor)
    sc = load_scenario(scenario)
    d = output_dir(out)
    N = ensemble_size or sc.inference.ensemble_size
    base = draw_samples(samples, variant, seed, duration_h=duration_h)
    for s in base:
        s.update({"scenario_raw": sc.raw, "ensemble_size": N, "method": method})
    import os

    n_workers = workers or os.cpu_count() or 1
    previous = os.environ.get("THRUST_OED_WORKER_THREADS")
    if executor == "local":  # share the cores among the local workers (spawned workers inherit this)
        os.environ["THRUST_OED_WORKER_THREADS"] = str(max(1, (os.cpu_count() or 1) // n_workers))
    try:
        res = run_campaign(run_sample, base, d / "campaign", executor=executor, workers=workers,
                           progress=progress, desc=f"montecarlo {variant}")
    finally:
        if previous is None:
            os.environ.pop("THRUST_OED_WORKER_THREADS", None)
        else:
            os.environ["THRUST_OED_WORKER_THREADS"] = previous
    rows = list(res.results.values())
    summary = summarize_normalized_errors([r["normalized_error"] for r in rows])
    result = {"scenario": sc.name, "variant": variant, "samples_requested": samples, "ensemble_size": N,
              "method": method, "summary": summary, "seed000": SEED000_MC[variant],
              "failed": {k: v.get("seed") for k, v in res.failed.items()},
              "computed_now": len(res.computed), "reused": len(res.reused), "wall_time_s": res.wall_time_s}
    write_json(d / "montecarlo.json", result)
    if rows:
        keys = list(rows[0])
        write_csv(d / "samples.csv", keys, ([r[k] for k in keys] for r in rows))
        _plot(d / "normalized_errors.png", [r["normalized_error"] for r in rows], summary, variant)
    return result


def _plot(path: Path, z, summary, variant):
    plt = pyplot()
    z = np.asarray(z)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(z, bins=max(10, int(np.sqrt(z.size))), density=True, alpha=0.6, label="normalised error")
    x = np.linspace(-4, 4, 400)
    ax.plot(x, stats.norm.pdf(x), "-.", color="k", label="standard normal")
    ref = SEED000_MC[variant]
    ax.set_title(f"{variant}: mean {summary['mean']:.3f}, std {summary.get('std') or float('nan'):.3f} "
                 f"(seed 000: {ref['mean']}, {ref['std']}), n = {summary['count']}", fontsize=9)
    ax.set_xlabel("(mean - true) / sigma of the thrust")
    ax.legend(fontsize=8)
    save_figure(fig, path)
