"""Replicate part of the calibration campaign with fresh draws (issue 14): is a stratum's
offset a property of its orbits or the noise of its draws?

The same orbit design points as ``studies/calibration_campaign.py`` (``--orbits``, ``--seed``),
optionally one stratum of them (``--stratum inclination_deg=middle``), each with its kernel
(reused from the campaign's ``OUT/kernels`` when its error series is still on this machine,
else calibrated again), and new RAAN and noise draws from ``--draw-seed``.  With
``--ensemble`` the first draw of every selected orbit of the campaign's own draws is rerun with
the ensemble instead (the campaign reran only every ``ensemble_every``-th orbit;
``--ensemble-method es-mda``: the iterated update).

Reported beside the campaign's linearised samples of the same orbits (the original; with
``--ensemble`` the same draws), the replication and the two pooled: mean, std and coverage with 95 % intervals from a bootstrap over orbits
(:func:`calibration_campaign.stratum_summary`), and the correlation between the original and
the replication of each orbit's mean z (an orbit property repeats; draw noise does not) and
mean square z (an orbit whose covariance is off repeats its width).  Writes
``replicate.json``, ``replicate.md`` and ``replicate.png`` to ``--out``.

    python studies/campaign_replicate.py --campaign studies/out/calibration_campaign
        --stratum inclination_deg=middle --draw-seed 1 [--draws 16] [--ensemble]
        [--out studies/out/campaign_replicate]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from calibration_campaign import BOX, THIRDS, draws, orbit_document, orbit_points, stratum_summary, third_of
from inference.workflows.auto_kernel import calibration_code_version, kernel_task
from inference.workflows.campaign import run_campaign
from inference.workflows.figures import pyplot, save_figure
from inference.workflows.montecarlo import run_sample
from oed.results import output_dir, write_json
from oed.scenario import document_with_kernel, load_scenario


def select(points: list[dict], stratum: str | None) -> list[dict]:
    """The design points of ``stratum`` (``"factor=low|middle|high"``; None: all)."""
    if stratum is None:
        return list(points)
    factor, _, third = stratum.partition("=")
    if factor not in BOX or third not in THIRDS:
        raise ValueError(f"stratum: expected FACTOR=THIRD with FACTOR one of {', '.join(BOX)} and THIRD one of "
                         f"{', '.join(THIRDS)}, got {stratum!r}")
    return [p for p in points if third_of(factor, p[factor]) == third]


def reuse_kernels(campaign: Path | None, out: Path, ids: list[str]) -> int:
    """Copy the campaign's finished kernels of ``ids`` whose error series still exist into
    ``out/samples`` (so :func:`run_campaign` resumes them); returns how many."""
    if campaign is None:
        return 0
    n = 0
    (out / "samples").mkdir(parents=True, exist_ok=True)
    for i in ids:
        f = campaign / "kernels" / "samples" / f"{i}.json"
        if not f.exists() or (out / "samples" / f.name).exists():
            continue
        series = json.loads(f.read_text()).get("inference", {}).get("error_series")
        if series and Path(series).exists():
            (out / "samples" / f.name).write_text(f.read_text())
            n += 1
    return n


def original_rows(campaign: Path | None, ids: set, sample_ids: set | None = None) -> dict:
    """``orbit -> [z]`` of the campaign's quiet linearised samples (``samples.csv``) on the
    orbits ``ids`` (only the samples ``sample_ids`` when given)."""
    if campaign is None or not (campaign / "samples.csv").exists():
        return {}
    out = {}
    with open(campaign / "samples.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            if r["orbit"] in ids and r["kind"] == "quiet" and (sample_ids is None or r["id"] in sample_ids):
                out.setdefault(r["orbit"], []).append(float(r["z"]))
    return out


def compare(original: dict, replication: dict) -> dict:
    """Summaries of the original, the replication and both pooled, and the per-orbit
    correlations of mean z (Pearson) and mean square z (Spearman)."""
    def rows(d):
        return [{"orbit": o, "z": z} for o, zs in d.items() for z in zs]

    both = sorted(set(original) & set(replication))
    pooled = {o: original[o] + replication[o] for o in both}
    out = {"original": stratum_summary(rows(original)), "replication": stratum_summary(rows(replication)),
           "pooled": stratum_summary(rows(pooled)) if both else None, "orbits_in_both": len(both)}
    if len(both) >= 3:
        m0, m1 = (np.array([np.mean(d[o]) for o in both]) for d in (original, replication))
        s0, s1 = (np.array([np.mean(np.square(d[o])) for o in both]) for d in (original, replication))
        r, p = stats.pearsonr(m0, m1)
        rs, ps = stats.spearmanr(s0, s1)
        out["per_orbit"] = {"mean_z_pearson": float(r), "mean_z_p": float(p), "mean_square_z_spearman": float(rs),
                            "mean_square_z_p": float(ps), "orbits": both, "mean_z": [m0.tolist(), m1.tolist()],
                            "mean_square_z": [s0.tolist(), s1.tolist()]}
    return out


def by_stratum(new: dict, points: list[dict]) -> list[dict]:
    """The replication's summary per third of every factor (orbits ``new``: ``orbit -> [z]``)."""
    out = []
    for f in BOX:
        for t in THIRDS:
            ids = {p["id"] for p in select(points, f"{f}={t}")}
            rows = [{"orbit": o, "z": z} for o, zs in new.items() if o in ids for z in zs]
            if len(rows) >= 2:
                out.append({"factor": f, "stratum": t, **stratum_summary(rows)})
    return out


def markdown(rep: dict) -> str:
    L = ["| set | samples (orbits) | mean [95 %] | std [95 %] | coverage 1/2/3 sigma [1-sigma 95 %] | KS p |",
         "| --- | --- | --- | --- | --- | --- |"]
    for name in ("original", "replication", "pooled"):
        s = rep["compare"].get(name)
        if not s or s.get("count", 0) < 2:
            continue
        b, c = s["bootstrap_95"], s["coverage"]
        L.append(f"| {name} | {s['count']} ({s['orbits']}) | {s['mean']:+.3f} [{b['mean'][0]:+.3f}, {b['mean'][1]:+.3f}] "
                 f"| {s['std']:.3f} [{b['std'][0]:.3f}, {b['std'][1]:.3f}] | {c['1sigma']:.3f} / {c['2sigma']:.3f} / "
                 f"{c['3sigma']:.3f} [{b['1sigma'][0]:.3f}, {b['1sigma'][1]:.3f}] | {s['ks_p_value']:.3g} |")
    if rep.get("strata"):
        L += ["", "| replication: factor | third | samples | mean [95 %] | std | coverage 1/2/3 sigma |",
              "| --- | --- | --- | --- | --- | --- |"]
        for r in rep["strata"]:
            b, c = r["bootstrap_95"]["mean"], r["coverage"]
            L.append(f"| {r['factor']} | {r['stratum']} | {r['count']} | {r['mean']:+.3f} [{b[0]:+.3f}, {b[1]:+.3f}] | "
                     f"{r['std']:.3f} | {c['1sigma']:.3f} / {c['2sigma']:.3f} / {c['3sigma']:.3f} |")
    po = rep["compare"].get("per_orbit")
    if po:
        L.append("")
        L.append(f"Per orbit, original against replication: mean z Pearson r = {po['mean_z_pearson']:+.3f} "
                 f"(p {po['mean_z_p']:.2g}); mean square z Spearman = {po['mean_square_z_spearman']:+.3f} "
                 f"(p {po['mean_square_z_p']:.2g}).")
    return "\n".join(L) + "\n"


def plot(path: Path, rep: dict) -> None:
    po = rep["compare"].get("per_orbit")
    if not po:
        return
    plt = pyplot()
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, label in ((axs[0], "mean_z", "mean z"), (axs[1], "mean_square_z", "mean square z")):
        a, b = po[key]
        ax.plot(a, b, "o")
        lim = [min(a + b), max(a + b)]
        ax.plot(lim, lim, "k:", lw=0.8)
        ax.set_xlabel(f"{label} of the orbit, campaign draws")
        ax.set_ylabel(f"{label}, fresh draws")
    axs[0].set_title(f"Pearson r = {po['mean_z_pearson']:+.2f}")
    axs[1].set_title(f"Spearman = {po['mean_square_z_spearman']:+.2f}")
    fig.tight_layout()
    save_figure(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", default=None, help="the campaign's output folder (its kernels and samples.csv)")
    ap.add_argument("--base", default="seed000-example")
    ap.add_argument("--orbits", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0, help="the campaign's design seed")
    ap.add_argument("--stratum", default=None, help="FACTOR=low|middle|high (default: every orbit)")
    ap.add_argument("--draws", type=int, default=16, help="fresh draws per orbit")
    ap.add_argument("--draw-seed", type=int, default=1, help="seed of the fresh draws (the campaign's: --seed)")
    ap.add_argument("--ensemble", action="store_true", help="rerun the campaign's first draw with the ensemble")
    ap.add_argument("--ensemble-size", type=int, default=1000)
    ap.add_argument("--ensemble-method", default="ensemble", choices=("ensemble", "es-mda"),
                    help="with --ensemble: the single update of seed 000 (default) or ES-MDA")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="studies/out/campaign_replicate")
    args = ap.parse_args(argv)
    if args.draw_seed == args.seed and not args.ensemble:
        ap.error("--draw-seed: expected a seed other than the campaign's --seed (the same draws again)")
    sc = load_scenario(args.base)
    every = orbit_points(args.orbits, args.seed)
    pts = select(every, args.stratum)
    chosen = {p["id"] for p in pts}
    d = output_dir(args.out)
    campaign = Path(args.campaign) if args.campaign else None
    docs = {p["id"]: orbit_document(sc, p) for p in pts}
    reused = reuse_kernels(campaign, d / "kernels", [p["id"] for p in pts])
    os.environ.setdefault("THRUST_OED_WORKER_THREADS", "1")
    code = calibration_code_version()
    kres = run_campaign(kernel_task, [{"id": p["id"], "scenario_raw": docs[p["id"]], "code": code} for p in pts],
                        d / "kernels", workers=args.workers, desc="kernels")
    if kres.failed:
        raise RuntimeError(f"kernel calibration failed for {', '.join(kres.failed)}")
    # drawn over every design point (a draw's seed follows its orbit's index), then selected
    if args.ensemble:
        samples = [{**s, "method": args.ensemble_method}
                   for s in draws(every, 1, 0, 0, 1, sc.maneuver.duration_h, 6.0, args.seed) if s["kind"] == "ensemble"]
    else:
        samples = draws(every, args.draws, 0, 0, 0, sc.maneuver.duration_h, 6.0, args.draw_seed)
    samples = [s for s in samples if s["orbit"] in chosen]
    tasks = [{**s, "scenario_raw": document_with_kernel(docs[s["orbit"]], kres.results[s["orbit"]]["inference"]),
              "scheduled": True, "duration_h": sc.maneuver.duration_h,
              "thrust_um_s2": float(sc.maneuver.true_acceleration_um_s2[0]), "ensemble_size": args.ensemble_size}
             for s in samples]
    sres = run_campaign(run_sample, tasks, d / "samples", workers=args.workers, desc="samples")
    new = {}
    for s in samples:
        if s["id"] in sres.results:
            new.setdefault(s["orbit"], []).append(float(sres.results[s["id"]]["normalized_error"]))
    same = {s["id"].removesuffix("-ens") for s in samples} if args.ensemble else None  # linearised, same draws
    rep = {"stratum": args.stratum, "draw_seed": None if args.ensemble else args.draw_seed,
           "ensemble": args.ensemble and args.ensemble_method,
           "kernels_reused": reused, "failed": sorted(sres.failed),
           "compare": compare(original_rows(campaign, chosen, same), new), "strata": by_stratum(new, pts)}
    write_json(d / "replicate.json", rep)
    (d / "replicate.md").write_text(markdown(rep))
    plot(d / "replicate.png", rep)
    print(markdown(rep), end="")
    return 1 if sres.failed else 0


if __name__ == "__main__":
    sys.exit(main())
