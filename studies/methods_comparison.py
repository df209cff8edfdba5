"""Ensemble vs linearised vs batch least squares on the same brahe data (issue 6).

1. The seed 000 example: mean, sigma and wall time of the thrust and drag per method
   (:func:`inference.estimation.methods.estimate`, the same settings for every method).
2. A Monte Carlo batch (seed 000 Section 7.1 draws, the same samples and truth seeds for
   every method): the std of the normalised error (mean - true) / sigma per method.  A
   calibrated method has std ~1; the batch fit, which ignores the modelling error, comes out
   over-confident (std >> 1).

    python studies/methods_comparison.py [--samples 100] [--ensemble 2500] [--out studies/out/methods]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from inference.estimation.methods import estimate
from inference.estimation.settings import EstimationSettings
from inference.truth.simulate import simulate_truth
from inference.workflows.montecarlo import montecarlo
from oed.results import write_json
from oed.scenario import load_scenario

METHODS = ("ensemble", "linearized", "batch")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--ensemble", type=int, default=2500)
    ap.add_argument("--mc-ensemble", type=int, default=1000)
    ap.add_argument("--executor", default="local")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default="studies/out/methods")
    args = ap.parse_args(argv)
    sc = load_scenario("seed000-example")
    truth = simulate_truth(sc)
    example = {}
    print("seed000-example (true thrust 25, true average drag %.3f um/s^2)" % truth.mean_along_track_drag_um_s2)
    warm_up = EstimationSettings(ensemble_size=64, progress=False, residuals=False, force=True)  # compiles only
    settings = EstimationSettings(ensemble_size=args.ensemble, progress=False, residuals=False)
    for m in METHODS:
        estimate(sc, truth.measurements(), m, warm_up)
        t0 = time.perf_counter()
        post = estimate(sc, truth.measurements(), m, settings)
        wall = time.perf_counter() - t0
        example[m] = {"a1": post.estimate("a1"), "drag": post.estimate("drag"), "wall_time_s": wall}
        (a, sa), (d, sd) = example[m]["a1"], example[m]["drag"]
        print(f"  {m:10s} thrust {a:7.3f} +/- {sa:.3f}   drag {d:6.3f} +/- {sd:.3f}   {wall:6.2f} s")
    mc = {}
    for m in METHODS:
        res = montecarlo(sc, "fixed", samples=args.samples, out=Path(args.out) / f"mc_{m}",
                         ensemble_size=args.mc_ensemble, method=m, executor=args.executor, workers=args.workers)
        mc[m] = res["summary"]
        s = res["summary"]
        print(f"  Monte Carlo {m:10s} n = {s['count']}: normalised error mean {s['mean']:+.3f}, std {s['std']:.3f}, "
              f"coverage 1/2/3 sigma {s['coverage']['1sigma']:.2f}/{s['coverage']['2sigma']:.2f}/"
              f"{s['coverage']['3sigma']:.2f}")
    ratio = mc["batch"]["std"] / mc["ensemble"]["std"]
    print(f"batch over-confidence: its normalised-error std is {mc['batch']['std']:.1f} "
          f"({ratio:.1f}x the ensemble's); linearized/ensemble std ratio {mc['linearized']['std'] / mc['ensemble']['std']:.3f}")
    write_json(Path(args.out) / "methods.json", {"example": example, "montecarlo": mc})
    return 0


if __name__ == "__main__":
    sys.exit(main())
