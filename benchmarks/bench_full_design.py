"""Full-model designer benchmark (``schedule --model full``), each figure with a peer
measured in the same run:

* one full-model prediction (posterior at 97 times, Hermite-interpolated dense model) against
  the node-based linearisation of the same times (variational step over a grid through the
  times, R by the backward recursion, NumPy posterior); target <= 1 s;
* the full-model schedule optimisation of ``seed000-calibrated`` (multistart IPOPT with the
  model's gradient, the CW start and the bound) against SciPy SLSQP on the same objective,
  gradient, start and constraints (one start); target <= 60 s;
* ``trade --model full`` against ``trade --infer --method linearized`` on a 5-point sweep of
  the maneuver duration.

    python benchmarks/bench_full_design.py [--out benchmarks/out/full_design.json] [--skip-trade] [--smoke]

``--smoke``: a 3 h arc of ``seed000-calibrated`` (19 fixes, one 1.5 h firing), one timed
prediction, the uniform and CW starts only, a 2-point trade (seconds; the test suite runs it,
``tests/studies/test_benchmarks_smoke.py``: the script runs and prints its lines).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from scipy.optimize import minimize

from inference.dynamics.linearization import Linearization
from inference.estimation.priors import prior_spec
from inference.information.design import full_model
from oed.design.exact import ExactDesign
from oed.design.problem import design_problem
from oed.design.schedule import schedule
from oed.results import write_json
from oed.scenario import load_scenario

SCENARIO = "seed000-calibrated"


def _node_prediction(sc, tau):
    lin = Linearization(sc, tau)
    psi = lin.nominal_psi()
    pos, J, _ = lin.evaluate(psi)
    spec = prior_spec(sc, tau, pos, names=lin.parameter_names)
    keep = np.array([k != "fixed" for k in spec.kinds])
    R = lin.noise_covariance(psi)
    F = np.diag(1.0 / spec.sigma[keep] ** 2) + J[:, keep].T @ np.linalg.solve(R, J[:, keep])
    return float(np.sqrt(np.linalg.inv(F)[-1, -1]))


def _slsqp(problem, model):
    lay = ExactDesign(problem, model, model.thrust_index, "measurements")
    tau0 = problem.tau_nominal_s
    fg = lay.objective(tau0, problem.segments_s, np.zeros((1, 2)), "A")
    z0 = lay.join(tau0, problem.segments_s, np.zeros((1, 2)))
    v0 = fg(z0)[0]
    lb, ub = lay.bounds(tau0)
    gap = problem.min_spacing_s / problem.T_s
    cons = {"type": "ineq", "fun": lambda z: np.diff(z) - gap,
            "jac": lambda z: np.eye(z.size, k=1)[:-1] - np.eye(z.size)[:-1]}
    t0 = time.perf_counter()
    res = minimize(lambda z: fg(z)[0] / v0, z0, jac=lambda z: fg(z)[1] / v0, method="SLSQP",
                   bounds=list(zip(lb, ub)), constraints=[cons], options={"maxiter": 300, "ftol": 1e-10})
    return time.perf_counter() - t0, float(res.fun * v0), bool(res.success)


def _smoke_scenario():
    """``seed000-calibrated`` cut to 3 h with one 1.5 h firing."""
    import tomllib

    from oed.scenario import builtin_toml, scenario_from_dict

    doc = tomllib.loads(builtin_toml(SCENARIO))
    doc["name"] = f"{SCENARIO}-3h"
    doc["maneuver"].update(duration_h=3.0, segments_h=[[0.0, 1.5]])
    return scenario_from_dict(doc)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="benchmarks/out/full_design.json")
    ap.add_argument("--skip-trade", action="store_true", help="leave out the 5-point trade comparison")
    ap.add_argument("--smoke", action="store_true", help="a 3 h arc, one prediction, two starts, 2-point trade")
    args = ap.parse_args(argv)
    sc = _smoke_scenario() if args.smoke else load_scenario(SCENARIO)
    tau = sc.uniform_times_s()
    out = {"scenario": sc.name, "measurements": int(tau.size)}

    t0 = time.perf_counter()
    model = full_model(sc)
    out["model_build_s"] = time.perf_counter() - t0
    model.sigma(tau)
    reps = 1 if args.smoke else 10
    t0 = time.perf_counter()
    for _ in range(reps):
        sigma = model.sigma(tau)["a1"]
    out["prediction_s"] = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    peer = _node_prediction(sc, tau)
    out["node_linearisation_prediction_s"] = time.perf_counter() - t0
    out["prediction_sigma_a1"] = {"full_model": sigma, "node_linearisation": peer}
    out["prediction_speedup"] = out["node_linearisation_prediction_s"] / out["prediction_s"]
    print(f"prediction: {1e3 * out['prediction_s']:.1f} ms (node linearisation {out['node_linearisation_prediction_s']:.2f} s, "
          f"x{out['prediction_speedup']:.0f}); sigma(a1) {sigma:.5f} vs {peer:.5f}; model build {out['model_build_s']:.1f} s")

    t0 = time.perf_counter()
    res = schedule(sc, model=model, multistart=0 if args.smoke else None)
    out["schedule_s"] = time.perf_counter() - t0
    out["schedule_sigma_a1"] = res["sigma_optimized"]["a1"]
    out["schedule_starts"] = len(res["starts"])
    problem = design_problem(sc)
    t_slsqp, v_slsqp, ok = _slsqp(problem, model)
    ipopt_uniform = next(s for s in res["starts"] if s["start"] == "uniform")
    out["ipopt_uniform_start"] = {"wall_s": ipopt_uniform["wall_time_s"], "value": ipopt_uniform["value"]}
    out["slsqp_uniform_start"] = {"wall_s": t_slsqp, "value": v_slsqp, "success": ok}
    print(f"schedule --model full: {out['schedule_s']:.1f} s for {out['schedule_starts']} starts + bound "
          f"(sigma(a1) {out['schedule_sigma_a1']:.5f}); one start IPOPT {ipopt_uniform['wall_time_s']:.1f} s "
          f"(value {ipopt_uniform['value']:.6g}) vs SLSQP {t_slsqp:.1f} s (value {v_slsqp:.6g}, success {ok})")

    if not args.skip_trade:
        from inference.workflows.trade import trade

        vary = "maneuver.duration_h=2,3" if args.smoke else "maneuver.duration_h=4,6,8,12,16"
        t0 = time.perf_counter()
        fast = trade(sc, vary, model="full", progress=False)
        out["trade_full_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        slow = trade(sc, vary, infer=True, method="linearized", progress=False)
        out["trade_infer_s"] = time.perf_counter() - t0
        out["trade_speedup"] = out["trade_infer_s"] / out["trade_full_s"]
        out["trade_exponents"] = {"full": fast["power_law"], "infer": slow["power_law"]}
        print(f"trade {vary.count(',') + 1} points: --model full {out['trade_full_s']:.1f} s, "
              f"--infer {out['trade_infer_s']:.1f} s "
              f"(x{out['trade_speedup']:.1f})")
    write_json(args.out, out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
