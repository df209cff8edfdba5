"""Mission constraints of the designer: blackouts, segment timing (alone and joint),
criteria, and the ``schedule`` command's outputs."""

import json

import numpy as np
import pytest

from oed.cli import main
from oed.design.local import optimize_design, solve_local
from oed.design.problem import design_problem
from oed.design.relaxation import relax
from oed.scenario import ScenarioError

# seed 001's single-segment orbit on a 6 h arc with 20 measurements (sigma 10 m)
SMALL = {"maneuver.duration_h": 6.0, "maneuver.segments_h": [[0.0, 3.0]], "maneuver.true_acceleration_um_s2": None,
         "measurements.count": 20, "measurements.sigma_m": 10.0,
         "prior": {"position_sigma_m": 10.0, "velocity_sigma_m_s": 0.3, "acceleration_sigma_um_s2": 8.0}}


@pytest.fixture(scope="module")
def small(make_scenario):
    """``small(table={key: value, ...}, ...)``: the small design problem with keys of the
    given tables set."""

    def build(**tables):
        keys = {f"{table}.{key}": value for table, values in tables.items() for key, value in values.items()}
        return make_scenario("single-segment", name="small", **{**SMALL, **keys})

    return build


def test_blackout_windows_are_respected(small):
    sc = small(measurements={"blackout_h": [[1.0, 2.0], [4.5, 5.5]]})
    pr = design_problem(sc)
    res = optimize_design(pr, multistart=1)
    tau_h = res.tau_s / 3600
    assert not np.any((tau_h > 1.0 + 1e-9) & (tau_h < 2.0 - 1e-9))
    assert not np.any((tau_h > 4.5 + 1e-9) & (tau_h < 5.5 - 1e-9))
    assert np.diff(res.tau_s).min() >= 300 - 1e-6
    assert res.success and res.gap is not None and res.gap < 0.02
    # a blackout can only cost information: the design is no better than without it
    free = optimize_design(design_problem(small()), multistart=1)
    assert free.value <= res.value * (1 + 1e-9)


def test_relaxation_bound_is_below_every_local_design(small):
    pr = design_problem(small())
    rel = relax(pr)
    assert rel.success
    rng = np.random.default_rng(3)
    for _ in range(5):
        tau = np.sort(rng.uniform(0, pr.T_s, pr.m))
        loc = solve_local(pr, "measurements", tau)
        assert loc.value >= rel.bound * (1 - 1e-9)


def test_segment_timing_respects_constraints_and_helps(small):
    sc = small(maneuver={"segments_h": [[0.0, 1.5], [2.0, 3.5]]},
               design={"optimize": "segments", "min_segment_h": 0.5, "firing_budget_h": 3.0, "min_coast_h": 1.0})
    pr = design_problem(sc)
    res = optimize_design(pr, mode="segments", multistart=2)
    seg = res.segments_s
    assert pr.segment_violations(seg) == []
    assert np.all(seg[:, 1] - seg[:, 0] >= 0.5 * 3600 - 1e-6)
    assert np.sum(seg[:, 1] - seg[:, 0]) <= 3.0 * 3600 + 1e-6
    assert seg[-1, 1] <= (6.0 - 1.0) * 3600 + 1e-6
    assert seg[1, 0] >= seg[0, 1] - 1e-6
    assert res.value <= res.value_uniform * (1 + 1e-9)
    assert res.lower_bound is None  # not convex: no bound claimed


def test_joint_optimisation_beats_measurements_only(small):
    sc = small(design={"min_segment_h": 0.5, "firing_budget_h": 3.0, "min_coast_h": 1.0})
    pr = design_problem(sc)
    times_only = optimize_design(pr, mode="measurements", multistart=1)
    joint = optimize_design(pr, mode="both", multistart=1)
    assert pr.segment_violations(joint.segments_s) == [] and pr.time_violations(joint.tau_s) == []
    assert joint.value <= times_only.value * (1 + 1e-6)
    assert joint.lower_bound is not None and joint.lower_bound <= joint.value


@pytest.mark.parametrize("criterion,params", [("D", None), ("variance", ["drag"]), ("A", ["a1", "drag"])])
def test_other_criteria(criterion, params, small):
    pr = design_problem(small(), criterion=criterion, parameters=params)
    res = optimize_design(pr, multistart=1)
    assert res.success
    assert res.value < res.value_uniform
    assert res.gap is not None and 0 <= res.gap < 0.02


def test_bad_design_inputs(small):
    with pytest.raises(ScenarioError, match="criterion"):
        design_problem(small(), criterion="E")
    with pytest.raises(ScenarioError, match="unknown a9"):
        design_problem(small(), parameters=["a9"])
    with pytest.raises(ScenarioError, match="exactly one parameter"):
        design_problem(small(), criterion="variance", parameters=["a1", "drag"])
    with pytest.raises(ScenarioError, match="cannot hold"):
        design_problem(small(maneuver={"segments_h": [[0.0, 1.0], [1.5, 2.5]]},
                             design={"optimize": "both", "min_segment_h": 2.0}))
    with pytest.raises(ScenarioError, match=r"^maneuver.thrust_pitch_deg / thrust_yaw_deg: the CW \(seed 001\) "
                                            r"linear model is along-track only, .*pitch \[0\] deg and yaw \[10\] deg; "
                                            r"the full-dynamics model \(--model full\)"):
        design_problem(small(maneuver={"thrust_yaw_deg": [10.0]}))


def test_schedule_command_writes_results(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["schedule", "single-segment", "--multistart", "1", "--out", str(out)])
    assert code == 0
    res = json.loads((out / "result.json").read_text())
    for key in ("measurement_times_s", "segments_h", "parameters", "sigma_uniform", "sigma_optimized",
                "criterion", "lower_bound", "solver_status", "wall_time_s"):
        assert key in res
    assert len(res["measurement_times_s"]) == 50
    assert res["sigma_optimized"]["a1"] < res["sigma_uniform"]["a1"]
    assert (out / "pseudoinverse.png").stat().st_size > 10_000
    assert (out / "information_gain.png").stat().st_size > 10_000
    assert "a1" in capsys.readouterr().out
