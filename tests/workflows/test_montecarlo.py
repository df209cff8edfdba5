"""Monte Carlo calibration study on brahe data: a tiny run end to end, its resume, and the
normalised-error summary against closed-form normal coverage."""

import json

import numpy as np
import pytest

from inference.workflows.montecarlo import (
    draw_samples,
    montecarlo,
    summarize_normalized_errors,
)


def test_summary_of_standard_normal_errors():
    z = np.random.default_rng(0).standard_normal(20000)
    s = summarize_normalized_errors(z)
    assert abs(s["mean"]) < 0.03 and abs(s["std"] - 1) < 0.02
    for k, expected in ((1, 0.6827), (2, 0.9545), (3, 0.9973)):
        assert abs(s["coverage"][f"{k}sigma"] - expected) < 0.01
    assert s["ks_p_value"] > 0.01
    # 95 % intervals: mean +- 1.96 s / sqrt(n); std by chi^2(n-1), ~ s (1 +- 1.96 / sqrt(2 (n - 1))) for large n
    np.testing.assert_allclose(s["mean_interval_95"], s["mean"] + np.array([-1, 1]) * 1.959964 * s["std"] / np.sqrt(2e4))
    np.testing.assert_allclose(s["std_interval_95"], s["std"] * (1 + np.array([-1, 1]) * 1.959964 / np.sqrt(2 * 19999)),
                               rtol=2e-4)
    small = summarize_normalized_errors(z[:5])  # n = 5: chi^2(4) 2.5/97.5 % points 0.4844, 11.1433
    np.testing.assert_allclose(small["std_interval_95"], small["std"] * np.sqrt(4 / np.array([11.1433, 0.4844])),
                               rtol=1e-4)


def test_draws_follow_seed000_design():
    fixed = draw_samples(400, "fixed", seed=1)
    T = np.array([s["duration_h"] for s in fixed])
    a = np.array([s["thrust_um_s2"] for s in fixed])
    assert 2 <= T.min() and T.max() <= 16 and 0 <= a.min() and a.max() <= 40
    assert all(s["raan_deg"] is None for s in fixed)
    raan = np.array([s["raan_deg"] for s in draw_samples(400, "raan", seed=1)])
    assert 0 <= raan.min() and raan.max() < 360 and raan.std() > 80
    with pytest.raises(ValueError, match="variant"):
        draw_samples(3, "inclination")


def test_tiny_study_runs_and_resumes(tmp_path):
    out = tmp_path / "mc"
    res = montecarlo("seed000-example", "raan", samples=2, out=out, ensemble_size=300, executor="serial",
                     progress=False, duration_h=(2.0, 3.0))
    assert res["summary"]["count"] == 2 and res["computed_now"] == 2 and not res["failed"]
    rows = [json.loads(p.read_text()) for p in sorted((out / "campaign" / "samples").glob("*.json"))]
    for r in rows:
        assert np.isfinite(r["normalized_error"]) and r["thrust_sigma_um_s2"] > 0
        # a 1-1.5 h firing at up to 40 um/s^2 is recovered to within a few um/s^2
        assert abs(r["thrust_mean_um_s2"] - r["true_thrust_um_s2"]) < 5 * r["thrust_sigma_um_s2"] + 0.5
    again = montecarlo("seed000-example", "raan", samples=2, out=out, ensemble_size=300, executor="serial",
                       progress=False, duration_h=(2.0, 3.0))
    assert again["computed_now"] == 0 and again["reused"] == 2
    assert (out / "normalized_errors.png").exists() and (out / "samples.csv").exists()
    header, *lines = [line.split(",") for line in (out / "samples.csv").read_text().splitlines()]
    assert header[:2] == ["id", "seed"] and len(lines) == 2
    for line, r in zip(lines, rows):  # one row per sample, the JSON's values (None as an empty cell)
        cells = dict(zip(header, line))
        assert cells["id"] == r["id"] and cells["raan_deg"] == repr(r["raan_deg"])
        assert float(cells["normalized_error"]) == r["normalized_error"] and int(cells["seed"]) == r["seed"]


def test_draws_are_prefix_stable():
    # a 100-sample study can be extended to 500 without recomputing the first 100
    assert draw_samples(100, "raan", seed=2) == draw_samples(500, "raan", seed=2)[:100]


def _short_arc():
    """seed000-calibrated cut to a 2 h arc (13 measurements every 10 min, thrust 0-1 h)."""
    import copy

    from oed.scenario import load_scenario, scenario_from_dict

    d = copy.deepcopy(load_scenario("seed000-calibrated").raw)
    d["maneuver"].update({"duration_h": 2.0, "segments_h": [[0.0, 1.0]]})
    return scenario_from_dict(d, source="short arc")


# a designed-looking schedule for the short arc: clustered at the ends, 5 min minimum spacing
SHORT_TIMES_S = [0.0, 300.0, 600.0, 900.0, 1500.0, 2400.0, 3600.0, 4500.0, 5400.0, 6000.0, 6600.0, 6900.0, 7200.0]


def test_montecarlo_of_a_designed_schedule(tmp_path):
    from inference.workflows.montecarlo import sample_scenario, scheduled_raw

    sc = _short_arc()
    sched = {"model": "full", "measurement_times_s": SHORT_TIMES_S, "segments_h": [[0.0, 1.2]],
             "thrust_pitch_deg": [0.0], "thrust_yaw_deg": [0.0], "uniform_times_s": list(sc.uniform_times_s())}
    res = montecarlo(sc, "raan", samples=3, out=tmp_path / "mc", executor="serial", method="linearized",
                     progress=False, schedule=sched)
    assert res["summary"]["count"] == 3 and not res["failed"] and res["schedule"]["measurements"] == 13
    draws = draw_samples(3, "raan")
    raw = scheduled_raw(sc, sched)
    rows = [json.loads((tmp_path / "mc" / "campaign" / "samples" / f"{i}.json").read_text()) for i in range(3)]
    for r, d in zip(rows, draws):
        # the scenario's duration and thrust, the drawn RAAN and noise seed, the schedule's times
        assert r["duration_h"] == 2.0 and r["true_thrust_um_s2"] == 25.0 and r["measurements"] == 13
        assert r["raan_deg"] == d["raan_deg"] and r["seed"] == d["seed"]
        s = sample_scenario(raw, {**d, "scheduled": True})
        np.testing.assert_array_equal(s.uniform_times_s(), SHORT_TIMES_S)
        np.testing.assert_allclose(s.maneuver.segments_s, [[0.0, 4320.0]])
        assert s.maneuver.true_acceleration_um_s2 == (25.0,) and s.orbit.raan_deg == d["raan_deg"]
        # 1.2 h at 25 um/s^2 over 13 fixes of 3.3 m: recovered to a few sigma (sigma ~ 1 um/s^2)
        assert 0 < r["thrust_sigma_um_s2"] < 5 and abs(r["normalized_error"]) < 5


@pytest.mark.parametrize("change, message", [
    ({"measurement_times_s": SHORT_TIMES_S[:-1]}, "expected 13 times"),
    ({"measurement_times_s": [2 * t for t in SHORT_TIMES_S]}, "7200"),
    ({"uniform_times_s": [0.0, 3600.0]}, "period of 1 h"),
    ({"segments_h": [[0.0, 0.5], [1.0, 1.5]]}, "segments_h"),
    ({"thrust_pitch_deg": [0.0, 10.0]}, "thrust_pitch_deg"),
    ({"measurement_times_s": SHORT_TIMES_S[:1] + [100.0] + SHORT_TIMES_S[2:]}, "min_spacing_min"),
])
def test_schedule_that_does_not_fit_the_scenario_is_refused(tmp_path, change, message):
    sc = _short_arc()
    sched = {"measurement_times_s": SHORT_TIMES_S, "segments_h": [[0.0, 1.0]], "uniform_times_s": [0.0, 7200.0],
             **change}
    with pytest.raises(ValueError, match=message):
        montecarlo(sc, "raan", samples=1, out=tmp_path / "mc", executor="serial", progress=False, schedule=sched)
    assert not (tmp_path / "mc" / "campaign").exists()  # refused before any sample ran


def test_cli_refuses_a_schedule_of_another_scenario(tmp_path, capsys):
    from oed.cli import main

    (tmp_path / "result.json").write_text(json.dumps({"measurement_times_s": SHORT_TIMES_S,
                                                      "segments_h": [[0.0, 1.0]]}))
    code = main(["montecarlo", "seed000-calibrated", "--schedule", str(tmp_path / "result.json"), "--samples", "1",
                 "--out", str(tmp_path / "o")])
    assert code == 2 and "expected 97 times" in capsys.readouterr().err


def test_default_method_follows_the_scenario_and_an_ensemble_size(tmp_path):
    """Without a method: the empirical covariance's default (linearised), unless an ensemble
    size is given, which names the ensemble (as in infer), so the size is not dropped."""
    import copy

    from conftest import synthetic_error_arcs
    from oed.scenario import scenario_from_dict

    d = copy.deepcopy(_short_arc().raw)
    d["inference"]["error_series"] = str(synthetic_error_arcs(3, hours=3.0).save(tmp_path / "arcs.npz"))
    sc = scenario_from_dict(d, source="short empirical arc")
    kw = dict(samples=1, executor="serial", progress=False, duration_h=(1.5, 2.0))  # inside the 3 h arcs
    lin = montecarlo(sc, "raan", out=tmp_path / "lin", **kw)
    ens = montecarlo(sc, "raan", out=tmp_path / "ens", ensemble_size=200, force=True, **kw)
    assert (lin["method"], ens["method"]) == ("linearized", "ensemble") and not lin["failed"] and not ens["failed"]


def test_a_worker_without_the_calibration_file_runs_on_the_shipped_series(tmp_path, monkeypatch):
    """A cluster's worker cannot read the driver's kernel cache: the error series travels with the
    task (``shipped_error_series``), is written once into the worker's cache, and the sample is
    the one computed from the driver's file."""
    import copy

    from conftest import synthetic_error_arcs
    from inference.workflows.montecarlo import draw_samples, run_sample, shipped_error_series
    from oed.scenario import scenario_from_dict

    monkeypatch.setenv("THRUST_OED_KERNEL_CACHE", str(tmp_path / "worker-cache"))
    d = copy.deepcopy(_short_arc().raw)
    d["inference"]["error_series"] = str(synthetic_error_arcs(3, hours=3.0).save(tmp_path / "arcs.npz"))
    sc = scenario_from_dict(d, source="short empirical arc")
    sample = {**draw_samples(1, "raan", duration_h=(1.5, 2.0))[0], "scenario_raw": sc.raw, "ensemble_size": 200,
              "method": "linearized"}
    here = run_sample(sample)
    shipped = shipped_error_series(sc)
    (tmp_path / "arcs.npz").rename(tmp_path / "driver-only.npz")  # the worker's view: no such file
    with pytest.raises(FileNotFoundError, match="error_series"):
        run_sample(sample)
    there = run_sample({**sample, **shipped})
    assert there["thrust_mean_um_s2"] == pytest.approx(here["thrust_mean_um_s2"], rel=1e-9)
    assert there["thrust_sigma_um_s2"] == pytest.approx(here["thrust_sigma_um_s2"], rel=1e-9)
    assert len(list((tmp_path / "worker-cache" / "shipped").glob("*.npz"))) == 1


def test_a_campaign_keeps_its_firings_and_pools_their_errors(tmp_path):
    """A campaign scenario's samples keep its firings and true thrusts (only the RAAN and the
    noise change), every firing's normalised error is recorded, and the summary pools them."""
    import copy

    from conftest import synthetic_error_arcs
    from oed.scenario import scenario_from_dict

    d = copy.deepcopy(_short_arc().raw)
    d["maneuver"].pop("segments_h")
    d["maneuver"].update({"duration_h": 2.5, "true_acceleration_um_s2": 30.0,
                          "campaign": {"first_start_h": 0.25, "period_h": 0.75, "length_h": 0.4, "count": 3}})
    d["measurements"].update({"interval_min": 5.0})
    d["inference"]["error_series"] = str(synthetic_error_arcs(3, hours=3.0).save(tmp_path / "arcs.npz"))
    sc = scenario_from_dict(d, source="short campaign")
    res = montecarlo(sc, "raan", samples=2, out=tmp_path / "mc", executor="serial", progress=False)
    assert not res["failed"] and res["pooled_firings"] == 3 and res["summary"]["count"] == 6
    rows = [json.loads(p.read_text()) for p in sorted((tmp_path / "mc" / "campaign" / "samples").glob("*.json"))]
    assert [len(r["normalized_errors"]) for r in rows] == [3, 3]
    assert rows[0]["raan_deg"] != rows[1]["raan_deg"] and all(r["duration_h"] == 2.5 for r in rows)
    z = [x for r in rows for x in r["normalized_errors"]]
    assert res["summary"]["mean"] == pytest.approx(np.mean(z)) and max(abs(x) for x in z) < 5.0
    assert rows[0]["normalized_errors"][0] == pytest.approx(rows[0]["normalized_error"])
