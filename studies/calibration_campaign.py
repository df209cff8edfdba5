"""Calibration campaign (issue 14): does the thrust error bar hold on orbits across the box,
each with the kernel calibrated for its own orbit?

Orbit design points fill the box altitude 300-600 km x inclination 0-98 deg x solar activity
F10.7 70-250 sfu (the truth's space weather, F10.7a = F10.7; Kp 3) with a Latin hypercube
(``scipy.stats.qmc.LatinHypercube``, centred-discrepancy optimised): every third of every
factor holds a third of the points.  Each point's orbit replaces the base scenario's
(default ``seed000-example``: 16 h, thrust 0-8 h at 25 um/s^2, fixes every 10 min, sigma
3.33 m) as a circular orbit at the base's epoch and RAAN, with ``[inference] kernel`` set by
``--kernel`` (default ``"empirical"``, the default of new scenarios: the covariance of the
orbit's own calibration arcs; ``"auto"``: the fitted kernel); it is calibrated once
(:func:`inference.workflows.auto_kernel.kernel_task`) and used by all the orbit's samples.  Each sample draws the RAAN
uniformly in [0, 360) deg and the noise seed, simulates the brahe truth and infers the thrust
with the linearised method (:func:`inference.workflows.montecarlo.run_sample`); the normalised
error z = (a_hat - a_true) / sigma is standard normal if the error bar is calibrated.  The
ensemble (``--ensemble`` members) reruns the first draw of every ``ensemble_every``-th
orbit on the same truth.  A storm set reruns draws of every ``storm_every``-th orbit with a
geomagnetic storm in the truth (Kp 7 for 6 h at a random time inside the arc,
:mod:`inference.truth.storm`) and the orbit's quiet kernel.

Both stages run through :func:`inference.workflows.campaign.run_campaign` (local processes,
``--executor dask`` or ``dask=ADDRESS``; progress bars; resumable: finished kernels and
samples are kept in ``OUT/kernels`` and ``OUT/samples``).  Reported per stratum (low / middle /
high third of each factor's range, the storm set apart): mean, std, 1/2/3-sigma coverage, KS
p against N(0, 1), with 95 % intervals from a bootstrap over orbits (the draws of one orbit
share its kernel and its truncation error, so they are not independent); the issue's targets
(|mean| <= 0.15, std in [0.9, 1.1], coverage within 3 points of 68.3 / 95.4 / 99.7 %).
Writes ``calibration_campaign.json``, ``strata.csv``, ``samples.csv``,
``calibration_campaign.png`` and ``calibration_table.md``.

    python studies/calibration_campaign.py [--base seed000-example] [--orbits 64] [--draws 16]
        [--executor local] [--workers 2] [--out studies/out/calibration_campaign]
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats
from scipy.stats import qmc

from inference.workflows.auto_kernel import calibration_code_version, kernel_task
from inference.workflows.campaign import check_executor, run_campaign
from inference.workflows.figures import pyplot, save_figure
from inference.workflows.montecarlo import run_sample, summarize_normalized_errors
from oed.results import output_dir, write_csv, write_json
from oed.scenario import (
    GP_KEYS,
    document_with_kernel,
    load_scenario,
    scenario_from_dict,
)

BOX = {"altitude_km": (300.0, 600.0), "inclination_deg": (0.0, 98.0), "f107_sfu": (70.0, 250.0)}
"""The factors and their ranges."""
THIRDS = ("low", "middle", "high")
STORM_KP, STORM_H = 7.0, 6.0
TARGET = {"mean": 0.15, "std": (0.9, 1.1), "coverage_points": 0.03}
"""The issue's targets per stratum: |mean|, std range, coverage within 3 points of the normal's."""
BOOTSTRAP = 2000


def orbit_points(n: int, seed: int = 0) -> list[dict]:
    """``n`` space-filling points of :data:`BOX` (Latin hypercube), as ``{"id", factor: value}``."""
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"orbits: expected a positive integer, got {n!r}")
    opt = "random-cd" if n > 1 else None
    u = qmc.LatinHypercube(d=len(BOX), seed=seed, optimization=opt).random(n)
    lo, hi = np.array([b[0] for b in BOX.values()]), np.array([b[1] for b in BOX.values()])
    x = qmc.scale(u, lo, hi)
    return [{"id": f"o{i:03d}", **{k: float(v) for k, v in zip(BOX, row)}} for i, row in enumerate(x)]


def orbit_document(base, point: dict, drag_density: str | None = "nrlmsise", kernel: str = "empirical") -> dict:
    """The base scenario's document with the point's circular orbit (base epoch and RAAN,
    argument of latitude 0), the truth's F10.7 = F10.7a = the point's, ``kernel`` (``"auto"`` or
    ``"empirical"``) and ``drag_density`` (``None``: the base's)."""
    d = copy.deepcopy(base.raw)
    orbit = {"epoch": base.orbit.epoch.isoformat(), "altitude_km": point["altitude_km"],
             "inclination_deg": point["inclination_deg"], "raan_deg": base.orbit.raan_deg, "arg_latitude_deg": 0.0}
    d["orbit"] = orbit
    d["name"] = f"{base.name}-{point['id']}"
    d.setdefault("truth", {}).update({"f107": point["f107_sfu"], "f107a": point["f107_sfu"]})
    inf = {k: v for k, v in d.get("inference", {}).items() if k not in GP_KEYS}
    inf["kernel"] = kernel
    if drag_density is not None:
        inf["drag_density"] = drag_density
    d["inference"] = inf
    scenario_from_dict(d, source=d["name"])  # validated before any work
    return d


def draws(points: list[dict], n_draws: int, storm_every: int, storm_draws: int, ensemble_every: int,
          duration_h: float, storm_h: float, seed: int = 0) -> list[dict]:
    """The samples: ``n_draws`` RAAN draws per orbit (linearised), the ensemble rerun of the
    first draw of every ``ensemble_every``-th orbit (0: none) and ``storm_draws`` storm draws of every
    ``storm_every``-th orbit (0: none; the storm's start uniform in [0, T - storm_h] h)."""
    for name, v in (("draws", n_draws), ("storm_every", storm_every), ("storm_draws", storm_draws),
                    ("ensemble_every", ensemble_every)):
        if not (isinstance(v, int) and v >= 0):
            raise ValueError(f"{name}: expected an integer >= 0, got {v!r}")
    if storm_every and not 0 < storm_h <= duration_h:
        raise ValueError(f"storm_h: expected a storm of (0, {duration_h:g}] h inside the arc, got {storm_h:g}")
    out = []
    for i, p in enumerate(points):
        for kind, n in (("quiet", n_draws), ("storm", storm_draws if storm_every and i % storm_every == 0 else 0)):
            for j in range(n):
                rng = np.random.default_rng([seed, i, j, kind == "storm"])
                s = {"id": f"{p['id']}-{kind[0]}{j:02d}", "orbit": p["id"], "kind": kind,
                     "seed": int(rng.integers(2**31)), "raan_deg": float(rng.uniform(0.0, 360.0)), "method": "linearized"}
                if kind == "storm":
                    t0 = float(rng.uniform(0.0, duration_h - storm_h)) * 3600.0
                    s["truth_forces"] = {"storm_kp": STORM_KP, "storm_window_s": [t0, t0 + storm_h * 3600.0]}
                out.append(s)
                if kind == "quiet" and j == 0 and ensemble_every and i % ensemble_every == 0:
                    out.append({**s, "id": f"{s['id']}-ens", "kind": "ensemble", "method": "ensemble"})
    return out


def _ci(values) -> list:
    return [float(np.percentile(values, 2.5)), float(np.percentile(values, 97.5))]


def stratum_summary(rows: list[dict], seed: int = 0) -> dict:
    """:func:`summarize_normalized_errors` of the rows' ``z`` with 95 % intervals of the mean,
    std and coverage from a bootstrap over their orbits, and the targets met."""
    z = np.array([r["z"] for r in rows], dtype=float)
    out = summarize_normalized_errors(z)
    out["orbits"] = len({r["orbit"] for r in rows})
    if out["count"] < 2:
        return out
    by_orbit = {}
    for r in rows:
        by_orbit.setdefault(r["orbit"], []).append(r["z"])
    groups = [np.array(v) for v in by_orbit.values()]
    rng = np.random.default_rng(seed)
    boot = {"mean": [], "std": [], **{f"{k}sigma": [] for k in (1, 2, 3)}}
    for _ in range(BOOTSTRAP):
        zb = np.concatenate([groups[i] for i in rng.integers(len(groups), size=len(groups))])
        boot["mean"].append(zb.mean())
        boot["std"].append(zb.std(ddof=1) if zb.size > 1 else np.nan)
        for k in (1, 2, 3):
            boot[f"{k}sigma"].append(np.mean(np.abs(zb) <= k))
    out["bootstrap_95"] = {k: _ci(np.asarray(v)[np.isfinite(v)]) for k, v in boot.items()}
    cov, exp = out["coverage"], out["coverage_expected"]
    out["meets"] = {"mean": abs(out["mean"]) <= TARGET["mean"],
                    "std": TARGET["std"][0] <= out["std"] <= TARGET["std"][1],
                    "coverage": all(abs(cov[k] - exp[k]) <= TARGET["coverage_points"] for k in cov)}
    return out


def third_of(factor: str, value: float) -> str | None:
    """The third of ``BOX[factor]`` that ``value`` lies in (its top edge belongs to the high
    third; None: outside the box)."""
    edges = np.linspace(*BOX[factor], 4)
    if not edges[0] <= value <= edges[-1]:
        return None
    return THIRDS[min(int(np.searchsorted(edges, value, side="right")) - 1, 2)]


def strata(rows: list[dict], points: list[dict], storm_h: float = STORM_H) -> list[dict]:
    """Per factor and third of its range (quiet linearised samples), then all quiet samples,
    the storm set and the ensemble subset (with the linearised z of the same draws)."""
    where = {p["id"]: p for p in points}
    quiet = [r for r in rows if r["kind"] == "quiet"]
    out = []
    for f, (lo, hi) in BOX.items():
        edges = np.linspace(lo, hi, 4)
        for k, name in enumerate(THIRDS):
            sel = [r for r in quiet if third_of(f, where[r["orbit"]][f]) == name]
            out.append({"factor": f, "stratum": name, "range": [float(edges[k]), float(edges[k + 1])],
                        **stratum_summary(sel)})
    out.append({"factor": "all", "stratum": "quiet", **stratum_summary(quiet)})
    for kind in ("storm", "ensemble"):
        sel = [r for r in rows if r["kind"] == kind]
        if sel:
            row = {"factor": kind, "stratum": f"Kp {STORM_KP:g} for {storm_h:g} h" if kind == "storm" else "ensemble",
                   **stratum_summary(sel)}
            if kind == "ensemble":
                lin = {r["id"]: r["z"] for r in quiet}
                same = [lin[r["id"].removesuffix("-ens")] for r in sel if r["id"].removesuffix("-ens") in lin]
                row["linearized_same_draws"] = summarize_normalized_errors(same)
            out.append(row)
    return out


def run_calibration_campaign(base="seed000-example", out="studies/out/calibration_campaign", orbits: int = 64,
                             n_draws: int = 16, storm_every: int = 8, storm_draws: int = 8,
                             ensemble_every: int = 4, ensemble_size: int = 1000, storm_h: float = STORM_H,
                             seed: int = 0, executor: str = "local", workers: int | None = None,
                             progress: bool = True, drag_density: str | None = "nrlmsise",
                             calibration: dict | None = None, kernel: str = "empirical") -> dict:
    """Design, run (or resume) and summarise the campaign; writes the files listed above.

    Args:
        base: base scenario or TOML (its maneuver, measurements, priors, model settings and
            truth force model; the orbit, F10.7 and kernel are replaced).
        out: campaign folder (re-use it to resume).
        orbits, n_draws: orbit design points and RAAN draws per orbit.
        storm_every, storm_draws: storm draws on every ``storm_every``-th orbit (0: none).
        ensemble_every, ensemble_size: ensemble rerun of one draw per ``ensemble_every``-th orbit.
        storm_h: storm duration, h.
        seed: seed of the design and the draws.
        executor, workers: see :func:`inference.workflows.campaign.run_campaign`.
        drag_density: the model's ``inference.drag_density`` on every orbit (``None``: the base's).
        calibration: options of the auto calibration over its defaults (a trial, e.g.
            ``{"mean_bins": "model"}``; :func:`inference.workflows.auto_kernel.resolve_kernel`).
        kernel: every orbit's ``inference.kernel``, ``"auto"`` (the fitted kernel) or
            ``"empirical"`` (the calibration arcs' own covariance, :mod:`inference.noise.empirical`;
            its error series lie in the kernel cache of the machine that calibrated them).

    Returns:
        dict: design, strata (:func:`strata`), timings and the extrapolated 2-core wall time.
    """
    check_executor(executor)
    if kernel not in ("auto", "empirical"):
        raise ValueError(f"kernel: expected 'auto' or 'empirical', got {kernel!r}")
    sc = load_scenario(base)
    if sc.maneuver.true_acceleration_um_s2 is None or sc.maneuver.n_segments != 1:
        raise ValueError(f"base: expected one thrust segment with maneuver.true_acceleration_um_s2, "
                         f"got {sc.maneuver.n_segments} segment(s) in '{sc.name}'")
    d = output_dir(out)
    pts = orbit_points(orbits, seed)
    docs = {p["id"]: orbit_document(sc, p, drag_density, kernel) for p in pts}
    samples = draws(pts, n_draws, storm_every, storm_draws, ensemble_every, sc.maneuver.duration_h, storm_h, seed)
    t0 = time.perf_counter()
    code = calibration_code_version()
    previous = os.environ.get("THRUST_OED_WORKER_THREADS")
    if executor == "local":  # one core per local worker (spawned workers inherit this)
        os.environ["THRUST_OED_WORKER_THREADS"] = str(max(1, (os.cpu_count() or 1) // (workers or os.cpu_count() or 1)))
    try:
        kres = run_campaign(kernel_task, [{"id": p["id"], "scenario_raw": docs[p["id"]], "code": code,
                                           **({"calibration": calibration} if calibration else {})} for p in pts],
                            d / "kernels", executor=executor, workers=workers, progress=progress, desc="kernels")
        if kres.failed:
            raise RuntimeError(f"kernel calibration failed for {', '.join(kres.failed)} (see {d / 'kernels' / 'failed'})")
        kernels = kres.results
        thrust = float(sc.maneuver.true_acceleration_um_s2[0])
        tasks = [{**s, "scenario_raw": document_with_kernel(docs[s["orbit"]], kernels[s["orbit"]]["inference"]),
                  "scheduled": True, "duration_h": sc.maneuver.duration_h, "thrust_um_s2": thrust,
                  "ensemble_size": ensemble_size} for s in samples]
        sres = run_campaign(run_sample, tasks, d / "samples", executor=executor, workers=workers, progress=progress,
                            desc="samples")
    finally:
        if previous is None:
            os.environ.pop("THRUST_OED_WORKER_THREADS", None)
        else:
            os.environ["THRUST_OED_WORKER_THREADS"] = previous
    meta, where = {s["id"]: s for s in samples}, {p["id"]: p for p in pts}
    rows = [{**{k: meta[i][k] for k in ("orbit", "kind", "method")}, **r, "z": r["normalized_error"],
             **{f: where[meta[i]["orbit"]][f] for f in BOX}} for i, r in sres.results.items()]
    report = {"base": sc.name, "box": BOX, "drag_density": drag_density or sc.inference.drag_density, "kernel": kernel,
              "calibration": calibration or {},
              "design": {"orbits": orbits, "draws": n_draws, "storm_every": storm_every,
              "storm_draws": storm_draws, "storm_kp": STORM_KP, "storm_h": storm_h, "ensemble_every": ensemble_every,
              "ensemble_size": ensemble_size, "seed": seed, "samples": len(samples)},
              "kernel_code_version": code, "strata": strata(rows, pts, storm_h), "timing": timing(kernels, rows, samples, pts),
              "failed": {k: v.get("seed") for k, v in sres.failed.items()}, "wall_time_s": time.perf_counter() - t0,
              "computed_now": len(kres.computed) + len(sres.computed)}
    write_json(d / "calibration_campaign.json", report)
    write_csv(d / "strata.csv", ["factor", "stratum", "count", "orbits", "mean", "std", "cov1", "cov2", "cov3",
                                 "ks_p", "mean_lo", "mean_hi", "std_lo", "std_hi"], _strata_rows(report["strata"]))
    if rows:
        keys = ["id", "orbit", "kind", "method", *BOX, "raan_deg", "seed", "z", "thrust_mean_um_s2",
                "thrust_sigma_um_s2", "drag_mean_um_s2", "drag_sigma_um_s2", "true_drag_um_s2", "wall_time_s"]
        write_csv(d / "samples.csv", keys, ([r.get(k) for k in keys] for r in rows))
        plot(d / "calibration_campaign.png", report, rows)
    (d / "calibration_table.md").write_text(markdown_table(report))
    return report


def timing(kernels: dict, rows: list[dict], samples: list[dict], points: list[dict]) -> dict:
    """Mean wall and CPU time of a calibration and of a sample per method (s, measured; the
    wall time grows with the machine's load, the CPU time hardly), and the campaign's CPU time
    and its wall time on 2 dedicated cores (CPU / 2) extrapolated to its sample list."""
    computed = [k for k in kernels.values() if not k["cached"]]  # a cached kernel cost only its reading
    out = {"calibration_wall_s": float(np.mean([k["calibration_s"] for k in kernels.values()])),
           "calibration_cpu_s": float(np.mean([k["cpu_time_s"] for k in computed])) if computed else None,
           "orbits": len(points)}
    core = (out["calibration_cpu_s"] or out["calibration_wall_s"]) * len(points)
    for m in ("linearized", "ensemble"):
        sel = [r for r in rows if r["method"] == m]
        n = sum(s["method"] == m for s in samples)
        wall = float(np.mean([r["wall_time_s"] for r in sel])) if sel else None
        cpu = float(np.mean([r["cpu_time_s"] for r in sel])) if sel else None
        out[m] = {"samples": n, "wall_s": wall, "cpu_s": cpu}
        core += (cpu or 0.0) * n
    out.update(cpu_s=core, wall_2_cores_s=core / 2.0)
    return out


def _strata_rows(rows):
    for r in rows:
        b = r.get("bootstrap_95", {})
        cov = r.get("coverage", {})
        yield [r["factor"], r["stratum"], r["count"], r.get("orbits"), r.get("mean"), r.get("std"),
               cov.get("1sigma"), cov.get("2sigma"), cov.get("3sigma"), r.get("ks_p_value"),
               *b.get("mean", [None, None]), *b.get("std", [None, None])]


def markdown_table(report: dict) -> str:
    """The strata as a markdown table (95 % intervals: bootstrap over orbits)."""
    lines = ["| factor | stratum | samples (orbits) | mean [95 %] | std [95 %] | coverage 1/2/3 sigma | KS p | targets |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in report["strata"]:
        rng = " ({:.4g}-{:.4g})".format(*r["range"]) if "range" in r else ""
        if not r["count"]:
            lines.append(f"| {r['factor']} | {r['stratum']}{rng} | 0 | | | | | |")
            continue
        b = r.get("bootstrap_95", {})
        mean = f"{r['mean']:+.3f}" + (" [{:+.2f}, {:+.2f}]".format(*b["mean"]) if b else "")
        std = f"{r['std']:.3f}" + (" [{:.2f}, {:.2f}]".format(*b["std"]) if b else "") if r.get("std") else ""
        cov = r["coverage"]
        met = r.get("meets")
        verdict = ("all" if all(met.values()) else "misses " + ", ".join(k for k, v in met.items() if not v)) if met else ""
        lines.append(f"| {r['factor']} | {r['stratum']}{rng} | {r['count']} ({r['orbits']}) | {mean} | {std} "
                     f"| {cov['1sigma']:.3f} / {cov['2sigma']:.3f} / {cov['3sigma']:.3f} | {r['ks_p_value']:.3g} | {verdict} |")
    t = report["timing"]
    cpu = (lambda v: "n/a" if v is None else f"{v:.1f} s")
    lines.append("")
    lines.append(f"Targets: |mean| <= {TARGET['mean']}, std in [{TARGET['std'][0]}, {TARGET['std'][1]}], coverage within "
                 f"{100 * TARGET['coverage_points']:g} points of 68.3 / 95.4 / 99.7 %. {report['design']['samples']} samples "
                 f"on {t['orbits']} orbits; CPU time of a calibration {cpu(t['calibration_cpu_s'])}, of a linearised "
                 f"sample {cpu(t['linearized']['cpu_s'])}, of an ensemble sample {cpu(t['ensemble']['cpu_s'])}; on 2 "
                 f"dedicated cores {t['wall_2_cores_s'] / 60:.1f} min.")
    return "\n".join(lines) + "\n"


def plot(path: Path, report: dict, rows: list[dict]) -> None:
    """Mean and std of z per stratum with their bootstrap intervals (one panel per factor)
    and the histogram of all quiet and storm z against N(0, 1)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(BOX) + 1, figsize=(4.0 * (len(BOX) + 1), 3.6))
    for ax, f in zip(axes, BOX):
        st = [r for r in report["strata"] if r["factor"] == f and r["count"] > 1]
        x = np.arange(len(st))
        for key, off, c in (("mean", -0.1, "C0"), ("std", 0.1, "C1")):
            y = np.array([r[key] for r in st])
            lo = np.array([r["bootstrap_95"][key][0] for r in st])
            hi = np.array([r["bootstrap_95"][key][1] for r in st])
            ax.errorbar(x + off, y, yerr=[y - lo, hi - y], fmt="o", color=c, capsize=3, label=key)
        ax.axhspan(-TARGET["mean"], TARGET["mean"], color="C0", alpha=0.12)
        ax.axhspan(*TARGET["std"], color="C1", alpha=0.12)
        ax.set_xticks(x, ["{}\n{:.4g}-{:.4g}".format(r["stratum"], *r["range"]) for r in st], fontsize=7)
        ax.set_title(f, fontsize=9)
        ax.legend(fontsize=7)
    ax = axes[-1]
    grid = np.linspace(-4, 4, 400)
    for kind, c in (("quiet", "C0"), ("storm", "C3")):
        z = np.array([r["z"] for r in rows if r["kind"] == kind])
        if z.size:
            ax.hist(z, bins=max(8, int(np.sqrt(z.size))), density=True, alpha=0.5, color=c, label=f"{kind} (n = {z.size})")
    ax.plot(grid, stats.norm.pdf(grid), "k-.", label="N(0, 1)")
    ax.set_xlabel("z = (a_hat - a_true) / sigma")
    ax.legend(fontsize=7)
    fig.suptitle(f"{report['base']}: normalised thrust error per stratum (95 % bootstrap over orbits)", fontsize=10)
    save_figure(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="seed000-example", help="base scenario (built-in or TOML)")
    ap.add_argument("--orbits", type=int, default=64)
    ap.add_argument("--draws", type=int, default=16, help="RAAN draws per orbit")
    ap.add_argument("--storm-every", type=int, default=8)
    ap.add_argument("--storm-draws", type=int, default=8)
    ap.add_argument("--storm-h", type=float, default=STORM_H, help="storm duration, h")
    ap.add_argument("--ensemble-every", type=int, default=4)
    ap.add_argument("--ensemble", type=int, default=1000, help="ensemble members")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--executor", default="local")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--drag-density", default="nrlmsise", choices=("constant", "exponential", "nrlmsise", "base"),
                    help="the model's inference.drag_density on every orbit ('base': the base scenario's; "
                         "default nrlmsise)")
    ap.add_argument("--mean-bins", default="skip", choices=("skip", "model"),
                    help="the auto calibration's along-track lowest bins (calibrate --mean-bins; default skip, "
                         "the default of kernel = 'auto')")
    ap.add_argument("--kernel", default="empirical", choices=("auto", "empirical"),
                    help="every orbit's inference.kernel: the calibration arcs' own covariance (empirical, the "
                         "default of new scenarios) or the fitted kernel (auto)")
    ap.add_argument("--out", default="studies/out/calibration_campaign")
    args = ap.parse_args(argv)
    rep = run_calibration_campaign(args.base, args.out, orbits=args.orbits, n_draws=args.draws,
                                   storm_every=args.storm_every, storm_draws=args.storm_draws,
                                   ensemble_every=args.ensemble_every, ensemble_size=args.ensemble,
                                   storm_h=args.storm_h, seed=args.seed, executor=args.executor,
                                   workers=args.workers,
                                   drag_density=None if args.drag_density == "base" else args.drag_density,
                                   calibration=None if args.mean_bins == "skip" else {"mean_bins": args.mean_bins},
                                   kernel=args.kernel)
    print(markdown_table(rep))
    if rep["failed"]:
        print(f"failed samples (id: seed): {rep['failed']}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
