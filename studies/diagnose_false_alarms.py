"""False-alarm rate of ``thrust-oed diagnose`` on brahe data with nothing hidden.

For each seed (measurement noise seed; the initial RAAN is also varied so the gravity
truncation error differs), simulate a 6 h arc (thrust 25 um/s^2 over the first 3 h,
5-min measurements) with the truth of tests/workflows/test_diagnose.py (JGM-3 70x70, NRLMSISE-00,
nominal SRP, Sun and Moon off) and count the runs in which any effect is added.
With ``--with-third-bodies`` the Sun and Moon are on (natural strength): additions of
third_body_* there are real detections, not false alarms, and are counted separately.

    python studies/diagnose_false_alarms.py [--seeds 40] [--out studies/out/diagnose_false_alarms.json]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from oed.results import write_json
from oed.scenario import scenario_from_dict


def scen(raan_deg: float, hours: float = 6.0):
    return scenario_from_dict({
        "name": "false-alarms",
        "orbit": {"epoch": "2022-01-01T00:00:00Z", "semi_major_axis_km": 6789.0488, "eccentricity": 0.0003393,
                  "inclination_deg": 51.6441, "raan_deg": raan_deg, "arg_perigee_deg": 119.8379,
                  "mean_anomaly_deg": 30.2224},
        "maneuver": {"duration_h": hours, "segments_h": [[0.0, hours / 2]], "true_acceleration_um_s2": [25.0]},
        "measurements": {"interval_min": 5.0, "sigma_m": 10.0 / 3.0},
        "prior": {"position_sigma_m": 10.0 / 3.0},
    })


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--with-third-bodies", action="store_true")
    ap.add_argument("--out", default=str(Path(__file__).parent / "out" / "diagnose_false_alarms.json"))
    args = ap.parse_args(argv)
    from inference.truth.simulate import simulate_truth
    from inference.workflows.diagnose import diagnose

    include = {} if args.with_third_bodies else {"sun": False, "moon": False}
    runs = []
    t0 = time.perf_counter()
    for seed in range(args.seeds):
        raan = float((76.2242 + 37.0 * seed) % 360.0)
        s = scen(raan)
        tr = simulate_truth(s, seed=100 + seed, include=include)
        res, _ = diagnose(s, tr.times_s, tr.measured_positions_m, true_thrust_um_s2=[25.0])
        added = res["named_effects"] + res["unexplained"]
        runs.append({"seed": seed, "raan_deg": raan, "added": added, "gap": res["gap"],
                     "bias_over_sigma": res["thrust_before"]["a1"]["bias_over_sigma"]})
        print(f"seed {seed:3d} raan {raan:6.1f}: added {added or '-'} gap {res['gap'][0]:.3f}", flush=True)
    real = ("third_body_sun", "third_body_moon") if args.with_third_bodies else ()
    alarms = [r for r in runs if any(a not in real for a in r["added"])]
    detections = {n: sum(n in r["added"] for r in runs) for n in real}
    z = np.array([r["bias_over_sigma"] for r in runs])
    out = {"seeds": args.seeds, "with_third_bodies": args.with_third_bodies,
           "false_alarm_rate": len(alarms) / len(runs), "alarms": alarms, "goal": 0.05,
           "third_body_detections": detections,
           "gap_mean": float(np.mean([r["gap"][0] for r in runs])),
           "thrust_bias_over_sigma_mean": float(z.mean()), "thrust_bias_over_sigma_std": float(z.std()),
           "runs": runs, "wall_s": time.perf_counter() - t0}
    write_json(args.out, out)
    print(f"false-alarm rate {out['false_alarm_rate']:.3f} over {len(runs)} seeds "
          f"(goal <= 0.05); mean gap {out['gap_mean']:.3f}"
          + (f"; third-body detections {detections}" if real else "") + f"; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
