"""Thrust-direction design on a drag-dominated coast (issue 11; seed 000 leaves "optimal
thrust vector direction and maneuver design" to future work).

On ``seed000-calibrated`` with the thruster on for 15.5 of the 16 h, the 0.5 h coast is too
short to tell a constant along-track drag from an along-track thrust: the two columns of the
sensitivity matrix are nearly parallel.  ``schedule --model full --direction`` chooses the
segment's pitch and yaw; the choice is then checked by inference on brahe truth flown with
that direction, against the along-track plan, over several noise seeds.

    python studies/thrust_direction.py [--coast-h 0.5] [--seeds 5] [--out studies/out/thrust_direction]

Writes ``thrust_direction.json``, ``thrust_direction.csv`` and ``thrust_direction.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

from inference.estimation.methods import infer
from inference.information.design import full_model
from inference.truth.simulate import simulate_truth
from inference.workflows.figures import pyplot, save_figure
from oed.design.schedule import schedule
from oed.results import output_dir, write_csv, write_json
from oed.scenario import load_scenario


def flown(sc, pitch_deg: float, yaw_deg: float):
    """The scenario with its one segment planned at (pitch, yaw)."""
    man = dataclasses.replace(sc.maneuver, thrust_pitch_deg=(float(pitch_deg),), thrust_yaw_deg=(float(yaw_deg),))
    return dataclasses.replace(sc, maneuver=man, name=f"{sc.name}-p{pitch_deg:.0f}-y{yaw_deg:.0f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coast-h", type=float, default=0.5, help="thrust-free coast at the end of the 16 h, h")
    ap.add_argument("--seeds", type=int, default=5, help="truth/noise draws per plan")
    ap.add_argument("--out", default="studies/out/thrust_direction")
    args = ap.parse_args(argv)
    out = output_dir(args.out)
    base = load_scenario("seed000-calibrated")
    T = base.maneuver.duration_h
    man = dataclasses.replace(base.maneuver, segments_h=((0.0, T - args.coast_h),))
    sc = dataclasses.replace(base, maneuver=man, name=f"seed000-calibrated-coast{args.coast_h:g}h")
    model = full_model(sc)
    design = schedule(sc, model=model, optimize_direction=True)
    pitch, yaw = float(design["thrust_pitch_deg"][0]), float(design["thrust_yaw_deg"][0])
    tau_u = sc.uniform_times_s()
    plans = {"along-track; uniform times": (0.0, 0.0, tau_u),
             f"designed direction (pitch {pitch:.1f} deg; yaw {yaw:.1f} deg); uniform times": (pitch, yaw, tau_u),
             "designed direction and times": (pitch, yaw, np.asarray(design["measurement_times_s"]))}
    rows, summary = [], {}
    for label, (p, y, tau) in plans.items():
        sc_p = flown(sc, p, y)
        predicted = model.sigma(tau, angles_deg=[[p, y]])["a1"]
        est, sig = [], []
        for s in range(args.seeds):
            meas = simulate_truth(sc_p, seed=s, times_s=tau).measurements()
            post = infer(sc_p, meas, method="linearized", progress=False)
            a, sa = post.estimate("a1")
            est.append(a)
            sig.append(sa)
            rows.append({"plan": label, "seed": s, "pitch_deg": p, "yaw_deg": y, "a1": a, "sigma_a1": sa,
                         "z": (a - sc.maneuver.true_acceleration_um_s2[0]) / sa, "predicted_sigma_a1": predicted})
            print(f"{label:45s} seed {s}: a1 {a:.4f} +/- {sa:.4f}", flush=True)
        est, sig = np.array(est), np.array(sig)
        summary[label] = {"pitch_deg": p, "yaw_deg": y, "predicted_sigma_a1": predicted,
                          "inferred_sigma_a1": float(sig.mean()), "error_rms": float(np.sqrt(np.mean((est - 25.0) ** 2))),
                          "estimates": est.tolist()}
    ref = summary["along-track; uniform times"]["inferred_sigma_a1"]
    for v in summary.values():
        v["inferred_vs_along_track"] = v["inferred_sigma_a1"] / ref
    result = {"scenario": sc.name, "coast_h": args.coast_h, "seeds": args.seeds, "design": {
        "pitch_deg": pitch, "yaw_deg": yaw, "message": design["message"], "starts": design["starts"]}, "plans": summary}
    write_json(out / "thrust_direction.json", result)
    write_csv(out / "thrust_direction.csv", list(rows[0]), [list(r.values()) for r in rows])
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    x = np.arange(len(summary))
    ax.bar(x - 0.2, [v["predicted_sigma_a1"] for v in summary.values()], 0.4, label="predicted (full model)")
    ax.bar(x + 0.2, [v["inferred_sigma_a1"] for v in summary.values()], 0.4, label="inferred (linearised, brahe)")
    ax.set_xticks(x, [k.replace("; ", "\n") for k in summary], fontsize=7)
    ax.set_ylabel("sigma(a1), um/s^2")
    ax.set_title(f"{sc.name}: thrust direction on a {args.coast_h:g} h coast", fontsize=9)
    ax.legend(fontsize=8)
    save_figure(fig, out / "thrust_direction.png")
    for k, v in summary.items():
        print(f"{k:45s} predicted {v['predicted_sigma_a1']:.4f} inferred {v['inferred_sigma_a1']:.4f} "
              f"(x{v['inferred_vs_along_track']:.2f} of along-track), rms error {v['error_rms']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
