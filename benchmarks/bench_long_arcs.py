"""Long-arc benchmark: wall time and peak memory of the default fit (linearised, the modelling
error in R) against the arc length, the chained covariance beside the dense one it replaces
(measured in the same run while the dense one fits in memory), and the fitted growth exponents.

    python benchmarks/bench_long_arcs.py [--arcs-h 16 48 96 168 336] [--intervals-min 10 1]
                                         [--dense-limit-gb 12] [--out benchmarks/out/long_arcs.json]

Each fit runs in its own process (so that its peak resident memory is its own) on brahe data
of seed 000's orbit: one 8 h firing at the start, fixes every 10 or 1 min, seed 000's kernels
(no calibration inside the timing; the empirical covariance costs the same per chunk).  The time
is the fit's (``infer``), the model build and the brahe simulation excluded; the exponent is
the slope of log(time) and log(memory) against log(arc) between 2 and 14 days.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import time
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent


def _scenario(arc_h: float, interval_min: float):
    import tomllib

    from oed.scenario import builtin_toml, scenario_from_dict

    doc = tomllib.loads(builtin_toml("seed000-example"))
    doc["name"] = f"arc{arc_h:g}h-{interval_min:g}min"
    doc["maneuver"].update(duration_h=float(arc_h), segments_h=[[0.0, 8.0]])
    doc["measurements"].update(interval_min=float(interval_min))
    doc["measurements"].pop("min_spacing_min", None)
    return scenario_from_dict(doc)


def one(arc_h: float, interval_min: float, mode: str, data: Path) -> dict:
    """One fit in this process (``--one``): ``mode`` ``chained`` (the default path) or ``dense``."""
    import inference.estimation.linearized as linearized
    from inference.dynamics.linearization import Linearization
    from inference.estimation.methods import infer
    from oed.measurements import read_measurements

    sc = _scenario(arc_h, interval_min)
    meas = read_measurements(data, sc)
    if mode == "dense":
        linearized.chunk_bounds = lambda nodes: [0, len(nodes) - 1]
    lin = Linearization(sc, meas.times_s)
    t0 = time.perf_counter()
    post = infer(sc, meas, method="linearized", forward=lin)
    wall = time.perf_counter() - t0
    a, s = post.estimate("a1")
    return {"arc_h": arc_h, "interval_min": interval_min, "mode": mode, "fixes": int(meas.times_s.size),
            "fit_s": wall, "a1": a, "sigma_a1": s, "chi2": post.fit["chi2"], "dof": post.fit["dof"],
            "verdict": post.verdict["level"], "representation": post.extra["modelling_error_covariance"]}


def _data(arc_h: float, interval_min: float, folder: Path) -> Path:
    path = folder / f"arc{arc_h:g}h-{interval_min:g}min.csv"
    if not path.is_file():
        from oed.measurements.csv_files import write_measurements_csv
        from inference.truth.simulate import simulate_truth

        truth = simulate_truth(_scenario(arc_h, interval_min), seed=3)
        write_measurements_csv(path, truth.times_s, truth.measured_positions_m)
    return path


def _dense_gb(arc_h: float, interval_min: float) -> float:
    """Peak of the dense path, GB: J_n, Sigma_n, their product and R (8 bytes a number)."""
    m, K = arc_h * 60.0 / interval_min + 1, arc_h * 60.0
    return 8 * (2 * 3 * m * 3 * K + (3 * K) ** 2 + 2 * (3 * m) ** 2) / 1e9


def _run(arc_h, interval_min, mode, data) -> dict:
    cmd = [sys.executable, __file__, "--one", f"{arc_h}", f"{interval_min}", mode, str(data)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)  # this child's own peak resident memory (kB)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise RuntimeError(f"{' '.join(cmd)}: exit status {proc.returncode}")
    row = json.loads(out.strip().splitlines()[-1])
    row["peak_gb"] = usage.ru_maxrss / 1e6
    return row


def _exponent(rows, key: str) -> float | None:
    pts = [(r["arc_h"], r[key]) for r in rows if 48 <= r["arc_h"] <= 336 and r.get(key) and math.isfinite(r[key])]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arcs-h", type=float, nargs="+", default=[16, 48, 96, 168, 336])
    ap.add_argument("--intervals-min", type=float, nargs="+", default=[10, 1])
    ap.add_argument("--dense-limit-gb", type=float, default=12.0)
    ap.add_argument("--one", nargs=4, metavar=("ARC_H", "INTERVAL_MIN", "MODE", "DATA"), help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(HERE / "out" / "long_arcs.json"))
    args = ap.parse_args(argv)
    if args.one:
        a, i, mode, data = args.one
        print(json.dumps(one(float(a), float(i), mode, Path(data))))
        return 0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    for interval in args.intervals_min:
        for arc in args.arcs_h:
            data = _data(arc, interval, out.parent)
            modes = ["chained"] + (["dense"] if _dense_gb(arc, interval) <= args.dense_limit_gb else [])
            for mode in modes:
                try:
                    r = _run(arc, interval, mode, data)
                except RuntimeError as exc:  # one failed fit is a figure too; the others still run
                    print(f"{arc:5g} h, {interval:g}-min fixes, {mode}: FAILED TO RUN: {exc}", flush=True)
                    rows.append({"arc_h": arc, "interval_min": interval, "mode": mode, "fit_s": math.nan,
                                 "peak_gb": math.nan, "error": str(exc)})
                    continue
                rows.append(r)
                print(f"{arc:5g} h, {interval:g}-min fixes ({r['fixes']}), {mode:7s}: fit {r['fit_s']:7.1f} s, "
                      f"peak {r['peak_gb']:.2f} GB; a1 {r['a1']:.4f} +/- {r['sigma_a1']:.4f}, {r['verdict']}",
                      flush=True)
    summary = {"rows": rows, "load_average_1min": os.getloadavg()[0], "exponents": {}}
    for interval in args.intervals_min:
        for mode in ("chained", "dense"):
            sel = [r for r in rows if r["interval_min"] == interval and r["mode"] == mode]
            e_t, e_m = _exponent(sel, "fit_s"), _exponent(sel, "peak_gb")
            summary["exponents"][f"{mode}_{interval:g}min"] = {"time": e_t, "memory": e_m}
            if e_t is not None:
                span = [r["arc_h"] for r in sel if 48 <= r["arc_h"] <= 336]
                summary["exponents"][f"{mode}_{interval:g}min"]["arcs_h"] = span
                print(f"{interval:g}-min fixes, {mode}: growth exponents {min(span) / 24:g}-{max(span) / 24:g} days: "
                      f"time {e_t:.2f}, memory {e_m:.2f}")
        for arc in args.arcs_h:
            pair = {r["mode"]: r for r in rows if r["interval_min"] == interval and r["arc_h"] == arc}
            if len(pair) == 2:
                c, d = pair["chained"], pair["dense"]
                print(f"{arc:5g} h, {interval:g} min: chained / dense time {c['fit_s'] / d['fit_s']:.2f}, memory "
                      f"{c['peak_gb'] / d['peak_gb']:.2f}, sigma(a1) {c['sigma_a1'] / d['sigma_a1']:.3f}")
    out.write_text(json.dumps(summary, indent=2))
    print(f"wrote {out}")
    return 0 if not any(math.isnan(r["fit_s"]) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
