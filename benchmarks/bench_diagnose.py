"""Wall time of a full diagnosis of a 16 h arc (seed000-example, 97 measurements at 10 min,
SRP with A/m = 1 m^2/kg hidden in the brahe truth; Sun and Moon off), target < 2 min on the
2-core machine, against its peer measured in the same run: the base model's fit alone (the
one fit every inference does), so the ratio is what the screening, the confirmations and the
detectability table cost on top; and of ``thrust-oed diagnose seed000-example --plan`` as a
fresh command (imports, model build and table), target < 10 s.  ``--kernel empirical``
diagnoses with the empirical modelling-error covariance a new scenario gets (``kernel =
"empirical"``, ``"nrlmsise"`` drag: the diagnose matrix's calibrated arm, calibrated once and
cached; its dense covariance is the costly metric), and times its plan in process.  Writes
JSON (default benchmarks/out/diagnose[_empirical].json, git-ignored).

    python benchmarks/bench_diagnose.py [--out PATH] [--hidden srp|none] [--kernel seed|empirical] [--smoke]

``--smoke``: a 3 h arc (19 fixes, one 1.5 h firing), the plan in process only (not the
command; seconds; the test suite runs it, ``tests/studies/test_benchmarks_smoke.py``: the
script runs and prints its line).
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
    ap.add_argument("--out", default=None)
    ap.add_argument("--hidden", default="srp", choices=["srp", "none"])
    ap.add_argument("--kernel", default="seed", choices=["seed", "empirical"])
    ap.add_argument("--smoke", action="store_true", help="a 3 h arc, no plan command (a smoke run)")
    args = ap.parse_args(argv)
    hours = 3.0 if args.smoke else 16.0
    out_path = args.out or str(Path(__file__).parent / "out" / ("diagnose.json" if args.kernel == "seed"
                                                                  else "diagnose_empirical.json"))
    from inference.dynamics.effects import EFFECT_NAMES
    from inference.dynamics.linearization import Linearization
    from inference.truth.simulate import simulate_truth
    from inference.workflows.diagnose import Diagnosis, diagnose
    from inference.workflows.diagnose.plan import plan

    if args.kernel == "seed" and not args.smoke:
        s = load_scenario("seed000-example")
    elif args.kernel == "seed":
        import tomllib

        from oed.scenario import builtin_toml, scenario_from_dict

        doc = tomllib.loads(builtin_toml("seed000-example"))
        doc["name"] = "seed000-example-3h"
        doc["maneuver"].update(duration_h=hours, segments_h=[[0.0, hours / 2]])
        s = scenario_from_dict(doc)
    else:
        from inference.workflows.diagnose.matrix import CALIBRATED_KERNEL, arc_scenario

        s = arc_scenario({"id": "bench", "kernel": CALIBRATED_KERNEL, "duration_h": hours, "interval_min": 10.0,
                          "firing_fraction": 0.5})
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
    t0 = time.perf_counter()
    Diagnosis(s, tr.times_s, tr.measured_positions_m).problem.base_fit()  # the peer: the base fit alone
    t_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    plan(s)
    t_plan_in = time.perf_counter() - t0
    plan_cmd = [sys.executable, "-c", "import sys; from oed.cli import main; sys.exit(main())", "diagnose",
                "seed000-example", "--plan"]  # the built-in as a user types it (the empirical arm is no built-in)
    t_plan = plan_cpu = None
    if not args.smoke:
        subprocess.run(plan_cmd, check=True, capture_output=True)  # the plan's model: compiled once, then cached
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(plan_cmd, check=True, capture_output=True)
        t_plan = time.perf_counter() - t0
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        plan_cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    command = ("not run (smoke)" if t_plan is None else f"{t_plan:.1f} s wall ({plan_cpu:.1f} s CPU)")
    out = {"scenario": s.name, "kernel": args.kernel, "hidden": args.hidden, "measurements": int(tr.times_s.size),
           "truth_s": t_truth, "compile_or_load_s": t_setup, "diagnosis_wall_s": t_diag,
           "peer_base_fit_s": t_fit, "ratio_diagnosis_to_base_fit": t_diag / t_fit, "plan_in_process_s": t_plan_in,
           "plan_wall_s": t_plan, "plan_cpu_s": plan_cpu, "plan_target_s": 10.0, "load_average": os.getloadavg(),
           "evaluations": res["evaluations"], "named_effects": res["named_effects"], "gap": res["gap"],
           "thrust_before": res["thrust_before"], "thrust_after": res["thrust_after"], "target_s": 120.0}
    write_json(out_path, out)
    print(f"diagnosis of a {hours:g} h arc ({args.kernel} kernel): {t_diag:.1f} s wall ({res['evaluations']} model "
          f"evaluations; truth {t_truth:.1f} s, compile/load {t_setup:.1f} s) = {t_diag / t_fit:.1f}x its peer, "
          f"the base fit alone ({t_fit:.2f} s); named {res['named_effects']}, "
          f"gap {[round(g, 3) for g in res['gap']]}; plan in process {t_plan_in:.1f} s; "
          f"thrust-oed diagnose seed000-example --plan {command}; "
          f"load {os.getloadavg()[0]:.1f}; wrote {out_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
