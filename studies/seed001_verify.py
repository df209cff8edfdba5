"""Seed 001, Tables 1-3 "Numerical Inference" columns: analytic sigmas (Eq. 6) against the
ensemble Kalman update on brahe truth data, for the uniform and the optimised schedules,
beside the seed's numbers.

    python studies/seed001_verify.py [--ensemble 5000] [--out studies/out/seed001_verify]

Done-when of issue 4: numerical within 5 % of analytic for both schedules, and the
reduction of the minimised sigma within 3 percentage points of the analytic reduction.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from inference.workflows.verify import verify
from oed.results import write_json

# seed 001 numerical inference columns, um/s^2: (Constant, Optimized)
SEED_NUMERICAL = {
    "single-segment": {"drag": (0.0855, 0.0699), "a1": (0.1549, 0.1241)},
    "three-segment": {"drag": (0.1596, 0.1257), "a1": (0.2337, 0.1869), "a2": (0.1500, 0.1259),
                      "a3": (0.2364, 0.1882)},
    "three-segment-a2": {"drag": (0.1608, 0.1439), "a1": (0.2333, 0.2280), "a2": (0.1522, 0.1141),
                         "a3": (0.2375, 0.2567)},
}


def minimised_change(rows, params, kind):
    u = math.sqrt(sum(rows[p][f"sigma_{kind}_uniform"] ** 2 for p in params))
    o = math.sqrt(sum(rows[p][f"sigma_{kind}_optimized"] ** 2 for p in params))
    return 100 * (o / u - 1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ensemble", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", default="studies/out/seed001_verify")
    args = ap.parse_args(argv)
    summary = {}
    ok = True
    for name, seed_rows in SEED_NUMERICAL.items():
        res = verify(name, out=Path(args.out) / name, ensemble_size=args.ensemble, seed=args.seed)
        params = res["criterion"]["parameters"]
        ca, cn = minimised_change(res["rows"], params, "analytic"), minimised_change(res["rows"], params, "numerical")
        print(f"\n{name} ({args.ensemble} members): minimised {', '.join(params)}: analytic change {ca:.1f} %, "
              f"numerical {cn:.1f} % (difference {cn - ca:+.1f} pp)")
        print(f"{'':6s} {'analytic u':>10s} {'numer. u':>9s} {'seed num u':>10s} | {'analytic o':>10s} "
              f"{'numer. o':>9s} {'seed num o':>10s} | agree u/o %")
        for p, r in res["rows"].items():
            su, so = seed_rows[p]
            au, ao = r["agreement_uniform_percent"], r["agreement_optimized_percent"]
            ok &= abs(au) < 5 and abs(ao) < 5
            print(f"{p:6s} {r['sigma_analytic_uniform']:10.4f} {r['sigma_numerical_uniform']:9.4f} {su:10.4f} | "
                  f"{r['sigma_analytic_optimized']:10.4f} {r['sigma_numerical_optimized']:9.4f} {so:10.4f} | "
                  f"{au:+.1f} / {ao:+.1f}")
        ok &= abs(cn - ca) <= 3
        summary[name] = {"rows": res["rows"], "seed_numerical": seed_rows, "minimised_change_analytic": ca,
                         "minimised_change_numerical": cn, "wall_time_s": res["wall_time_s"]}
    write_json(Path(args.out) / "summary.json", summary)
    print(f"\nall within 5 % and 3 pp: {ok}; wrote {args.out}/summary.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
