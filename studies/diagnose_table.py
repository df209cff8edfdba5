"""The README's diagnose table: one effect hidden in brahe data, on the 6 h arcs of
tests/workflows/test_diagnose.py (every 5 min, 3 h firing) and on seed 000's own geometry
(16 h, every 10 min, 8 h firing), with the minimum detectable strength of the effect beside
what was found.  Thrust 25 um/s^2; Sun and Moon off unless the Moon is the effect.

    python studies/diagnose_table.py [--out studies/out/diagnose_table.json] [--kernel seed000-example|empirical]

"min. detectable" is the hidden effect's minimum detectable strength on these data, with (in
brackets) its alias and the strength that tells the two apart.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

from oed.results import write_json
from oed.scenario import builtin_toml, scenario_from_dict

QUIET = {"sun": False, "moon": False}
CASES = {
    "thrust yaw 20 deg": ({**QUIET, "thrust_yaw_deg": 20.0}, "thrust_misalignment_crosstrack"),
    "thrust ends 1200 s late": ({**QUIET, "thrust_end_offset_s": 1200.0}, "thrust_timing_offset"),
    "yaw 20 deg + bias (8, -6, 5) m": ({**QUIET, "thrust_yaw_deg": 20.0, "measurement_bias_m": (8.0, -6.0, 5.0)},
                                       "thrust_misalignment_crosstrack"),
    "thrust drift +30 % over the firing": ({**QUIET, "thrust_drift_frac": 0.3}, "thrust_drift"),
    "SRP, +1 m^2/kg": ({**QUIET, "extra_srp_area_to_mass_m2_kg": 1.0}, "srp"),
    "Moon, natural strength": ({"sun": False}, "third_body_moon"),
    "bias (8, -6, 5) m": ({**QUIET, "measurement_bias_m": (8.0, -6.0, 5.0)}, "measurement_bias"),
    "nothing (Sun and Moon natural)": ({}, None),
}
GEOMETRIES = {"6 h, every 5 min": (6.0, 5.0), "seed 000: 16 h, every 10 min": (16.0, 10.0)}


def scenario(kernel: str, hours: float, interval_min: float):
    """The table's scenario: a built-in's kernel, or ``"empirical"``: the empirical
    modelling-error covariance a new scenario gets, with ``"nrlmsise"`` drag (the diagnose
    matrix's calibrated arm, calibrated once on seed 000's 16 h arc and cached)."""
    if kernel == "empirical":
        from inference.workflows.diagnose.matrix import CALIBRATED_KERNEL, base_document

        doc = base_document(CALIBRATED_KERNEL)
    else:
        doc = tomllib.loads(builtin_toml(kernel))
    doc["name"] = f"table-{hours:g}h"
    doc["maneuver"].update(duration_h=hours, segments_h=[[0.0, hours / 2]], true_acceleration_um_s2=[25.0])
    doc["measurements"]["interval_min"] = interval_min
    doc["measurements"].pop("min_spacing_min", None)
    return scenario_from_dict(doc)


def _mds(res, effect) -> str:
    if effect is None:
        return "-"
    row = next(d for d in res["detectability"] if d["name"] == effect)
    mds = ", ".join(f"{p['mds']:.3g}" for p in row["parameters"] if p["mds"] is not None)
    sep = ", ".join("never" if p["separable_mds"] is None else f"{p['separable_mds']:.3g}"
                    for p in row["parameters"] if p["mds"] is not None)
    return f"{mds} ({row['alias']}: {sep})" if row.get("alias") else mds


def _estimate(res, effect) -> str:
    if effect is None:
        return "-"
    ps = {q: v for q, v in res["final_parameters"].items() if q.startswith(effect + ".")} or {
        q: v for a in res["candidates"] for c in a["candidates"] if c["name"] == effect and "confirmation" in c
        for q, v in c["confirmation"]["estimate"].items()}
    return ", ".join(f"{v['value']:.3g} +/- {v['sigma']:.2g}" for v in ps.values() if v["sigma"] > 0) or "-"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(Path(__file__).parent / "out" / "diagnose_table.json"))
    ap.add_argument("--kernel", default="seed000-example", choices=["seed000-example", "seed000-calibrated", "empirical"])
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    from inference.truth.simulate import simulate_truth
    from inference.workflows.diagnose import diagnose

    rows, out = [], []
    for geo, (hours, dt) in GEOMETRIES.items():
        sc = scenario(args.kernel, hours, dt)
        for case, (include, effect) in CASES.items():
            tr = simulate_truth(sc, seed=args.seed, include=include)
            res, _ = diagnose(sc, tr.times_s, tr.measured_positions_m, true_thrust_um_s2=[25.0])
            b, a = res["thrust_before"]["a1"], res["thrust_after"]["a1"]
            named = ", ".join(res["named_effects"] + res["unexplained"]) or "none"
            if res["ambiguous"]:
                named += " (ambiguous: " + "; ".join(" / ".join(g) for g in res["ambiguous"]) + ")"
            kept = ", ".join(res["final_model"]) or "none"
            row = (f"| {geo} | {case} | {named} | {kept} | {' -> '.join(f'{g:.2f}' for g in res['gap'])} "
                   f"({res['gap_bounds'][1]:.2f}; {res['status']}) | {_estimate(res, effect)} | {_mds(res, effect)} | "
                   f"{b['bias_over_sigma']:+.2f} -> {a['bias_over_sigma']:+.2f} (sigma {b['sigma_um_s2']:.2f} -> "
                   f"{a['sigma_um_s2']:.2f}) | {res['runtime_s']:.0f} s |")
            print(row, flush=True)
            rows.append(row)
            out.append({"geometry": geo, "case": case, "effect": effect, "result": res})
    write_json(args.out, {"kernel": args.kernel, "seed": args.seed, "rows": rows, "runs": out})
    print("| arc | hidden | named | final model | chi^2/dof (upper bound; status) | estimate | min. detectable | "
          "thrust bias/sigma before -> after | time |")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
