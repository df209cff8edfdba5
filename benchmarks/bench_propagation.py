"""Benchmark of the ensemble forward model (seed 000, Eqs. 5 and 9) against brahe.

Measures, for a 16-h LEO arc (the ``seed000-example`` scenario, 97 measurements every
10 min, degree/order-30 JGM-3):

* the build time of :class:`inference.dynamics.propagator.ForwardModel` (a compile on the first run,
  a cache load afterwards);
* the wall and CPU time per ensemble member, averaged over ``--batch`` members mapped
  on ``--threads`` threads, with a process-noise input of the real shape;
* the wall time for ``--members`` (default 2500) members;
* optionally (``--compare-casadi``) the same for the scalar CasADi ``map`` backend;
* brahe's time to propagate the same arc (gravity only, degree 30, DP54 default and
  RKN12(10) high precision) and the ratio;
* the position error of our model (no drag/thrust/noise) against brahe's
  high-precision degree-30 propagation over the 16 h (max over the 97 times).

Usage::

    python benchmarks/bench_propagation.py [--out benchmarks/out/propagation.json] [--smoke]

``--smoke``: a 2 h arc, 8 members timed and 16 propagated (seconds; the test suite runs it,
``tests/studies/test_benchmarks_smoke.py``: the script runs and prints its lines).

The machine's load average is recorded: timings on a shared 2-core machine vary.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np


def _brahe_positions(scenario, times_s, degree, high_precision=True):
    import brahe

    from oed.frames import brahe_epoch, initial_state_eci

    brahe.initialize_eop()
    e0 = brahe_epoch(scenario.orbit.epoch)
    force = brahe.ForceModelConfig(gravity=brahe.GravityConfiguration(
        degree=degree, order=degree, model_type=brahe.GravityModelType.JGM3))
    cfg = (brahe.NumericalPropagationConfig.high_precision() if high_precision
           else brahe.NumericalPropagationConfig.default())
    params = np.array([4.0, 0.1, 1.0, 0.1, 1.0])
    x0 = initial_state_eci(scenario.orbit)
    # cost: one propagation to the end
    prop = brahe.NumericalOrbitPropagator(e0, x0, cfg, force, params)
    t0 = time.perf_counter()
    prop.propagate_to(e0 + float(times_s[-1]))
    cost = time.perf_counter() - t0
    # positions: stop at every time (brahe's dense output is not metre-accurate)
    prop = brahe.NumericalOrbitPropagator(e0, x0, cfg, force, params)
    out = []
    for t in times_s:
        prop.propagate_to(e0 + float(t))
        out.append(np.asarray(prop.current_state())[:3])
    return np.array(out), cost


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "out" / "propagation.json"))
    ap.add_argument("--degree", type=int, default=30)
    ap.add_argument("--step", type=float, default=None, help="max step (s); default ForwardModel's")
    ap.add_argument("--method", default="dop853")
    ap.add_argument("--gravity-mode", default="gauss2")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--backend", default="simd", help="simd (default) or casadi")
    ap.add_argument("--compare-casadi", action="store_true",
                    help="also time the scalar CasADi map backend on the --batch members")
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--members", type=int, default=2500)
    ap.add_argument("--hours", type=float, default=16.0)
    ap.add_argument("--smoke", action="store_true", help="2 h, 8 + 16 members (a smoke run)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.hours, args.batch, args.members = 2.0, 8, 16

    from inference.dynamics.propagator import ForwardModel
    from oed.frames import initial_state_eci
    from oed.scenario import load_scenario

    scenario = load_scenario("seed000-example")
    times = np.arange(0.0, args.hours * 3600.0 + 1e-9, 600.0)
    res: dict = {"degree": args.degree, "method": args.method, "gravity_mode": args.gravity_mode,
                 "backend": args.backend,
                 "hours": args.hours, "n_measurements": int(times.size), "threads": args.threads,
                 "load_average_start": os.getloadavg()}

    t0 = time.perf_counter()
    fm = ForwardModel(scenario, times, degree=args.degree, step_s=args.step, method=args.method,
                      gravity_mode=args.gravity_mode, threads=args.threads, backend=args.backend, verbose=True)
    res["build_s"] = time.perf_counter() - t0
    res["compiled_now"] = fm.compiled_now
    res["library"] = str(fm.library_path)
    res["step_max_s"] = fm.step_max_s
    res["n_steps"] = fm.grid.n_steps
    print(f"build {res['build_s']:.1f} s (compiled now: {fm.compiled_now}), K = {fm.grid.n_steps} steps")

    x0 = initial_state_eci(scenario.orbit)
    rng = np.random.default_rng(0)

    def ensemble(n):
        psi = np.tile(np.concatenate([x0, [0.0], [0.0] * fm.n_segments]), (n, 1))
        psi[:, :3] += rng.normal(0.0, 10.0 / 3.0, (n, 3))
        psi[:, 3:6] += rng.uniform(-1.0, 1.0, (n, 3))
        psi[:, 6] = rng.uniform(0.0, 7.0, n)
        psi[:, 7:] = rng.uniform(0.0, 40.0, (n, fm.n_segments))
        noise = rng.normal(0.0, 5.0, (n,) + fm.noise_shape)  # stand-in for GP draws (same shape)
        return psi, noise

    # accuracy against brahe, gravity only
    ref, res["brahe_dp54_s"] = _brahe_positions(scenario, times, args.degree, high_precision=False)
    ref, res["brahe_rkn1210_s"] = _brahe_positions(scenario, times, args.degree, high_precision=True)
    ours = fm.propagate(np.concatenate([x0, [0.0] * (1 + fm.n_segments)])[None])[0]
    err = np.linalg.norm(ours - ref, axis=1)
    res["max_position_error_vs_brahe_m"] = float(err.max())
    res["position_error_vs_brahe_m_hourly"] = [float(e) for e in err[::6]]
    print(f"max |r - r_brahe| over {args.hours:g} h: {err.max():.3f} m")

    psi, noise = ensemble(args.batch)
    fm.propagate(psi[:8], noise[:8])  # warm-up
    t0, c0 = time.perf_counter(), time.process_time()
    fm.propagate(psi, noise)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    res["per_member_wall_ms"] = 1e3 * wall / args.batch
    res["per_member_cpu_ms"] = 1e3 * cpu / args.batch
    print(f"{args.batch} members on {args.threads} threads: {res['per_member_wall_ms']:.2f} ms/member wall, "
          f"{res['per_member_cpu_ms']:.2f} ms/member CPU")
    res["ratio_brahe_dp54_to_member"] = res["brahe_dp54_s"] / (wall / args.batch)
    if args.compare_casadi and args.backend != "casadi":
        fc = ForwardModel(scenario, times, degree=args.degree, step_s=args.step, method=args.method,
                          gravity_mode=args.gravity_mode, threads=args.threads, backend="casadi", verbose=True)
        fc.propagate(psi[:8], noise[:8])
        t0, c0 = time.perf_counter(), time.process_time()
        pc = fc.propagate(psi, noise)
        res["casadi_map_per_member_wall_ms"] = 1e3 * (time.perf_counter() - t0) / args.batch
        res["casadi_map_per_member_cpu_ms"] = 1e3 * (time.process_time() - c0) / args.batch
        res["casadi_vs_simd_max_diff_m"] = float(np.abs(pc - fm.propagate(psi, noise)).max())
        print(f"casadi map backend: {res['casadi_map_per_member_wall_ms']:.2f} ms/member wall, "
              f"{res['casadi_map_per_member_cpu_ms']:.2f} ms/member CPU; max |simd - casadi| = "
              f"{res['casadi_vs_simd_max_diff_m']:.1e} m")
    print(f"brahe degree {args.degree}: DP54 {res['brahe_dp54_s']:.3f} s, RKN1210 {res['brahe_rkn1210_s']:.3f} s; "
          f"brahe DP54 / member = {res['ratio_brahe_dp54_to_member']:.0f}")

    psi, noise = ensemble(args.members)
    t0 = time.perf_counter()
    fm.propagate(psi, noise)
    res["members"] = args.members
    res["members_wall_s"] = time.perf_counter() - t0
    res["load_average_end"] = os.getloadavg()
    print(f"{args.members} members: {res['members_wall_s']:.1f} s wall (load average {res['load_average_end'][0]:.1f})")

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(f"wrote {out}")
    return res


if __name__ == "__main__":
    main()
