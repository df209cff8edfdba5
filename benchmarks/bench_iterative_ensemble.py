"""Iterative ensemble smoother benchmark: the wall time of ``--method ies`` against its peer,
seed 000's single ensemble Kalman update, on the same data in the same run (the seed 000
example: 2500 members, 16 h, degree 30, GP noise, the residuals and outlier screen included as
``infer`` runs them), with the thrust and drag of both.

    python benchmarks/bench_iterative_ensemble.py [--members 2500] [--repeats 1] [--smoke]
                                                  [--out benchmarks/out/iterative_ensemble.json]

``--smoke``: a 3 h arc of seed 000's orbit (19 fixes, one 1.5 h firing), the member floor, no
warm-up runs (the times include the model builds; seconds; ``tests/studies/test_benchmarks_smoke.py``).

Target (2-core machine): ies <= 3x the single update's wall time.  The machine's load average
is recorded with the figures: timings on a shared machine vary.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from bench_inference import example_setup  # the same example, truth and member floor

from inference.estimation.methods import estimate
from inference.estimation.settings import EstimationSettings
from oed.results import write_json

TARGET_RATIO = 3.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=2500)
    ap.add_argument("--repeats", type=int, default=1, help="timed runs per method (the fastest is kept)")
    ap.add_argument("--out", default="benchmarks/out/iterative_ensemble.json")
    ap.add_argument("--smoke", action="store_true", help="a 3 h arc, the member floor, no warm-up (a smoke run)")
    args = ap.parse_args(argv)
    sc, truth, floor = example_setup(args.smoke)
    if args.smoke:
        args.members, args.repeats = floor, 1
    else:  # build/load the model once
        estimate(sc, truth.measurements(), "ensemble", EstimationSettings(ensemble_size=floor, progress=False))
    settings = EstimationSettings(ensemble_size=args.members, progress=False)
    rows = {"scenario": sc.name, "members": args.members}
    best, posts = {"ensemble": float("inf"), "ies": float("inf")}, {}
    for _ in range(args.repeats):  # interleaved, so that a change of the machine's load hits both
        for method in best:
            t0 = time.perf_counter()
            post = estimate(sc, truth.measurements(), method, settings)
            wall = time.perf_counter() - t0
            if wall < best[method]:
                best[method], posts[method] = wall, post
    for method, post in posts.items():
        rows[f"{method}_wall_s"] = best[method]
        rows[f"{method}_thrust"] = list(post.estimate("a1"))
        rows[f"{method}_drag"] = list(post.estimate("drag"))
        rows[f"{method}_timings_s"] = dict(post.timings_s)
    rows["ies_iterations"] = posts["ies"].extra["iterations"]
    rows["ies_converged"] = posts["ies"].extra["converged"]
    rows["ratio_ies_to_single"] = rows["ies_wall_s"] / rows["ensemble_wall_s"]
    rows["load_average_1min"] = os.getloadavg()[0]
    (a, sa), (b, sb) = rows["ensemble_thrust"], rows["ies_thrust"]
    print(f"{sc.name}, {args.members} members: single update {rows['ensemble_wall_s']:.2f} s, ies "
          f"{rows['ies_wall_s']:.2f} s ({rows['ies_iterations']} iterations, "
          f"{'converged' if rows['ies_converged'] else 'NOT converged'}) = {rows['ratio_ies_to_single']:.2f}x "
          f"(target <= {TARGET_RATIO:g}x); thrust {a:.3f} +/- {sa:.3f} against {b:.3f} +/- {sb:.3f}; "
          f"load {rows['load_average_1min']:.2f}")
    write_json(args.out, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
