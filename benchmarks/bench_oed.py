"""Designer benchmark: local IPOPT solve time per built-in case against SciPy SLSQP with
finite-difference gradients on the same local problem (same start, same constraints), and
the wall time of the whole global pipeline (relaxation bound + design).

Targets (2-core machine): one local IPOPT solve of single-segment <= 50 ms; the global
pipeline <= 5 s per case.

    python benchmarks/bench_oed.py [--out benchmarks/out/oed.json] [--repeat 5] [--smoke]

``--smoke``: the single-segment case only, one timed solve (seconds; the test suite runs it,
``tests/studies/test_benchmarks_smoke.py``: the script runs and prints its lines).
"""

from __future__ import annotations

import os

# The KKT systems here are tiny: BLAS/OpenMP threads only contend (measured 2x slower with
# threads on a loaded 2-core machine).  Set before CasADi/NumPy load their libraries.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys
import time

import numpy as np
from scipy.optimize import minimize

from oed.design.local import optimize_design, solve_local
from oed.design.problem import design_problem
from oed.results import write_json
from oed.scenario import load_scenario

CASES = ("single-segment", "three-segment", "three-segment-a2")


def slsqp(problem, tau0):
    """The same local problem (Eq. 7 of seed 001) with SLSQP and FD gradients."""
    T = problem.T_s
    ref = problem.value(tau0)

    def f(x):
        try:
            return problem.value(np.sort(x) * T) / ref
        except ValueError:
            return 1e3

    A = np.zeros((problem.m - 1, problem.m))
    A[np.arange(problem.m - 1), np.arange(problem.m - 1)] = -1
    A[np.arange(problem.m - 1), np.arange(1, problem.m)] = 1
    cons = [{"type": "ineq", "fun": lambda x: A @ x - problem.min_spacing_s / T, "jac": lambda x: A}]
    t0 = time.perf_counter()
    r = minimize(f, tau0 / T, method="SLSQP", bounds=[(0, 1)] * problem.m, constraints=cons,
                 options={"maxiter": 500, "ftol": 1e-12})
    return time.perf_counter() - t0, r.fun * ref, r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/out/oed.json")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--smoke", action="store_true", help="single-segment only, one repeat (a smoke run)")
    args = ap.parse_args(argv)
    repeat = 1 if args.smoke else args.repeat
    rows = {}
    for name in CASES[:1] if args.smoke else CASES:
        pr = design_problem(load_scenario(name))
        tau0 = pr.tau_nominal_s
        solve_local(pr, "measurements", tau0)  # build the solver once (not timed)
        times = []
        for _ in range(repeat):
            res = solve_local(pr, "measurements", tau0)
            times.append(res.wall_time_s)
        t_ipopt = float(np.median(times))
        t_slsqp, v_slsqp, r_slsqp = slsqp(pr, tau0)
        t0 = time.perf_counter()
        glob = optimize_design(design_problem(load_scenario(name)))
        t_global = time.perf_counter() - t0
        rows[name] = {
            "ipopt_local_s": t_ipopt,
            "ipopt_local_value": res.value,
            "ipopt_iterations": res.iterations,
            "slsqp_fd_s": t_slsqp,
            "slsqp_fd_value": v_slsqp,
            "slsqp_iterations": int(r_slsqp.nit),
            "slsqp_over_ipopt_time": t_slsqp / t_ipopt,
            "global_pipeline_s": t_global,
            "global_value": glob.value,
            "lower_bound": glob.lower_bound,
            "gap": glob.gap,
            "relaxation_s": glob.relaxation.wall_time_s,
        }
        r = rows[name]
        print(f"{name:18s} IPOPT local {1e3 * r['ipopt_local_s']:7.1f} ms (J={r['ipopt_local_value']:.6g}, "
              f"{r['ipopt_iterations']} it) | SLSQP+FD {1e3 * r['slsqp_fd_s']:8.1f} ms (J={r['slsqp_fd_value']:.6g}) "
              f"ratio {r['slsqp_over_ipopt_time']:6.1f}x | global {r['global_pipeline_s']:.2f} s, "
              f"gap {100 * r['gap']:.2f}%")
    write_json(args.out, {"oed": rows, "targets": {"ipopt_local_single_segment_s": 0.05, "global_pipeline_s": 5.0}})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
