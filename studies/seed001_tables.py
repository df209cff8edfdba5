"""Seed 001, Tables 1-3: our analytical uniform ("Constant") and optimised sigmas beside
the seed's analytical columns.

    python studies/seed001_tables.py [--out studies/out/seed001_tables.json]

The three-segment cases use a 5-minute minimum spacing (the seed's text says 10 minutes,
but its tables are only reachable with 5; see the README).
"""

from __future__ import annotations

import argparse
import sys

from oed.design.schedule import schedule
from oed.results import write_json

# seed 001 analytical prediction, um/s^2: (Constant, Optimized)
SEED = {
    "Table 1 (single-segment)": ("single-segment", {"drag": (0.0873, 0.0711), "a1": (0.1597, 0.1273)}),
    "Table 2 (three-segment)": ("three-segment", {"drag": (0.1630, 0.1270), "a1": (0.2393, 0.1885),
                                                  "a2": (0.1523, 0.1273), "a3": (0.2442, 0.1935)}),
    "Table 3 (three-segment-a2)": ("three-segment-a2", {"drag": (0.1630, 0.1468), "a1": (0.2393, 0.2344),
                                                        "a2": (0.1523, 0.1152), "a3": (0.2442, 0.2662)}),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="studies/out/seed001_tables.json")
    args = ap.parse_args(argv)
    report = {}
    for title, (name, seed) in SEED.items():
        res = schedule(name, out=None, figures=False)
        print(f"\n{title}   [um/s^2]   criterion {res['criterion']['name']}({', '.join(res['criterion']['parameters'])}),"
              f" gap to certified bound {100 * res['gap']:.2f}%, {res['wall_time_s']:.1f} s")
        print(f"{'':8s} {'seed const':>10s} {'ours const':>10s} {'seed opt':>9s} {'ours opt':>9s} "
              f"{'seed chg%':>9s} {'ours chg%':>9s}")
        rows = {}
        for p, (sc, so) in seed.items():
            oc, oo = res["sigma_uniform"][p], res["sigma_optimized"][p]
            rows[p] = {"seed_constant": sc, "ours_constant": oc, "seed_optimized": so, "ours_optimized": oo}
            print(f"{p:8s} {sc:10.4f} {oc:10.4f} {so:9.4f} {oo:9.4f} {100 * (so / sc - 1):9.1f} "
                  f"{100 * (oo / oc - 1):9.1f}")
        report[title] = {"scenario": name, "rows": rows, "gap": res["gap"], "lower_bound": res["lower_bound"],
                         "criterion": res["criterion"], "solver_status": res["solver_status"]}
    write_json(args.out, report)
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
