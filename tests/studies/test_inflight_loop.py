"""studies/inflight_loop.py: one truth flown both ways on a short campaign (seed 000's kernels,
no calibration), and the summary's figures against a NumPy re-derivation."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

STUDIES = Path(__file__).resolve().parents[2] / "studies"
_spec = importlib.util.spec_from_file_location("inflight_loop", STUDIES / "inflight_loop.py")
loop = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(loop)


@pytest.fixture(scope="module")
def flown(make_scenario):
    from inference.truth.simulate import simulate_truth

    base = make_scenario("seed000-example", name="loop-24h", **{
        "maneuver.duration_h": 24.0, "maneuver.segments_h": [[1.0, 5.0], [13.0, 17.0]],
        "maneuver.true_acceleration_um_s2": [24.0, 26.0], "measurements.interval_min": 20.0,
        "measurements.min_spacing_min": None})
    inf, tsc = loop.truth_scenarios(base, raan_deg=200.0, thrust_scale=0.8)
    truth = simulate_truth(tsc, seed=3)
    downlinks = np.array([12.0, 24.0]) * 3600.0
    runs = {s: loop.fly(inf, truth, s, downlinks, target=0.5) for s in loop.STRATEGIES}
    return inf, tsc, truth, runs


def test_the_truth_flies_the_scaled_thrusts_on_the_moved_orbit(flown):
    inf, tsc, truth, _ = flown
    assert inf.orbit.raan_deg == tsc.orbit.raan_deg == 200.0
    np.testing.assert_allclose(truth.accelerations_um_s2, [19.2, 20.8])
    assert np.allclose(np.diff(truth.times_s), 60.0)  # every minute: any plan's fixes exist


def test_each_strategy_downlinks_and_replans(flown):
    inf, _, truth, runs = flown
    fixed, replanned = runs["fixed"], runs["replanned"]
    assert [d["downlink_h"] for d in fixed] == [12.0, 24.0]
    assert "replan" in replanned[0] and "replan" not in fixed[0] and "replan" not in replanned[-1]
    first = fixed[0]["thrusts"]
    assert first["a1"]["flown"] and not first["a2"]["flown"]
    for run in runs.values():
        for name, v in run[-1]["thrusts"].items():
            assert abs(v["mean"] - v["true"]) < 3 * v["sigma"], (name, v)
    # the fixed plan's last update predicts its own final sigma exactly
    last = fixed[-1]["thrusts"]
    assert all(abs(v["predicted_final"] / v["sigma"] - 1) < 1e-6 for v in last.values())


def test_summary_against_a_numpy_rederivation(flown):
    *_, runs = flown
    results = [runs, runs]
    s = loop.summarize(results, target=0.5)
    for strat in loop.STRATEGIES:
        run = runs[strat]
        final = run[-1]["thrusts"]
        ratio0 = np.mean([run[0]["thrusts"][n]["predicted_final"] / final[n]["sigma"] for n in final])
        got = s["strategies"][strat]["predicted_over_realised_final_sigma"]["12 h"]
        assert abs(got - ratio0) < 1e-12
        z = [v["z"] for d in run for v in d["thrusts"].values() if v["flown"]] * 2
        assert abs(s["strategies"][strat]["normalized_errors"]["std"] - np.std(z, ddof=1)) < 1e-9


def test_a_shard_outside_the_draws_is_refused(tmp_path, capsys):
    """--first names the shard's first truth: an index at or past --truths is a usage error."""
    with pytest.raises(SystemExit) as err:
        loop.main(["--truths", "4", "--first", "4", "--out", str(tmp_path)])
    assert err.value.code == 2
    assert "--first: expected an index in [0, 3]" in capsys.readouterr().err
