"""Every performance figure of the project in one command and one JSON table.

    python benchmarks/run_all.py [--quick | --smoke] [--out benchmarks/out/summary.json]

Runs ``bench_oed.py`` (designer solve times and the SLSQP ratio), ``bench_propagation.py``
(per-member propagation cost and the brahe ratio), ``bench_inference.py`` (ensemble and
linearised wall times, Monte Carlo throughput on 1 and 2 workers) and ``bench_diagnose.py``
(a full diagnosis of a 16 h arc, with seed 000's kernel and with the empirical covariance),
``bench_iterative_ensemble.py`` (the iterative ensemble smoother against the single update on
the seed 000 example), ``bench_full_design.py`` (full-model prediction,
schedule and trade), ``bench_long_arcs.py`` (the fit against the arc length, chained beside dense) and
``bench_inflight.py`` (the 7-day campaign's update at 48 h against the full fit, and ``replan`` after
it), each measured against its peer in the same run, and
collects their headline numbers.  ``--quick`` skips the Monte Carlo throughput and keeps the long
arcs to 16-96 h at 10-min fixes.  ``--smoke`` runs every script at its smallest size (each
one's ``--smoke``; ``bench_diagnose.py`` with seed 000's kernel only; one 10 h arc, the
shortest the long arcs' 8 h firing allows, chained only, for ``bench_long_arcs.py``; a 40 h
campaign with seed 000's kernels for ``bench_inflight.py``): its
figures mean nothing, it only shows that every script runs and prints its lines, in about a
minute (``tests/studies/test_benchmarks_smoke.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from oed.results import read_json, write_json

HERE = Path(__file__).parent


def run(script: str, out: Path, *extra: str) -> dict:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, str(HERE / script), "--out", str(out), *extra], check=True)
    data = read_json(out)
    data["_wall_s"] = time.perf_counter() - t0
    return data


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE / "out" / "summary.json"))
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="no Monte Carlo throughput; long arcs 16-96 h, 10-min fixes")
    mode.add_argument("--smoke", action="store_true", help="every script at its smallest size (a smoke run)")
    args = ap.parse_args(argv)
    out = Path(args.out).parent
    out.mkdir(parents=True, exist_ok=True)
    smoke = ["--smoke"] if args.smoke else []
    oed = run("bench_oed.py", out / "oed.json", *smoke)
    prop = run("bench_propagation.py", out / "propagation.json", *smoke)
    inf = run("bench_inference.py", out / "inference.json", *(["--mc-samples", "0"] if args.quick else smoke))
    diag = run("bench_diagnose.py", out / "diagnose.json", *smoke)
    if args.smoke:  # the same script and path as the seed kernel's, 20 s more: not in the smoke run
        print("bench_diagnose.py --kernel empirical: not in the smoke run")
        diag_emp = {}
    else:
        diag_emp = run("bench_diagnose.py", out / "diagnose_empirical.json", "--kernel", "empirical")
    ies = run("bench_iterative_ensemble.py", out / "iterative_ensemble.json", *smoke)
    full = run("bench_full_design.py", out / "full_design.json", *smoke)
    arcs = (["--arcs-h", "16", "48", "96", "--intervals-min", "10"] if args.quick
            else ["--arcs-h", "10", "--intervals-min", "10", "--dense-limit-gb", "0"] if args.smoke else [])
    long_arcs = run("bench_long_arcs.py", out / "long_arcs.json", *arcs)
    inflight = run("bench_inflight.py", out / "inflight.json", *smoke)
    table = {
        "load_average_1min": os.getloadavg()[0],
        "long_arc_growth_exponents": long_arcs.get("exponents"),
        "oed_local_ipopt_s": {k: v["ipopt_local_s"] for k, v in oed["oed"].items()},
        "oed_slsqp_over_ipopt": {k: v["slsqp_over_ipopt_time"] for k, v in oed["oed"].items()},
        "oed_global_pipeline_s": {k: v["global_pipeline_s"] for k, v in oed["oed"].items()},
        "propagation_ms_per_member": prop.get("per_member_wall_ms"),
        "brahe_over_member": prop.get("ratio_brahe_dp54_to_member"),
        "propagation_2500_members_s": prop.get("members_wall_s"),
        "ensemble_example_s": inf.get("example_wall_s"),
        "linearized_example_s": inf.get("linearized_wall_s"),
        "ies_example_s": ies.get("ies_wall_s"),
        "ies_over_single_update": ies.get("ratio_ies_to_single"),
        "montecarlo_samples_per_min": {w: inf.get(f"montecarlo_samples_per_min_{w}_workers") for w in (1, 2)},
        "montecarlo_parallel_efficiency": inf.get("montecarlo_parallel_efficiency"),
        "diagnose_16h_s": diag.get("diagnosis_wall_s"),
        "diagnose_16h_over_base_fit": diag.get("ratio_diagnosis_to_base_fit"),
        "diagnose_16h_empirical_s": diag_emp.get("diagnosis_wall_s"),
        "diagnose_16h_empirical_over_base_fit": diag_emp.get("ratio_diagnosis_to_base_fit"),
        "diagnose_plan_command_s": diag.get("plan_wall_s"),
        "full_model_prediction_s": full.get("prediction_s"),
        "full_model_schedule_s": full.get("schedule_s"),
        "full_model_trade_speedup": full.get("trade_speedup"),
        "inflight_update_over_full_fit": inflight.get("ratio_update_to_full_fit"),
        "inflight_replan_s": inflight.get("replan", {}).get("replan_s"),
    }
    write_json(args.out, table)
    print(json.dumps(table, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
