"""``schedule --model full`` as a user runs it: the optimum against uniform and an
independent evaluation, the bound, the bad-input errors and the kernel announcement."""

import json

import numpy as np
import pytest

from inference.information.design import full_model
from oed.design.schedule import schedule
from oed.scenario import ScenarioError

ARC = {"maneuver.duration_h": 3.0, "maneuver.segments_h": [[0.0, 1.5]], "inference.gravity_degree": 8}


@pytest.fixture(scope="module")
def arc(make_scenario):
    return make_scenario("seed000-calibrated", name="calibrated-arc", **ARC)


@pytest.fixture(scope="module")
def arc_model(arc):
    return full_model(arc)


def test_full_schedule_beats_uniform_and_reports_an_honest_bound(arc, arc_model, tmp_path):
    res = schedule(arc, out=tmp_path, model=arc_model, multistart=1)
    assert res["model"] == "full" and res["success"]
    tau = np.asarray(res["measurement_times_s"])
    # independent re-evaluation of the returned design
    again = full_model(arc).sigma(tau)["a1"]
    assert res["sigma_optimized"]["a1"] == pytest.approx(again, rel=1e-9)
    assert res["criterion"]["value_optimized"] <= res["criterion"]["value_uniform"]
    assert res["lower_bound"] <= res["criterion"]["value_optimized"]
    assert "grid" in res["lower_bound_kind"]
    assert res["near_optimal"] == (res["improvement_percent"] < 2.0)
    assert res["message"].startswith("uniform is near-optimal" if res["near_optimal"] else "the optimised design")
    assert not res["constraints"]["violations"]
    assert np.min(np.diff(tau)) >= arc.measurements.min_spacing_s - 1e-6
    saved = json.loads((tmp_path / "result.json").read_text())
    assert saved["kernel"]["source"] == "scenario [inference]"
    assert (tmp_path / "schedule.png").stat().st_size > 10_000


def test_cli_announces_the_default_kernel(make_scenario, tmp_path, capsys):
    import tomli_w

    from oed.cli import main

    sc = make_scenario("seed000-example", name="default-kernel-arc", **dict(ARC, **{"measurements.interval_min": 20.0}))
    path = tmp_path / "arc.toml"
    path.write_bytes(tomli_w.dumps(sc.raw).encode())
    code = main(["schedule", str(path), "--model", "full", "--multistart", "0", "--no-figures", "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert code == 0
    assert "seed 000's Table 3 kernel" in err and "calibrate" in err
    res = json.loads((tmp_path / "o" / "result.json").read_text())
    assert res["kernel"]["source"].startswith("seed 000 Table 3")
    assert "uniform" in out and "multistart spread" in out


def test_direction_needs_the_full_model(arc, tmp_path, capsys):
    from oed.cli import main

    assert main(["schedule", "seed000-calibrated", "--direction", "--out", str(tmp_path)]) == 2
    assert "--direction: thrust-direction design needs the full-dynamics model (--model full)" in capsys.readouterr().err
    with pytest.raises(ScenarioError, match="full-dynamics model"):
        schedule(arc, optimize_direction=True)


@pytest.mark.parametrize("overrides,match", [
    ({"maneuver.segments_h": [[0.0, 2.95]]}, r"the scenario.s schedule cannot separate drag \(posterior sigma 9\d %"),
    # refused when the scenario loads (the full model refuses a designed segment as short: test below)
    ({"maneuver.segments_h": [[0.5, 0.51]]}, r"maneuver\.segments_h\[0\]: a 36 s firing is shorter than the integration"),
])
def test_bad_designs_are_named(make_scenario, overrides, match):
    with pytest.raises((ScenarioError, ValueError), match=match):
        sc = make_scenario("seed000-calibrated", name="bad", **dict(ARC, **overrides))
        schedule(sc, model=full_model(sc), multistart=0)


def test_short_minimum_segment_is_refused(make_scenario, arc_model, arc):
    sc = make_scenario(arc, **{"design.optimize": "segments", "design.min_segment_h": 0.01})
    with pytest.raises(ScenarioError, match="design.min_segment_h: 0.01 h is shorter than the full model's integration step"):
        schedule(sc, model=arc_model, multistart=0)


def test_segment_timing_on_another_orbit(make_scenario, builtin):
    """Joint times + segment timing on seed 001's 425 km orbit with the calibrated kernel:
    feasible, no worse than the scenario's plan, and re-evaluated independently."""
    sc = make_scenario("single-segment", name="both-425km", **{
        "maneuver.duration_h": 4.0, "maneuver.segments_h": [[0.5, 2.0]], "maneuver.true_acceleration_um_s2": [10.0],
        "measurements.count": 25, "design.optimize": "both", "design.min_segment_h": 0.5,
        "design.min_coast_h": 1.0, "inference.gravity_degree": 8},
        inference=dict(builtin("seed000-calibrated").raw["inference"], gravity_degree=8))
    res = schedule(sc, model=full_model(sc), multistart=0)
    assert res["success"] and not res["constraints"]["violations"], res["solver_status"]
    seg = np.asarray(res["segments_h"]) * 3600.0
    assert seg[0, 1] - seg[0, 0] >= 0.5 * 3600 - 1e-6 and seg[0, 1] <= 3.0 * 3600 + 1e-6
    assert res["criterion"]["value_optimized"] <= res["criterion"]["value_uniform"]
    again = full_model(sc).sigma(res["measurement_times_s"], seg)["a1"]
    assert res["sigma_optimized"]["a1"] == pytest.approx(again, rel=1e-9)
