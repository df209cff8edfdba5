"""Seed 000, Section 7.2 trends with the full inference on brahe data: thrust sigma against
the maneuver length (Fig. 12: 50 measurements, thruster on for the first half; seed ~T^-0.8)
and against the measurement interval (Fig. 13: 16 h, 8 h firing; seed ~dt^0.05), and
against the true thrust (Fig. 11: constant).  The analytic (no modelling error) exponents are
printed beside them.

    python studies/seed000_trends.py [--ensemble 1000] [--method ensemble] [--intervals 5,10,20,40]
        [--out studies/out/seed000_trends]
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

from inference.workflows.trade import trade
from oed.results import write_json
from oed.scenario import load_scenario, scenario_from_dict

SEED = {"maneuver.duration_h": -0.8, "measurements.interval_min": 0.05, "maneuver.true_acceleration_um_s2": 0.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ensemble", type=int, default=1000)
    ap.add_argument("--out", default="studies/out/seed000_trends")
    ap.add_argument("--method", default="ensemble", help="inference method (ensemble, es-mda, linearized)")
    ap.add_argument("--intervals", default="5,10,20,40",
                    help="measurement intervals, min (60 makes the single ensemble update diverge: use "
                    "--method es-mda or linearized)")
    args = ap.parse_args(argv)
    base = load_scenario("seed000-example")
    raw50 = copy.deepcopy(base.raw)
    raw50["measurements"].pop("interval_min")
    raw50["measurements"]["count"] = 50
    raw50["measurements"]["min_spacing_min"] = 1.0  # 50 times over 2 h need < 5 min spacing
    sweeps = {
        "maneuver.duration_h": (scenario_from_dict(raw50), "2,4,8,12,16"),
        "measurements.interval_min": (base, args.intervals),
        "maneuver.true_acceleration_um_s2": (base, "5,10,20,40"),
    }
    report = {}
    for key, (sc, values) in sweeps.items():
        res = trade(sc, f"{key}={values}", out=Path(args.out) / key.replace(".", "_"), infer=True,
                    ensemble_size=args.ensemble, parameters=["a1"], progress=True, method=args.method)
        inf = res["power_law"]["sigma_inferred"]["a1"]["exponent"]
        ana = res["power_law"]["sigma_uniform"]["a1"]["exponent"]
        sig = [round(p["sigma_inferred"]["a1"], 4) for p in res["points"]]
        print(f"{key:34s} inferred sigma ~ x^{inf:+.2f} (seed 000: {SEED[key]:+.2f}); analytic, no modelling error: "
              f"x^{ana:+.2f}; inferred sigmas {sig}")
        report[key] = {"values": res["values"], "exponent_inferred": inf, "exponent_analytic": ana,
                       "exponent_seed000": SEED[key], "sigma_inferred": sig}
    write_json(Path(args.out) / "trends.json", report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
