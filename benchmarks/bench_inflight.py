"""In-flight benchmark: the update after a downlink against the full fit of the same fixes, and
``replan`` after it, with each one's peak memory.

    python benchmarks/bench_inflight.py [--scenario campaign-7day] [--downlink-h 24] [--smoke]
                                        [--out benchmarks/out/inflight.json]

The data are made here: a brahe truth of the campaign (``simulate_truth``, truth seed 7) up to two
downlinks, every ``--downlink-h`` (default 24 h), cached in the output folder.  Measured, each in
its own process (so that its peak resident memory is its own; the kernel resolved from the cache,
a calibration if none is cached, outside the timing):

* (a) the full fit (``infer``, linearised) of every fix up to the second downlink (48 h);
* (b) the update with the second downlink after the update with the first (``update``: the fit of
  the new chunk from the state the first left, and the prediction of the rest of the plan), and its
  ratio to (a), target <= 0.10; the estimates against (a)'s, in (a)'s sigmas;
* (c) ``replan`` from the state (b) left (the candidate plans for the rest of the campaign), target
  <= 60 s; and the whole process that runs it (imports, kernel, state, replan: ``thrust-oed
  replan`` without its file).

``--smoke``: a 40 h campaign on seed 000's orbit with seed 000's kernels (no calibration), two
firings, 10-min fixes, 120 s steps, downlinks every 6 h: its figures mean nothing, it only shows the
script runs (``tests/studies/test_benchmarks_smoke.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
TRUTH_SEED = 7


def _scenario(name: str, smoke: bool):
    """The campaign with its modelling error resolved (the cached calibration, or one made now)."""
    from inference.workflows.auto_kernel import resolve_kernel
    from oed.scenario import load_scenario

    if smoke:
        import tomllib

        from oed.scenario import builtin_toml, scenario_from_dict

        doc = tomllib.loads(builtin_toml("seed000-example"))
        doc["name"] = "inflight-40h"
        doc["maneuver"].update(duration_h=40.0, segments_h=[[2.0, 8.0], [26.0, 31.0]],
                               true_acceleration_um_s2=[24.0, 26.0])
        doc["measurements"].pop("min_spacing_min", None)
        doc["inference"]["step_s"] = 120.0
        return scenario_from_dict(doc)
    return resolve_kernel(load_scenario(name))[0]


def _downlinks(sc, downlink_h: float, folder: Path) -> list[Path]:
    """The first two downlinks of a brahe truth of ``sc`` (written once into ``folder``)."""
    from inference.truth.simulate import simulate_truth
    from oed.measurements.csv_files import write_measurements_csv

    paths = [folder / f"inflight_{sc.name}_{downlink_h:g}h_{k}.csv" for k in (1, 2)]
    if not all(p.is_file() for p in paths):
        t = sc.uniform_times_s()
        t = t[t <= 2 * downlink_h * 3600.0 + 1e-6]
        truth = simulate_truth(sc, times_s=t, seed=TRUTH_SEED)
        cut = int(np.searchsorted(truth.times_s, downlink_h * 3600.0 + 1e-6))
        for p, sl in zip(paths, (slice(0, cut), slice(cut, None))):
            write_measurements_csv(p, truth.times_s[sl], truth.measured_positions_m[sl])
    return paths


def _estimates(post) -> dict:
    return {n: list(post.estimate(n)) for n in post.parameters if n == "drag" or n.startswith("a")}


def one(phase: str, name: str, smoke: bool, downlink_h: float, folder: Path) -> dict:
    """One phase in this process (``--one``): ``fit``, ``update`` or ``replan``."""
    from inference.estimation.sequential import STATE_FILE, ChainState
    from oed.measurements import MeasuredPositions, read_measurements

    sc = _scenario(name, smoke)
    d1, d2 = (read_measurements(p, sc) for p in _downlinks(sc, downlink_h, folder))
    state_path = folder / f"inflight_{sc.name}_{downlink_h:g}h_{STATE_FILE}"
    if phase == "fit":
        from inference.estimation.methods import infer

        both = MeasuredPositions(np.concatenate([d1.times_s, d2.times_s]), np.vstack([d1.positions_m, d2.positions_m]),
                                 "first two downlinks")
        t0 = time.perf_counter()
        post = infer(sc, both, method="linearized")
        return {"fit_s": time.perf_counter() - t0, "fixes": post.measurement_count, "estimates": _estimates(post),
                "verdict": post.verdict["level"]}
    if phase == "update":
        from inference.workflows.inflight import update

        t0 = time.perf_counter()
        first = update(sc, d1)
        t1 = time.perf_counter()
        second = update(sc, d2, state=first.state)
        t2 = time.perf_counter()
        second.state.save(state_path)
        return {"first_update_s": t1 - t0, "update_s": t2 - t1, "update_fit_s": second.timings_s["update_s"],
                "update_prediction_s": second.timings_s["prediction_s"], "fixes": second.posterior.measurement_count,
                "estimates": _estimates(second.posterior), "verdict": second.posterior.verdict["level"]}
    from inference.workflows.replan import replan

    state = ChainState.load(state_path)
    t0 = time.perf_counter()
    plan = replan(sc, state)
    return {"replan_s": time.perf_counter() - t0, "best": plan["best"], "answer": plan["answer"],
            "candidates": [{"name": c["name"], "fixes": c["fixes"], "wall_s": c["wall_time_s"],
                            "largest_sigma_final": max(c["sigma_final"].values())} for c in plan["candidates"]]}


def _run(phase: str, args) -> dict:
    cmd = [sys.executable, __file__, "--one", phase, "--scenario", args.scenario, "--downlink-h", str(args.downlink_h),
           "--out", args.out] + (["--smoke"] if args.smoke else [])
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)  # this child's own peak resident memory (kB)
    if os.waitstatus_to_exitcode(status):
        raise RuntimeError(f"{' '.join(cmd)}: exit status {os.waitstatus_to_exitcode(status)}")
    row = json.loads(out.strip().splitlines()[-1])
    row.update(process_s=time.perf_counter() - t0, peak_gb=usage.ru_maxrss / 1e6, load_average_1min=load)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="campaign-7day", help="a campaign of at least two downlinks")
    ap.add_argument("--downlink-h", type=float, default=None, help="hours between downlinks (default 24; smoke 6)")
    ap.add_argument("--smoke", action="store_true", help="a 40 h campaign with seed 000's kernels (a smoke run)")
    ap.add_argument("--one", default=None, choices=["fit", "update", "replan"], help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(HERE / "out" / "inflight.json"))
    args = ap.parse_args(argv)
    args.downlink_h = args.downlink_h or (6.0 if args.smoke else 24.0)
    if not args.downlink_h > 0:
        raise SystemExit(f"--downlink-h: expected a positive number of hours, got {args.downlink_h:g}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.one:
        print(json.dumps(one(args.one, args.scenario, args.smoke, args.downlink_h, out.parent)))
        return 0
    sc = _scenario(args.scenario, args.smoke)  # a calibration, if any, before the timings
    if 2 * args.downlink_h * 3600.0 >= sc.maneuver.duration_s:
        raise SystemExit(f"--downlink-h: two downlinks of {args.downlink_h:g} h reach the end of {sc.name} "
                         f"({sc.maneuver.duration_s / 3600.0:g} h): nothing left to replan")
    _downlinks(sc, args.downlink_h, out.parent)
    h2 = 2 * args.downlink_h
    fit, upd, rep = (_run(p, args) for p in ("fit", "update", "replan"))
    ratio, ratio_fit = upd["update_s"] / fit["fit_s"], upd["update_fit_s"] / fit["fit_s"]
    worst = max(abs(upd["estimates"][n][0] - m) / s for n, (m, s) in fit["estimates"].items())
    sig = max(abs(upd["estimates"][n][1] / s - 1) for n, (m, s) in fit["estimates"].items())
    print(f"{sc.name}: full fit of the first {h2:g} h ({fit['fixes']} fixes): {fit['fit_s']:.1f} s, peak "
          f"{fit['peak_gb']:.2f} GB, {fit['verdict']} (load {fit['load_average_1min']:.2f})", flush=True)
    print(f"{sc.name}: update to {h2:g} h after the {args.downlink_h:g} h one: {upd['update_s']:.1f} s (fit "
          f"{upd['update_fit_s']:.1f} s, prediction {upd['update_prediction_s']:.1f} s) = {ratio:.3f}x the full fit "
          f"(fit alone {ratio_fit:.3f}x; target <= 0.10); peak {upd['peak_gb']:.2f} GB; estimates within "
          f"{worst:.3f} sigma, sigmas within {sig:.2%} of the full fit's (load {upd['load_average_1min']:.2f})",
          flush=True)
    print(f"{sc.name}: replan from {h2:g} h: {rep['replan_s']:.1f} s ({len(rep['candidates'])} candidates; target "
          f"<= 60 s), the whole process {rep['process_s']:.1f} s; peak {rep['peak_gb']:.2f} GB; {rep['answer']} "
          f"(load {rep['load_average_1min']:.2f})", flush=True)
    summary = {"scenario": sc.name, "downlink_h": args.downlink_h, "truth_seed": TRUTH_SEED, "full_fit": fit,
               "update": upd, "replan": rep, "ratio_update_to_full_fit": ratio,
               "ratio_update_fit_to_full_fit": ratio_fit, "update_vs_full_fit_max_sigma": worst,
               "update_vs_full_fit_sigma_ratio": sig, "load_average_1min": os.getloadavg()[0],
               "targets": {"ratio_update_to_full_fit": 0.10, "replan_s": 60.0}}
    out.write_text(json.dumps(summary, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
