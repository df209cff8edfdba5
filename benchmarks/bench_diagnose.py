"""Wall time of a full diagnosis of a 16 h arc (seed000-example, 97 measurements at 10 min,
SRP with A/m = 1 m^2/kg hidden in the brahe truth; Sun and Moon off), target < 2 min on the
2-core machine; and of ``thrust-oed diagnose seed000-example --plan`` as a fresh command
(imports, model build and table), target < 10 s.  Writes JSON (default
benchmarks/out/diagnose.json, git-ignored).

    python benchmarks/bench_diagnose.py [--out PATH] [--hidden srp|none]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

from oed.results import write_json
from oed.scenario import load_scenario


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(Path(__file__).parent / "out" / "diagnose.json"))
    ap.add_argument("--hidden", default="srp", choices=["srp", "none"])
    args = ap.parse_args(argv)
    from inference.dynamics.effects import EFFECT_NAMES
    from inference.dynamics.linearization import Linearization
    from inference.truth.simulate import simulate_truth
    from inference.workflows.diagnose import diagnose

    s = load_scenario("seed000-example")
    include = {"sun": False, "moon": False}
    if args.hidden == "srp":
        include["extra_srp_area_to_mass_m2_kg"] = 1.0
    t0 = time.perf_counter()
    tr = simulate_truth(s, seed=1, include=include)
    t_truth = time.perf_counter() - t0
    t0 = time.perf_counter()
    Linearization(s, tr.times_s, effects=EFFECT_NAMES)  # diagnose's model: compile (or load the cached library)
    t_setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    res, _ = diagnose(s, tr.times_s, tr.measured_positions_m, true_thrust_um_s2=[25.0])
    t_diag = time.perf_counter() - t0
    plan_cmd = [sys.executable, "-c", "import sys; from oed.cli import main; sys.exit(main())", "diagnose", s.name,
                "--plan"]
    subprocess.run(plan_cmd, check=True, capture_output=True)  # the plan's model: compiled once, then cached
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(plan_cmd, check=True, capture_output=True)
    t_plan = time.perf_counter() - t0
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    plan_cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    out = {"scenario": s.name, "hidden": args.hidden, "measurements": int(tr.times_s.size),
           "truth_s": t_truth, "compile_or_load_s": t_setup, "diagnosis_wall_s": t_diag,
           "plan_wall_s": t_plan, "plan_cpu_s": plan_cpu, "plan_target_s": 10.0, "load_average": os.getloadavg(),
           "evaluations": res["evaluations"], "named_effects": res["named_effects"], "gap": res["gap"],
           "thrust_before": res["thrust_before"], "thrust_after": res["thrust_after"], "target_s": 120.0}
    write_json(args.out, out)
    print(f"diagnosis of a 16 h arc: {t_diag:.1f} s wall ({res['evaluations']} model evaluations; "
          f"truth {t_truth:.1f} s, compile/load {t_setup:.1f} s); named {res['named_effects']}, "
          f"gap {[round(g, 3) for g in res['gap']]}; --plan {t_plan:.1f} s wall ({plan_cpu:.1f} s CPU); "
          f"load {os.getloadavg()[0]:.1f}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
