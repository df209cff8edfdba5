"""The iterative ensemble smoother (``--method ies``) against the single ensemble update,
ES-MDA and the linearised fit on the hidden brahe arc: every parameter's mean and sigma,
their ratio to the linearised fit's, and the wall time.

The hidden arc: seed 000's orbit and spacecraft, 12 h with one 6 h firing at 17.3 um/s^2
(not at the prior's centre), 10-min fixes (73), the defaults of a new scenario (the empirical
modelling-error covariance of the orbit, the NRLMSISE-00 density trend), and brahe's full truth
(JGM-3 70x70, NRLMSISE-00, SRP with eclipses, Sun and Moon).

    python studies/iterative_ensemble.py [--members 1000 2500] [--methods ensemble es-mda ies linearized]
                                         [--out studies/out/iterative_ensemble.json]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import tomllib

from inference.estimation.methods import estimate
from inference.estimation.settings import EstimationSettings
from inference.truth.simulate import simulate_truth
from inference.workflows.auto_kernel import resolve_kernel
from oed.results import write_json
from oed.scenario import builtin_toml, scenario_from_dict

HIDDEN_THRUST_UM_S2 = 17.3


def hidden_arc_scenario(duration_h: float = 12.0, seed: int = 1):
    """seed000-example cut to ``duration_h`` with one firing over its first half at
    :data:`HIDDEN_THRUST_UM_S2`, with a new scenario's defaults (no ``kernel`` or
    ``drag_density`` key: the empirical covariance, the NRLMSISE-00 trend), truth seed ``seed``."""
    doc = tomllib.loads(builtin_toml("seed000-example"))
    doc["name"] = f"hidden-{duration_h:g}h"
    doc["maneuver"].update(duration_h=duration_h, segments_h=[[0.0, duration_h / 2]],
                           true_acceleration_um_s2=[HIDDEN_THRUST_UM_S2])
    for key in ("kernel", "drag_density"):
        doc["inference"].pop(key, None)
    doc.setdefault("truth", {})["seed"] = seed
    return scenario_from_dict(doc)


def hidden_arc(duration_h: float = 12.0, seed: int = 1, progress: bool = False):
    """``(scenario with its kernel resolved, brahe truth)`` of :func:`hidden_arc_scenario`."""
    sc, _ = resolve_kernel(hidden_arc_scenario(duration_h, seed), progress=progress)
    return sc, simulate_truth(sc)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, nargs="+", default=[1000, 2500])
    ap.add_argument("--methods", nargs="+", default=["ensemble", "es-mda", "ies", "linearized"])
    ap.add_argument("--seed", type=int, default=None, help="ensemble seed (default the scenario's)")
    ap.add_argument("--out", default="studies/out/iterative_ensemble.json")
    args = ap.parse_args(argv)
    sc, truth = hidden_arc(progress=True)
    print(f"{sc.name}: {truth.times_s.size} fixes, true thrust {HIDDEN_THRUST_UM_S2} um/s^2, true average drag "
          f"{truth.mean_along_track_drag_um_s2:.4f} um/s^2", flush=True)
    warm = EstimationSettings(ensemble_size=64, progress=False, residuals=False, force=True)
    rows, ref = [], None
    for method in args.methods:
        ensemble = method != "linearized"
        for n in (args.members if ensemble else [None]):
            estimate(sc, truth.measurements(), method, warm)  # builds / loads the model
            settings = EstimationSettings(ensemble_size=n, seed=args.seed, progress=False)
            t0 = time.perf_counter()
            post = estimate(sc, truth.measurements(), method, settings)
            wall = time.perf_counter() - t0
            row = {"method": method, "members": n, "wall_s": wall, "load_1min": os.getloadavg()[0],
                   "parameters": list(post.parameters), "mean": [float(x) for x in post.summary.mean],
                   "sigma": [float(x) for x in post.summary.sigma], "verdict": post.verdict.get("status")
                   if isinstance(post.verdict, dict) else str(post.verdict),
                   "history": post.history, "converged": post.extra.get("converged")}
            rows.append(row)
            if method == "linearized":
                ref = row
            print(f"{method:10s} {str(n or '-'):>5s}  {wall:6.1f} s  load {row['load_1min']:.2f}  " + "  ".join(
                f"{p} {m:.4f}+/-{s:.4f}" for p, m, s in zip(row["parameters"], row["mean"], row["sigma"])
                if p in ("drag", "a1")), flush=True)
    if ref is not None:
        print("\nratio to the linearised fit: sigma / sigma_lin, (mean - mean_lin) / sigma_lin")
        for row in rows:
            row["sigma_ratio"] = [s / r for s, r in zip(row["sigma"], ref["sigma"])]
            row["mean_offset_sigma"] = [(m - r) / s for m, r, s in zip(row["mean"], ref["mean"], ref["sigma"])]
            print(f"{row['method']:10s} {str(row['members'] or '-'):>5s}  sigma " + " ".join(
                f"{x:.3f}" for x in row["sigma_ratio"]) + "   mean " + " ".join(
                f"{x:+.2f}" for x in row["mean_offset_sigma"]))
    write_json(args.out, {"scenario": sc.name, "fixes": int(truth.times_s.size), "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
