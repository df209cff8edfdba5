"""``[inference] kernel = "auto"``: the same kernel as an explicit ``thrust-oed calibrate
--error full`` run, read back from the cache the second time (no recompute), recalibrated when
an input of the calibration changes, refused where it is unresolved, and recorded in
``posterior.json``."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import tomli_w

from inference.workflows import auto_kernel
from oed.cli import main
from oed.scenario import GP_KEYS, ScenarioError, load_scenario

AUTO = {"name": "auto-arc", "maneuver.duration_h": 3.0, "maneuver.segments_h": [[0.0, 1.5]],
        "inference.kernel": "auto"}


@pytest.fixture
def counted(monkeypatch, tmp_path):
    """The cache in ``tmp_path``; ``calls`` counts the calibrations actually run."""
    monkeypatch.setenv(auto_kernel.CACHE_ENV, str(tmp_path / "kernels"))
    calls = []
    real = auto_kernel.calibrate_gp

    def counting(scenario, **kw):
        calls.append(scenario.orbit.semi_major_axis_m)
        return real(scenario, **kw)

    monkeypatch.setattr(auto_kernel, "calibrate_gp", counting)
    return calls


def test_auto_is_the_explicit_calibration_and_is_cached(make_scenario, counted, tmp_path, capsys):
    sc = make_scenario(**AUTO)
    path = tmp_path / "auto.toml"
    path.write_text(tomli_w.dumps(sc.raw))
    assert main(["calibrate", str(path), "--error", "full", "--arcs", "4", "--slow-drag-hours", "8",
                 "--scenario-kernel", "fitted", "--out", str(tmp_path / "cal")]) == 0
    explicit = load_scenario(tmp_path / "cal" / "scenario_calibrated.toml")
    assert explicit.inference.kernel == "explicit"
    resolved, rec = auto_kernel.resolve_kernel(sc)
    assert counted == [sc.orbit.semi_major_axis_m] and rec["kernel"] == "auto" and rec["cached"] is False
    for k in GP_KEYS + ("gravity_degree",):
        assert getattr(resolved.inference, k) == getattr(explicit.inference, k), k
    bands = resolved.inference.gp_bands  # the fitted shapes of the 0-3 cpr bands, then the slow drag band
    assert resolved.inference.kernel == "explicit" and len(bands) >= 5 and bands[-1][:2] == (0.0, 28800.0)
    assert {round(b[0] % 1, 3) for b in bands} <= {0.0, 0.125, 0.375, 0.625, 0.875}
    assert resolved.inference.gp_kernel == ("deq", "deq", "deq")
    assert resolved.orbit == sc.orbit and resolved.maneuver == sc.maneuver and resolved.name == sc.name
    # the second time: read from the cache, no calibration
    again, rec2 = auto_kernel.resolve_kernel(sc)
    assert counted == [sc.orbit.semi_major_axis_m] and rec2["cached"] is True and rec2["hash"] == rec["hash"]
    assert again.inference == resolved.inference
    assert (tmp_path / "kernels" / f"{rec['hash']}.toml").is_file()
    assert "read from the cache" in auto_kernel.describe_kernel(rec2) and rec["hash"] in auto_kernel.describe_kernel(rec2)
    # an estimator setting is no input of the calibration (the same key) and survives the resolution
    tweaked = sc.replace(inference=dataclasses.replace(sc.inference, ensemble_size=64))
    out, rec3 = auto_kernel.resolve_kernel(tweaked)
    assert rec3["cached"] and out.inference.ensemble_size == 64 and out.inference.gp_bands == resolved.inference.gp_bands
    assert counted == [sc.orbit.semi_major_axis_m]


def test_calibrate_writes_the_empirical_covariance_by_default(make_scenario, counted, tmp_path, monkeypatch,
                                                              capsys):
    """``calibrate`` writes ``kernel = "empirical"`` (no fitted keys) and caches that covariance now, so
    the written scenario loads, resolves from the cache and infers; the fitted kernel's orbit and arc are in
    ``gp_kernel.json``.  A 3 h arc with windows shifted over 3 h (not a day) keeps the brahe work small."""
    from inference.truth.io import write_truth_outputs
    from inference.truth.simulate import simulate_truth
    from inference.workflows import calibrate as calibrate_module

    monkeypatch.setattr(calibrate_module, "ERROR_SHIFT_H", 1.0)
    sc = make_scenario(**{"name": "tiny-arc", "maneuver.duration_h": 3.0, "maneuver.segments_h": [[0.0, 1.5]]})
    path = tmp_path / "tiny.toml"
    path.write_text(tomli_w.dumps(sc.raw))
    assert main(["calibrate", str(path), "--error", "full", "--step", "10", "--out", str(tmp_path / "cal")]) == 0
    out = capsys.readouterr().out
    written = tmp_path / "cal" / "scenario_calibrated.toml"
    text = written.read_text()
    assert text.startswith("# thrust-oed calibrate: 'tiny-arc' with the empirical modelling-error covariance")
    cal = load_scenario(written)
    assert cal.name == "tiny-arc-calibrated" and cal.inference.kernel == "empirical"
    import tomllib

    assert not set(tomllib.loads(text)["inference"]) & set(GP_KEYS) and len(counted) == 1
    data = json.loads((tmp_path / "cal" / "gp_kernel.json").read_text())
    kernel = data["scenario_kernel"]
    assert kernel["kind"] == "empirical" and kernel["cached"] is False and kernel["hash"] in text
    assert data["fitted_on"]["scenario"] == "tiny-arc" and data["fitted_on"]["arc_h"] == [0.0, 3.0]
    assert "fitted kernel (fitted on the orbit of 'tiny-arc'" in out and 'kernel = "empirical"' in out
    # the written scenario resolves from the cache (no second calibration) and infers
    resolved, rec = auto_kernel.resolve_kernel(cal)
    assert rec["cached"] and rec["hash"] == kernel["hash"] and len(counted) == 1
    assert resolved.inference.error_series == kernel["error_series"]
    write_truth_outputs(simulate_truth(sc, seed=3), tmp_path / "sim")
    assert main(["infer", str(written), str(tmp_path / "sim" / "measurements.csv"), "--method", "linearized",
                 "--no-progress", "--out", str(tmp_path / "inf")]) == 0
    post = json.loads((tmp_path / "inf" / "posterior.json").read_text())
    assert post["extra"]["kernel"]["kernel"] == "empirical" and post["extra"]["kernel"]["cached"] is True
    assert len(counted) == 1 and abs(post["estimates"]["a1"]["mean"] - 25.0) < 3.0


def test_an_input_change_misses_the_cache(make_scenario, counted):
    base = make_scenario(**AUTO)
    h = auto_kernel.kernel_hash(base)
    # not read by the calibration: the same key
    for same in ({"measurements.sigma_m": 10.0}, {"truth.seed": 7}, {"inference.ensemble_size": 100},
                 {"maneuver.true_acceleration_um_s2": [5.0]}):
        assert auto_kernel.kernel_hash(make_scenario(**{**AUTO, **same})) == h, same
    # read by it: another key
    changed = [{"orbit.semi_major_axis_km": 6778.0}, {"orbit.epoch": "2023-06-21T00:00:00Z"},
               {"truth.f107": 200.0}, {"truth.kp": 5.0}, {"truth.srp": False}, {"spacecraft.cd": 2.2},
               {"inference.gravity_degree": 20}, {"maneuver.duration_h": 4.0}]
    keys = {auto_kernel.kernel_hash(make_scenario(**{**AUTO, **c})) for c in changed}
    assert h not in keys and len(keys) == len(changed)
    # a study's calibration option over the defaults is an input too; the default value is not a change
    assert auto_kernel.kernel_hash(base, {"mean_bins": "model"}) not in keys | {h}
    assert auto_kernel.kernel_hash(base, {"mean_bins": "skip"}) == h
    with pytest.raises(ValueError, match="calibration: expected options of calibrate_gp.*got mean_bin$"):
        auto_kernel.kernel_hash(base, {"mean_bin": "model"})
    low = make_scenario(**AUTO, **{"orbit.semi_major_axis_km": 6728.0})   # 350 km instead of ~411
    _, r1 = auto_kernel.resolve_kernel(base)
    r2 = auto_kernel.resolve_kernel(low)[1]
    assert len(counted) == 2 and not r2["cached"] and r2["hash"] != r1["hash"]
    assert auto_kernel.resolve_kernel(low)[1]["cached"] and len(counted) == 2


def test_empirical_keeps_the_error_arcs_and_recalibrates_without_them(make_scenario, counted, tmp_path):
    """``kernel = "empirical"``: the auto kernel's keys plus ``error_series``, an ``.npz`` of the four
    calibration arcs over the arc plus a day (so 3 h + 24 h), beside the cached kernel; its own hash;
    the arcs' windows are the modelling error the linearised fit uses; a lost file is recalibrated."""
    from inference.dynamics.linearization import Linearization
    from inference.noise.empirical import scenario_error_arcs

    sc = make_scenario(**{**AUTO, "inference.kernel": "empirical"})
    resolved, rec = auto_kernel.resolve_kernel(sc)
    assert rec["kernel"] == "empirical" and not rec["cached"] and len(counted) == 1
    assert rec["hash"] != auto_kernel.kernel_hash(make_scenario(**AUTO))
    npz = tmp_path / "kernels" / f"{rec['hash']}.npz"
    assert resolved.inference.error_series == str(npz) and npz.is_file()
    arcs = scenario_error_arcs(resolved)
    assert arcs.series_um_s2.shape == (4, 27 * 720 + 1, 3) and arcs.step_s == 5.0 and arcs.window_s == 3 * 3600.0
    assert arcs.raan_deg == tuple((sc.orbit.raan_deg + 90.0 * k) % 360.0 for k in range(4))
    assert 0.01 < float(np.sqrt(np.mean(arcs.series_um_s2**2))) < 100.0  # um/s^2 of model error, not zeros
    assert "kernel: empirical" in auto_kernel.describe_kernel(rec) and str(npz) in auto_kernel.describe_kernel(rec)
    lin = Linearization(resolved, resolved.uniform_times_s(), degree=4, compiled=False)
    S = lin.empirical_covariance()
    assert S.shape == (3 * lin.grid.n_steps,) * 2 and np.all(np.linalg.eigvalsh(S) > -1e-9 * np.trace(S))
    assert auto_kernel.resolve_kernel(sc)[1]["cached"] and len(counted) == 1
    npz.unlink()
    again, rec2 = auto_kernel.resolve_kernel(sc)
    assert not rec2["cached"] and len(counted) == 2 and npz.is_file() and rec2["hash"] == rec["hash"]


def test_auto_is_refused_with_gp_keys_and_unresolved(make_scenario):
    with pytest.raises(ScenarioError, match="kernel = 'auto'.*remove gp_scale_um_s2"):
        make_scenario(**AUTO, **{"inference.gp_scale_um_s2": [1.0, 1.0, 1.0]})
    with pytest.raises(ScenarioError, match="inference.kernel: expected one of explicit, auto, empirical, got 'fitted'"):
        make_scenario(**{"inference.kernel": "fitted"})
    from inference.noise.kernels import scenario_kernels

    with pytest.raises(ValueError, match="inference.kernel = 'auto' is not resolved"):
        scenario_kernels(make_scenario(**AUTO))
    import inference

    assert inference.resolve_kernel is auto_kernel.resolve_kernel  # the Python API's
    explicit = make_scenario(name="x")
    assert auto_kernel.resolve_kernel(explicit) == (explicit, {"kernel": "explicit",
                                                              "source": "seed 000 Table 3 (default)"})


def test_infer_records_the_kernel(make_scenario, counted, tmp_path, capsys):
    from inference.truth.io import write_truth_outputs
    from inference.truth.simulate import simulate_truth

    sc = make_scenario(**AUTO)
    path = tmp_path / "auto.toml"
    path.write_text(tomli_w.dumps(sc.raw))
    write_truth_outputs(simulate_truth(sc, seed=3), tmp_path / "sim")
    assert main(["infer", str(path), str(tmp_path / "sim" / "measurements.csv"), "--method", "linearized",
                 "--no-progress", "--out", str(tmp_path / "inf")]) == 0
    post = json.loads((tmp_path / "inf" / "posterior.json").read_text())
    rec = post["extra"]["kernel"]
    assert rec["kernel"] == "auto" and rec["cached"] is False and rec["hash"] == auto_kernel.kernel_hash(sc)
    assert rec["inference"]["gp_kernel"] == ["deq", "deq", "deq"] and rec["inference"]["gp_bands"][-1]["length_s"] == 28800.0
    err = capsys.readouterr().err
    assert "calibrating the modelling-error kernel on the orbit of 'auto-arc'" in err
    assert "kernel: auto, calibrated on this orbit (calibrated now in" in err and rec["hash"] in err
    assert len(counted) == 1 and abs(post["estimates"]["a1"]["mean"] - 25.0) < 1.0


def test_trade_resolves_every_point(make_scenario, counted):
    from inference.workflows.trade import trade

    sc = make_scenario(**AUTO)
    res = trade(sc, "measurements.sigma_m=1,3.3333333", model="full", progress=False)
    # the GPS noise is no input of the calibration: one kernel, calibrated once, one shared model
    assert len(counted) == 1 and [k["cached"] for k in res["kernels"]] == [False, True]
    assert len({k["hash"] for k in res["kernels"]}) == 1 and res["kernel"]["source"] == "scenario [inference]"
    s1, s3 = (p["sigma_full"]["a1"] for p in res["points"])
    assert 0 < s1 < s3


def test_a_long_arc_is_calibrated_on_one_chunk():
    """An arc over 30 h is calibrated on one 24 h chunk whose windows shift over up to four days,
    so the calibration's cost does not grow with the arc; seed 000's 16 h arc keeps its own."""
    from inference.noise.empirical import CHAIN_ARC_H, CHAIN_SHIFT_H

    seed = auto_kernel._calibration_settings(load_scenario("seed000-example"))
    assert (seed["hours"], seed["shift_hours"]) == (16.0, None)
    four = auto_kernel._calibration_settings(load_scenario("campaign-4day"))
    week = auto_kernel._calibration_settings(load_scenario("campaign-7day"))
    assert (four["hours"], four["shift_hours"]) == (CHAIN_ARC_H, 96.0) == (24.0, CHAIN_SHIFT_H)
    assert (week["hours"], week["shift_hours"]) == (24.0, 96.0)
    assert auto_kernel.kernel_inputs(load_scenario("campaign-4day"))["calibration"]["shift_hours"] == 96.0
    # the hours of brahe model error (the announced time's basis): the same for four days and a week
    emp = {"error_arcs": True}
    hours = [auto_kernel.calibration_hours(auto_kernel._calibration_settings(load_scenario(n), emp))
             for n in ("seed000-example", "campaign-4day", "campaign-7day")]
    assert hours == [16.0 + 4 * (16.0 + 24.0), 24.0 + 4 * (24.0 + 96.0), 24.0 + 4 * (24.0 + 96.0)]
