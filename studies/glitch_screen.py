"""Glitch screen on seed 000's example with the calibrated kernel (issue 13): ten 1 km glitches
at random rows of each of ``--arcs`` arcs; is every glitch flagged, and is no clean fix
rejected?

One brahe truth of ``seed000-calibrated`` (97 fixes over 16 h); per arc a fresh GPS noise draw
(``measurements.sigma_m`` per axis) and ten distinct random rows moved by 1 km in a random
direction.  Each arc is fitted with ``--method`` (default ``linearized``) and
``outliers = "reject"`` (the flagged fixes removed and the fit repeated until none is
flagged); the arc counts as clean when the union of the rejected fixes is exactly the ten
glitched rows.  Results go to ``OUT/arcs.jsonl`` (one line per arc, resumable) and
``OUT/summary.json``.

``--mode linear`` runs the same screen (:func:`inference.estimation.outliers.screen`, the
functions the fits call) on the problem linearised once about the fit of a clean arc: the
score ``Q r`` does not depend on where the fit lands within the linear range (a 1 km glitch
moves the thrust by a few sigma), so each arc costs a second instead of two Gauss-Newton fits
(~30 s on an idle machine, minutes on a loaded one).

    python studies/glitch_screen.py --arcs 100 --out out/glitch_screen
    python studies/glitch_screen.py --arcs 100 --mode linear --out out/glitch_screen_linear
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from inference.estimation.methods import estimate
from inference.estimation.observations import observations
from inference.estimation.outliers import scoring_prior, screen
from inference.estimation.settings import EstimationSettings
from inference.truth.simulate import simulate_truth
from oed.measurements import MeasuredPositions, measurement_vector
from oed.scenario import load_scenario

GLITCH_M = 1000.0
GLITCHES = 10


def arc_measurements(truth, sigma_m: float, seed: int, glitches: int = GLITCHES, size_m: float = GLITCH_M):
    """``(MeasuredPositions, glitched rows)``: the truth's noise-free positions plus Gaussian
    noise of ``sigma_m`` per axis and ``glitches`` distinct rows moved by ``size_m`` in a random
    direction (seeded by ``seed``)."""
    rng = np.random.default_rng(seed)
    pos = truth.states[:, :3] + rng.normal(0.0, sigma_m, size=truth.states[:, :3].shape)
    rows = np.sort(rng.choice(pos.shape[0], size=glitches, replace=False))
    u = rng.standard_normal((glitches, 3))
    pos[rows] += size_m * u / np.linalg.norm(u, axis=1, keepdims=True)
    return MeasuredPositions(truth.times_s, pos, f"arc {seed}"), rows


def run_arc(scenario, truth, seed: int, method: str, model=None) -> dict:
    """Fit one arc with rejection on and compare the rejected rows with the glitched ones
    (``model``: a ready model for the truth's times, reused by the first fit)."""
    meas, rows = arc_measurements(truth, scenario.measurements.sigma_m, seed)
    t0 = time.perf_counter()
    post = estimate(scenario, meas, method, EstimationSettings(progress=False, outliers="reject"), model=model)
    rejected = sorted(f["index"] for f in post.outliers["rejected"])
    glitched = [int(r) for r in rows]
    return {"seed": seed, "glitched": glitched, "rejected": rejected, "refits": post.outliers["refits"],
            "missed": sorted(set(glitched) - set(rejected)), "clean_rejected": sorted(set(rejected) - set(glitched)),
            "min_glitch_sigma": min((f["sigma"] for f in post.outliers["rejected"] if f["index"] in glitched),
                                    default=None),
            "final_worst_sigma": post.outliers["worst"][0]["sigma"], "a1": post.estimate("a1"),
            "chi2_per_dof": post.fit["chi2_per_dof"], "wall_s": time.perf_counter() - t0}


class LinearScreen:
    """The screen of :func:`run_arc` on the problem linearised about the linearised fit of a
    clean arc (seed 1000): ``Sigma`` (whitened noise plus modelling error), ``J`` (whitened)
    and the model positions there, fixed for every arc."""

    def __init__(self, scenario, truth, lin):
        clean, _ = arc_measurements(truth, scenario.measurements.sigma_m, 1000, glitches=0)
        post = estimate(scenario, clean, "linearized", EstimationSettings(progress=False), model=lin)
        self.scenario, self.psi = scenario, post.mean
        from inference.estimation.priors import prior_spec

        self.spec = prior_spec(scenario, clean.times_s, clean.positions_m, names=lin.parameter_names)
        self.free = np.array([k != "fixed" for k in self.spec.kinds])
        self.obs = observations(scenario, clean)
        pos, Jp, _ = lin.evaluate(self.psi)
        self.model_vector = measurement_vector(pos)
        self.J = self.obs.whiten(Jp[:, self.free].T).T
        total = self.obs.noise_covariance() + lin.noise_covariance(self.psi, include_measurement=False)
        self.Sigma = self.obs.whiten(self.obs.whiten(total).T)

    def run(self, truth, seed: int, glitches: int = GLITCHES) -> dict:
        meas, rows = arc_measurements(truth, self.scenario.measurements.sigma_m, seed, glitches)
        t0 = time.perf_counter()
        centre, prec = scoring_prior(self.spec, self.free)
        r = self.obs.whiten(measurement_vector(meas.positions_m) - self.model_vector) + self.J @ (
            self.psi[self.free] - centre)
        sig, flagged = screen(r, self.Sigma, self.J, prec, 5.0)
        glitched = [int(x) for x in rows]
        keep = np.setdiff1d(np.arange(sig.size), flagged)
        return {"seed": seed, "glitched": glitched, "rejected": sorted(flagged), "refits": 0,
                "missed": sorted(set(glitched) - set(flagged)), "clean_rejected": sorted(set(flagged) - set(glitched)),
                "min_glitch_sigma": float(min(sig[glitched])), "final_worst_sigma": float(max(sig[keep])),
                "a1": None, "chi2_per_dof": None, "wall_s": time.perf_counter() - t0}


def summarize(records: list[dict]) -> dict:
    n = len(records)
    return {"arcs": n, "glitches_per_arc": GLITCHES, "glitch_m": GLITCH_M,
            "arcs_all_glitches_flagged": sum(not r["missed"] for r in records),
            "arcs_no_clean_fix_rejected": sum(not r["clean_rejected"] for r in records),
            "fraction_no_clean_fix_rejected": sum(not r["clean_rejected"] for r in records) / max(n, 1),
            "smallest_glitch_sigma": min((r["min_glitch_sigma"] for r in records if r["min_glitch_sigma"]),
                                         default=None),
            "largest_final_sigma": max((r["final_worst_sigma"] for r in records), default=None),
            "mean_wall_s": float(np.mean([r["wall_s"] for r in records])) if records else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arcs", type=int, default=100)
    ap.add_argument("--method", default="linearized")
    ap.add_argument("--scenario", default="seed000-calibrated")
    ap.add_argument("--mode", choices=("fit", "linear"), default="fit",
                    help="fit: two Gauss-Newton fits per arc (default); linear: the screen on the linearised problem")
    ap.add_argument("--out", default="out/glitch_screen")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = load_scenario(args.scenario)
    truth = simulate_truth(sc, seed=0)
    model = None
    if args.method in ("linearized", "batch"):
        from inference.dynamics.linearization import Linearization

        model = Linearization(sc, truth.times_s, effects=())
    linear = LinearScreen(sc, truth, model) if args.mode == "linear" else None
    log = out / "arcs.jsonl"
    done = {json.loads(ln)["seed"]: json.loads(ln) for ln in log.read_text().splitlines()} if log.exists() else {}
    with log.open("a") as fh:
        for seed in range(args.arcs):
            if seed in done:
                continue
            rec = linear.run(truth, seed) if linear else run_arc(sc, truth, seed, args.method, model)
            done[seed] = rec
            fh.write(json.dumps(rec) + "\n")
            fh.flush()
            print(f"arc {seed}: missed {rec['missed']}, clean rejected {rec['clean_rejected']}, "
                  f"{rec['refits']} refit(s), {rec['wall_s']:.1f} s", flush=True)
    summary = summarize([done[s] for s in range(args.arcs)])
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
