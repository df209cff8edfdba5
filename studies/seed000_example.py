"""Seed 000, Section 7 end to end: brahe truth for ``seed000-example`` (16 h, thrust
25 um/s^2 for the first 8 h, 97 measurements every 10 min, 3-sigma 10 m noise), then the
ensemble Kalman inference with 2500 members, printed beside the seed's numbers.

Seed 000 reports thrust 24.809 +/- 0.277 um/s^2 and drag 3.348 +/- 0.196 um/s^2 against
a true average drag of 3.520 um/s^2 (GMAT, MSISE-90).  Our truth is brahe (NRLMSISE-00),
so the true average drag is the truth's own (``TruthResult.mean_along_track_drag_um_s2``).

Done when the thrust mean lies within 3 sigma of 25 um/s^2 with 0.15 <= sigma <= 0.45 and
the drag mean within 3 sigma of the true average drag.

Usage::

    /work/venv/bin/python studies/seed000_example.py [--ensemble 2500] [--seed 0]
        [--truth-seed 1] [--out studies/out/seed000_example]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from oed.parameters import model_parameters
from oed.results import write_json
from oed.scenario import load_scenario

SEED000 = {"thrust_mean": 24.809, "thrust_sigma": 0.277, "drag_mean": 3.348, "drag_sigma": 0.196,
           "true_drag": 3.520, "true_thrust": 25.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ensemble", type=int, default=2500)
    ap.add_argument("--seed", type=int, default=0, help="inference seed")
    ap.add_argument("--truth-seed", type=int, default=None, help="measurement-noise seed (default truth.seed)")
    ap.add_argument("--degree", type=int, default=None)
    ap.add_argument("--step", type=float, default=None)
    ap.add_argument("--out", default="studies/out/seed000_example")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)

    from inference.estimation.methods import infer
    from inference.truth.io import write_truth_outputs
    from inference.truth.simulate import simulate_truth
    from inference.workflows.plots import write_figures

    scenario = load_scenario("seed000-example")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    truth = simulate_truth(scenario, seed=args.truth_seed)
    t_truth = time.perf_counter() - t0
    write_truth_outputs(truth, out / "truth")
    true_drag = float(truth.mean_along_track_drag_um_s2)
    true_thrust = float(truth.accelerations_um_s2[0])

    post = infer(scenario, truth.measurements(), ensemble_size=args.ensemble, seed=args.seed,
                 progress=not args.no_progress, degree=args.degree, step_s=args.step)
    post.extra["truth"] = {"thrust_um_s2": true_thrust, "mean_along_track_drag_um_s2": true_drag,
                           "initial_state": truth.initial_state, "truth_seed": truth.seed}
    post.write(out)
    tv = {"a1": true_thrust, "drag": true_drag,
          **dict(zip(model_parameters(0).group("position", "velocity").names, truth.initial_state))}
    write_figures(post, out, truth=tv, sigma_m=scenario.measurements.sigma_m,
                  segments_s=scenario.maneuver.segments_s)

    a_mu, a_sd = post.estimate("a1")
    d_mu, d_sd = post.estimate("drag")
    z_a = (a_mu - true_thrust) / a_sd
    z_d = (d_mu - true_drag) / d_sd
    x_err = post.mean[:3] - truth.initial_state[:3]
    v_err = post.mean[3:6] - truth.initial_state[3:]
    ok_thrust = abs(z_a) <= 3 and 0.15 <= a_sd <= 0.45
    ok_drag = abs(z_d) <= 3
    print(f"seed000-example, N = {post.ensemble_size}, seed {post.seed}, truth seed {truth.seed}")
    print(f"{'':22s}{'ours':>22s}{'seed 000':>22s}")
    print(f"{'thrust a1 [um/s^2]':22s}{a_mu:12.3f} +/- {a_sd:6.3f}{SEED000['thrust_mean']:12.3f} +/- "
          f"{SEED000['thrust_sigma']:6.3f}")
    print(f"{'  true':22s}{true_thrust:12.3f}{'':10s}{SEED000['true_thrust']:12.3f}")
    print(f"{'  (mean - true)/sigma':22s}{z_a:12.2f}{'':10s}{(SEED000['thrust_mean'] - 25) / SEED000['thrust_sigma']:12.2f}")
    print(f"{'drag [um/s^2]':22s}{d_mu:12.3f} +/- {d_sd:6.3f}{SEED000['drag_mean']:12.3f} +/- "
          f"{SEED000['drag_sigma']:6.3f}")
    print(f"{'  true average':22s}{true_drag:12.3f}{'':10s}{SEED000['true_drag']:12.3f}")
    print(f"{'  (mean - true)/sigma':22s}{z_d:12.2f}{'':10s}"
          f"{(SEED000['drag_mean'] - SEED000['true_drag']) / SEED000['drag_sigma']:12.2f}")
    print(f"correlation(a1, drag) = {post.summary.correlation[post.index('a1'), post.index('drag')]:+.3f}")
    print(f"initial position error {np.linalg.norm(x_err):.2f} m, velocity error {1e3 * np.linalg.norm(v_err):.2f} mm/s")
    if post.nis is not None:
        n = post.nis
        print(f"NIS = {n.value:.1f} (raw {n.raw:.1f}; d = {n.dof}, 95% [{n.lower:.1f}, {n.upper:.1f}])")
    if post.fit["chi2"] is not None:
        print(f"posterior-mean fit: RMS RSW = {np.round(post.fit['residual_rms_rsw_m'], 2)} m, "
              f"chi2/dof = {post.fit['chi2_per_dof']:.2f}")
    print(f"wall time: truth {t_truth:.1f} s, inference {post.wall_time_s:.1f} s "
          f"({', '.join(f'{k} {v:.1f}' for k, v in post.timings_s.items())})")
    print(f"criteria: thrust within 3 sigma and 0.15 <= sigma <= 0.45: {ok_thrust}; drag within 3 sigma: {ok_drag}")

    write_json(out / "seed000_example.json", {
        "scenario": scenario.name,
        "ensemble_size": post.ensemble_size,
        "seed": post.seed,
        "truth_seed": truth.seed,
        "ours": {"thrust_mean_um_s2": a_mu, "thrust_sigma_um_s2": a_sd, "drag_mean_um_s2": d_mu,
                 "drag_sigma_um_s2": d_sd, "thrust_z": z_a, "drag_z": z_d,
                 "correlation_thrust_drag": post.summary.correlation[post.index('a1'), post.index('drag')],
                 "initial_position_error_m": x_err, "initial_velocity_error_m_s": v_err,
                 "nis": None if post.nis is None else post.nis.to_dict(), "fit": post.fit},
        "truth": {"thrust_um_s2": true_thrust, "mean_along_track_drag_um_s2": true_drag},
        "seed000": SEED000,
        "wall_time_s": {"truth": t_truth, "inference": post.wall_time_s, **post.timings_s},
        "passed": {"thrust": ok_thrust, "drag": ok_drag},
    })
    print(f"wrote {out / 'seed000_example.json'}")
    return 0 if (ok_thrust and ok_drag) else 1


if __name__ == "__main__":
    sys.exit(main())
