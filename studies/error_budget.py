"""Error budget of the thrust estimate by force group (issue 14): which truth-minus-model
difference biases the normalised thrust error, and which only spreads it.

For a base scenario and a set of RAAN, brahe simulates noise-free measurements with one
group of forces differing from the model at a time (``--configs``), the linearised fit
infers the thrust with the scenario's kernel, and z = (a1 - a1_true) / sigma is recorded.
Without GPS noise z is the sample's deterministic error, so its mean over uniformly spread
RAAN is a Monte Carlo's bias (the tesseral gravity terms' phase turns with the RAAN, by m
times the RAAN step: N points average every order m that is not a multiple of N, so choose N
with no multiple near the resonant orders of the orbit, ~16, 31-32, 47-48 and 63-64 in LEO).  One JSON per (config, RAAN) in
``OUT/rows`` (skipped when present: resumable); then ``error_budget.json`` and ``.csv``.

    python studies/error_budget.py SCENARIO [--raan 7] [--configs matched,drag,gravity]
        [--out studies/out/error_budget]
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from oed.results import read_json, write_csv, write_json
from oed.scenario import load_scenario, scenario_from_dict

_OFF = {"drag": False, "srp": False, "sun": False, "moon": False}
CONFIGS = {
    "full": {},
    "matched": {"gravity_degree": 30, **_OFF},
    "gravity": dict(_OFF),
    "drag": {"gravity_degree": 30, "srp": False, "sun": False, "moon": False},
    "srp": {"gravity_degree": 30, "drag": False, "sun": False, "moon": False},
    "third_body": {"gravity_degree": 30, "drag": False, "srp": False},
}
"""Truth toggles (:class:`inference.truth.forces.ForceToggles` fields) per config: the model
has degree-30 gravity, so ``gravity_degree = 30`` removes the truncation error."""


def run_row(scenario, config: str, raan_deg: float) -> dict:
    """One noise-free fit: the config's truth at this RAAN, linearised, z of every thrust segment."""
    from inference.estimation.methods import infer
    from inference.truth.simulate import simulate_truth

    doc = copy.deepcopy(scenario.raw)
    doc["orbit"]["raan_deg"] = float(raan_deg)
    sc = scenario_from_dict(doc, source=f"{scenario.name} at RAAN {raan_deg:g} deg")
    truth = simulate_truth(sc, include=CONFIGS[config], noise_sigma_m=0.0)
    post = infer(sc, truth.measurements(), method="linearized", progress=False, residuals=False)
    row = {"config": config, "raan_deg": float(raan_deg)}
    for k, a_true in enumerate(sc.maneuver.true_acceleration_um_s2, start=1):
        m, s = post.estimate(f"a{k}")
        row.update({f"a{k}_um_s2": m, f"a{k}_sigma_um_s2": s, f"z{k}": (m - a_true) / s})
    return row


def summarize(rows: list[dict]) -> dict:
    """Mean and rms of z1 per config."""
    out = {}
    for c in sorted({r["config"] for r in rows}):
        z = np.array([r["z1"] for r in rows if r["config"] == c])
        out[c] = {"count": int(z.size), "mean_z": float(z.mean()), "rms_z": float(np.sqrt(np.mean(z**2)))}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", help="scenario TOML or built-in name (its kernel is used)")
    ap.add_argument("--raan", type=int, default=7, help="RAAN points spread over 360 deg (default 7)")
    ap.add_argument("--configs", default="matched,gravity,drag", help=f"comma list of {', '.join(CONFIGS)}")
    ap.add_argument("--out", default="studies/out/error_budget")
    args = ap.parse_args(argv)
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    bad = [c for c in configs if c not in CONFIGS]
    if bad or args.raan < 1:
        ap.error(f"--configs: expected names from {', '.join(CONFIGS)} and --raan >= 1, got {bad or args.raan}")
    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    (out / "rows").mkdir(parents=True, exist_ok=True)
    rows = []
    jobs = [(c, 360.0 * k / args.raan) for c in configs for k in range(args.raan)]
    for c, raan in tqdm(jobs, desc="error budget", unit="fit"):
        path = out / "rows" / f"{c}_{raan:07.3f}.json"
        if path.exists():
            rows.append(read_json(path))
            continue
        row = run_row(scenario, c, raan)
        write_json(path, row)
        rows.append(row)
    summary = summarize(rows)
    write_json(out / "error_budget.json", {"scenario": scenario.name, "summary": summary, "rows": rows})
    header = list(dict.fromkeys(k for r in rows for k in r))
    write_csv(out / "error_budget.csv", header, [[r.get(k) for k in header] for r in rows])
    for c, s in summary.items():
        print(f"{c:10s} z mean {s['mean_z']:+.3f} rms {s['rms_z']:.3f} ({s['count']} RAAN)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
