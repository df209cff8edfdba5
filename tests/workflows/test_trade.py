"""Trade studies with the analytic model: the varied scenario is re-validated and the
fitted power law matches a closed-form scaling."""

import json

import numpy as np
import pytest

from inference.workflows.trade import fit_power_law, trade, vary_scenario
from oed.cli import main
from oed.scenario import ScenarioError


def test_sigma_scales_with_measurement_sigma_exactly_without_prior(tmp_path, make_scenario):
    # with no prior the posterior sigma is proportional to the measurement sigma: k = 1
    sc = make_scenario("single-segment", prior=None)
    res = trade(sc, "measurements.sigma_m=1,3,10,30", out=tmp_path, progress=False)
    assert res["power_law"]["sigma_uniform"]["a1"]["exponent"] == pytest.approx(1.0, abs=1e-9)
    data = json.loads((tmp_path / "trade.json").read_text())
    assert data["key"] == "measurements.sigma_m"
    assert (tmp_path / "trade.png").exists() and (tmp_path / "trade.csv").read_text().count("\n") == 5
    header, *rows = [line.split(",") for line in (tmp_path / "trade.csv").read_text().splitlines()]
    assert header == ["measurements.sigma_m", "sigma_uniform_drag", "sigma_uniform_a1"]
    for row, point in zip(rows, data["points"]):  # the CSV holds the JSON's numbers exactly
        assert [float(x) for x in row] == [point["value"], point["sigma_uniform"]["drag"], point["sigma_uniform"]["a1"]]


def test_count_scaling_and_derived_keys(single_segment, seed000):
    assert vary_scenario(single_segment, "maneuver.duration_h", 20.0).maneuver.segments_h == ((0.0, 10.0),)
    three = vary_scenario(single_segment, "maneuver.segments", 3)
    assert three.maneuver.n_segments == 3 and three.maneuver.segments_h[-1][1] == 5.0
    assert vary_scenario(single_segment, "measurements.interval_min", 15).measurement_count == 41
    with pytest.raises(ScenarioError, match="measurements.count"):
        vary_scenario(single_segment, "measurements.count", 500)  # 500 x 5 min > 10 h
    with pytest.raises(ScenarioError, match="Keplerian"):
        vary_scenario(seed000, "orbit.altitude_km", 400)


def test_power_law_fit():
    x = np.array([1.0, 2, 4, 8])
    fit = fit_power_law(x, 3 * x**-0.8)
    assert fit["exponent"] == pytest.approx(-0.8) and fit["coefficient"] == pytest.approx(3.0)


def test_trade_cli(tmp_path, capsys):
    assert main(["trade", "seed000-example", "--vary", "measurements.count=25,50,100", "--out", str(tmp_path)]) == 0
    assert "sigma ~ x^" in capsys.readouterr().out
    assert main(["trade", "seed000-example", "--vary", "measurements.count", "--out", str(tmp_path)]) == 2


def test_trade_with_linearized_inference_on_brahe_data(tmp_path, make_scenario):
    """--infer --method linearized: the sigma at each point is the full (GP) inference's
    on brahe data, flat in the true thrust (seed 000 Fig. 11), and well above the analytic
    sigma without modelling error (the GP sets it)."""
    sc = make_scenario("seed000-example", **{"maneuver.duration_h": 4.0, "maneuver.segments_h": [[0.0, 2.0]]})
    res = trade(sc, "maneuver.true_acceleration_um_s2=10,30", out=tmp_path, progress=False, infer=True,
                method="linearized", parameters=["a1"])
    s = [p["sigma_inferred"]["a1"] for p in res["points"]]
    assert res["inference_method"] == "linearized"
    assert s[1] == pytest.approx(s[0], rel=0.03)
    assert all(si > 3 * p["sigma_uniform"]["a1"] for si, p in zip(s, res["points"]))
    assert abs(res["power_law"]["sigma_inferred"]["a1"]["exponent"]) < 0.05
    with pytest.raises(ValueError, match="method"):
        trade(sc, "maneuver.true_acceleration_um_s2=10,20", out=tmp_path, progress=False, infer=True, method="mcmc")


def test_trade_with_the_full_model(tmp_path, make_scenario, short_arc, builtin):
    """--model full: each point's sigma is full_model(point).sigma at the point's uniform
    times (evaluated here independently on the varied scenario), and the fitted law falls
    with the arc length as the information grows."""
    from inference.information.design import full_model

    sc = make_scenario(short_arc, inference=builtin("seed000-calibrated").raw["inference"])  # calibrated kernel
    res = trade(sc, "maneuver.duration_h=2,3,4", out=tmp_path, progress=False, model="full", parameters=["a1"])
    point = vary_scenario(sc, "maneuver.duration_h", 4.0)
    assert point.maneuver.segments_h == ((0.0, 2.0),)
    ref = full_model(point).sigma(point.uniform_times_s())["a1"]
    assert res["points"][2]["sigma_full"]["a1"] == pytest.approx(ref, rel=1e-12)
    # the shorter arcs use the longest arc's model (SHARED_MODEL_KEYS): second order only
    short = vary_scenario(sc, "maneuver.duration_h", 2.0)
    own = full_model(short).sigma(short.uniform_times_s())["a1"]
    assert res["points"][0]["sigma_full"]["a1"] == pytest.approx(own, rel=1e-4)   # 2e-6 measured
    assert res["points"][0]["sigma_full"]["a1"] != pytest.approx(own, rel=1e-12)
    s = [p["sigma_full"]["a1"] for p in res["points"]]
    assert s[0] > s[1] > s[2]
    fit = res["power_law"]["sigma_full"]["a1"]
    assert fit == fit_power_law([2, 3, 4], s) and -3.0 < fit["exponent"] < -0.3 and fit["r2"] > 0.95
    # the modelling error in R: on the longest arc (not prior-limited) the full model's sigma
    # is well above the analytic white-noise one, and its law flatter
    assert res["points"][2]["sigma_full"]["a1"] > 1.5 * res["points"][2]["sigma_uniform"]["a1"]
    assert fit["exponent"] > res["power_law"]["sigma_uniform"]["a1"]["exponent"] + 0.3
    data = json.loads((tmp_path / "trade.json").read_text())
    assert data["model"] == "full" and "sigma_full" in data["timings_s"] and data["kernel"]["bands"] == 4
    assert "sigma_full_a1" in (tmp_path / "trade.csv").read_text().splitlines()[0]
