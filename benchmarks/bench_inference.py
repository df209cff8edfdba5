"""Inference benchmark: the whole seed 000 example (2500 members, 16 h, degree 30, GP
noise), the linearised and batch fits of the same data, and Monte Carlo throughput on 1 and 2 local workers with the parallel efficiency.

    python benchmarks/bench_inference.py [--members 2500] [--mc-samples 6] [--out benchmarks/out/inference.json] [--smoke]

``--smoke``: a 3 h arc of seed 000's orbit (19 fixes, one 1.5 h firing), the ensemble at its
member floor, no warm-up runs (the times include the model builds), no Monte Carlo (seconds; the test suite runs it,
``tests/studies/test_benchmarks_smoke.py``: the script runs and prints its lines).

Targets (2-core machine): the 2500-member example <= 60 s.  The machine's load average is
recorded with the figures: timings on a shared machine vary.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

from inference.estimation.methods import infer
from inference.estimation.priors import parameter_names
from inference.estimation.settings import ensemble_floor
from inference.truth.simulate import simulate_truth
from inference.workflows.montecarlo import montecarlo
from oed.results import write_json
from oed.scenario import load_scenario


def _smoke_scenario():
    """seed000-example cut to 3 h with one 1.5 h firing (the tests' short arc)."""
    import tomllib

    from oed.scenario import builtin_toml, scenario_from_dict

    doc = tomllib.loads(builtin_toml("seed000-example"))
    doc["name"] = "seed000-example-3h"
    doc["maneuver"].update(duration_h=3.0, segments_h=[[0.0, 1.5]])
    return scenario_from_dict(doc)


def example_setup(smoke: bool):
    """``(scenario, truth, floor)``: the seed 000 example (``smoke``: its 3 h cut), its brahe truth and
    the fewest members the ensemble accepts on it (max(d + 3, 10 p)); also the setup of
    ``bench_iterative_ensemble.py``."""
    sc = _smoke_scenario() if smoke else load_scenario("seed000-example")
    truth = simulate_truth(sc)
    return sc, truth, ensemble_floor(3 * truth.times_s.size, len(parameter_names(sc)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=2500)
    ap.add_argument("--mc-samples", type=int, default=6, help="samples per Monte Carlo throughput run (0: skip)")
    ap.add_argument("--mc-members", type=int, default=1000)
    ap.add_argument("--out", default="benchmarks/out/inference.json")
    ap.add_argument("--smoke", action="store_true", help="a 3 h arc, the member floor, no Monte Carlo (a smoke run)")
    args = ap.parse_args(argv)
    # build/load the model once, with the fewest members the ensemble accepts
    sc, truth, warm_up = example_setup(args.smoke)
    if args.smoke:  # no warm-up: the times include the model builds
        args.members, args.mc_samples = warm_up, 0
    else:
        infer(sc, truth.measurements(), ensemble_size=warm_up, progress=False, residuals=False)
    t0 = time.perf_counter()
    post = infer(sc, truth.measurements(), ensemble_size=args.members, progress=False, residuals=False)
    wall = time.perf_counter() - t0
    mean, sigma = post.estimate("a1")
    rows = {"example_members": args.members, "example_wall_s": wall, "example_thrust": [mean, sigma],
            "load_average_1min": os.getloadavg()[0]}
    print(f"{sc.name}, {args.members} members: {wall:.1f} s (target <= 60 s); thrust {mean:.3f} +/- {sigma:.3f}")
    for method in ("linearized", "batch"):
        if not args.smoke:
            infer(sc, truth.measurements(), method=method, progress=False)  # build/load once
        t0 = time.perf_counter()
        p = infer(sc, truth.measurements(), method=method, progress=False)
        w = time.perf_counter() - t0
        rows[f"{method}_wall_s"] = w
        rows[f"{method}_thrust"] = list(p.estimate("a1"))
        print(f"{sc.name}, {method}: {w:.2f} s (target <= 5 s for linearized; "
              f"{wall / w:.1f}x faster than the ensemble); thrust {p.estimate('a1')[0]:.3f} +/- {p.estimate('a1')[1]:.3f}")
    if args.mc_samples:
        for workers in (1, 2):
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                montecarlo("seed000-example", "fixed", samples=args.mc_samples, out=d, ensemble_size=args.mc_members,
                           workers=workers, progress=False, seed=1000 + workers)
                rate = args.mc_samples / (time.perf_counter() - t0) * 60.0
            rows[f"montecarlo_samples_per_min_{workers}_workers"] = rate
            print(f"Monte Carlo, {workers} worker(s), {args.mc_members} members: {rate:.2f} samples/min")
        rows["montecarlo_parallel_efficiency"] = (rows["montecarlo_samples_per_min_2_workers"]
                                                  / (2 * rows["montecarlo_samples_per_min_1_workers"]))
        print(f"parallel efficiency on 2 workers: {rows['montecarlo_parallel_efficiency']:.2f}")
    write_json(args.out, rows)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
