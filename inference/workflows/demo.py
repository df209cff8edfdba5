"""``thrust-oed demo``: the whole story on one built-in scenario.

1. optimise the measurement schedule (seed 001, Eq. 7) with its certified bound;
2. simulate brahe truth data at the uniform and at the optimised schedule;
3. infer the thrust on both with the ensemble Kalman update (seed 000, Algorithm 1);
4. print "predicted vs inferred, uniform vs optimised" beside the true thrust, and write
   the figures and ``report.md`` into the output folder.
"""

from __future__ import annotations

import time
from pathlib import Path

from oed.parameters import is_thrust, thrust_index
from oed.results import output_dir, plain, write_json
from oed.scenario import load_scenario

__all__ = ["demo"]


def demo(scenario="single-segment", out="out/demo", ensemble_size: int = 1000, seed: int = 0,
         force: bool = False) -> dict:
    """Optimise, simulate, infer and compare on one scenario (module docstring); writes
    ``schedule/``, ``verify/``, ``report.md`` and ``demo.json`` into ``out``.

    Args:
        scenario: scenario or built-in name.
        out: output folder.
        ensemble_size: members of each ensemble update (>= 2).
        seed: seed of the ensembles.
        force: run ensembles below their size floor
            (:func:`inference.estimation.settings.check_ensemble_size`).

    Returns:
        dict with the verify rows (sigmas and means, um/s^2), the true accelerations and
        the verdict of each schedule's inference.
    """
    from inference.workflows.headline import verify_headline
    from inference.workflows.verify import check_verify_ensemble, format_verify, start_uniform_truth, verify
    from oed.design.schedule import format_table, schedule

    t0 = time.perf_counter()
    if not (isinstance(ensemble_size, int) and ensemble_size >= 2):
        raise ValueError(f"ensemble_size: expected an integer >= 2, got {plain(ensemble_size)}")
    sc = load_scenario(scenario)
    check_verify_ensemble(sc, ensemble_size, force)  # before the schedule is optimised
    d = output_dir(out)
    # the ensemble's one compiled library (on a cold cache) builds on the second core while the
    # schedule is optimised and the truth simulated; the forward models wait for it
    from inference.dynamics.propagator import start_forward_compile

    start_forward_compile(sc.inference.gravity_degree)
    uniform_truth = start_uniform_truth(sc)  # on the core the schedule's solve leaves idle
    print(f"[1/3] optimising the measurement schedule of {sc.name} ...", flush=True)
    sched = schedule(sc, out=d / "schedule")
    print(format_table(sched), flush=True)
    print(f"[2/3] simulating brahe truth data and [3/3] inferring with {ensemble_size} members "
          "for both schedules ...", flush=True)
    ver = verify(sc, schedule_result=sched, out=d / "verify", ensemble_size=ensemble_size, seed=seed, force=force,
                 truths={"uniform": uniform_truth})
    true = ver["true_acceleration_um_s2"]
    thrust = [p for p in ver["rows"] if is_thrust(p)]
    lines = [
        "| parameter | true | predicted sigma, uniform | inferred, uniform | predicted sigma, optimised | "
        "inferred, optimised |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for p in ["drag"] + thrust:
        r = ver["rows"][p]
        tv = ver["true_drag_um_s2"]["uniform"] if p == "drag" else true[thrust_index(p)]
        lines.append(
            f"| {p} | {tv:.3f} | {r['sigma_analytic_uniform']:.4f} | {r['mean_numerical_uniform']:.3f} +/- "
            f"{r['sigma_numerical_uniform']:.4f} | {r['sigma_analytic_optimized']:.4f} | "
            f"{r['mean_numerical_optimized']:.3f} +/- {r['sigma_numerical_optimized']:.4f} |"
        )
    table = "\n".join(lines)
    wall = time.perf_counter() - t0
    report = f"""# thrust-oed demo: {sc.name}

Accelerations in um/s^2. "Predicted" is the analytic posterior sigma of seed 001 (Eq. 6)
for the schedule; "inferred" is the ensemble Kalman update ({ensemble_size} members, seed 000
Algorithm 1) on brahe truth data (JGM-3 70x70, NRLMSISE-00, SRP, Sun, Moon) measured at that
schedule, with the Gaussian prior of seed 001 Eq. 8.

{table}

Optimising the measurement times cut the predicted sigma of the minimised quantity
({sched['criterion']['name']} of {', '.join(sched['criterion']['parameters'])}) from
{sched['criterion']['value_uniform']:.5g} to {sched['criterion']['value_optimized']:.5g}
(certified lower bound {sched['lower_bound']:.5g}, gap {100 * sched['gap']:.2f} %).

![schedule](schedule/pseudoinverse.png)

![information gain](schedule/information_gain.png)

![analytic vs numerical pseudoinverse](verify/pseudoinverse_check.png)

Wall time {wall:.1f} s.
"""
    (d / "report.md").write_text(report)
    result = {"scenario": sc.name, "schedule": "schedule/result.json", "verify": "verify/verify.json",
              "rows": ver["rows"], "true_acceleration_um_s2": true, "true_drag_um_s2": ver["true_drag_um_s2"],
              "verdict": ver["verdict"], "wall_time_s": wall}
    write_json(d / "demo.json", result)
    print("\npredicted vs inferred, uniform vs optimised [um/s^2]")
    print(format_verify(ver))
    print("\n".join(verify_headline(sc, ver)))
    print(f"true thrust {', '.join(f'{x:.3f}' for x in true)} um/s^2; true average drag "
          f"{ver['true_drag_um_s2']['uniform']:.3f} um/s^2")
    print(f"\nwrote {Path(d) / 'report.md'} ({wall:.1f} s)")
    return result
