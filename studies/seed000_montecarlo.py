"""Seed 000, Section 7.1: the two 500-sample Monte Carlo analyses (fixed orbit, then RAAN
uniform in [0, 360) deg), printed beside the seed's numbers.  Resumable: re-run with the same
--out to continue an interrupted study.

    python studies/seed000_montecarlo.py [--samples 500] [--ensemble 1000] [--workers 2] [--method ensemble]
        [--scenario seed000-example] [--out studies/out/seed000_montecarlo]

``--scenario`` takes any scenario file, e.g. one with another ``[inference]`` kernel.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from inference.workflows.montecarlo import SEED000_MC, montecarlo
from oed.results import write_json


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--ensemble", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--executor", default="local")
    ap.add_argument("--scenario", default="seed000-example")
    ap.add_argument("--method", default="ensemble", help="inference method (ensemble, linearized, ...)")
    ap.add_argument("--out", default="studies/out/seed000_montecarlo")
    args = ap.parse_args(argv)
    report = {}
    for variant in ("fixed", "raan"):
        res = montecarlo(args.scenario, variant, samples=args.samples, out=Path(args.out) / variant,
                         ensemble_size=args.ensemble, executor=args.executor, workers=args.workers,
                         method=args.method)
        s, ref = res["summary"], SEED000_MC[variant]
        print(f"{variant:5s} n = {s['count']}: normalised error mean {s['mean']:+.3f} (seed {ref['mean']:+.3f}), "
              f"std {s['std']:.3f} (seed {ref['std']:.3f}); coverage 1/2/3 sigma "
              f"{s['coverage']['1sigma']:.3f} / {s['coverage']['2sigma']:.3f} / {s['coverage']['3sigma']:.3f}")
        report[variant] = {"ours": s, "seed000": ref}
    write_json(Path(args.out) / "summary.json", report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
