"""The discrepancy workflow on brahe data with effects hidden on purpose.

Truth: brahe, JGM-3 70x70, NRLMSISE-00 drag, SRP (A/m 0.025 m^2/kg) with conical eclipses;
the Sun and Moon are off in the "nothing hidden" data (the base model lacks them and the
Moon is detectable at its natural strength on long arcs, so it is itself a hidden effect
here: see the moon case).  Model: degree-30 gravity, constant drag, GP noise (seed 000
Table 3 kernels).  Arcs of 6 h (12 h for the Moon), thrust 25 um/s^2 over the first half,
measurements every 5 min, sigma 3.33 m.

Strengths: a 20 deg yaw and a firing that ends 20 min late bias the base model's thrust by
about 3 sigma (measured -3.07 and -3.16 sigma), and adding the named effect brings it
within 0.2 sigma.  SRP (+1 m^2/kg), the Moon and a measurement bias leave the thrust
within 0.5 sigma at every strength tried (SRP up to 6 m^2/kg, Moon x3, a (8, -6, 5) m bias:
their accelerations average out over a revolution or do not accelerate at all), so for
them the tests ask that the thrust stays unbiased and its error bar is not inflated.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import tomli_w

from inference.truth.simulate import simulate_truth
from inference.workflows.diagnose import DiagnosisSettings, diagnose, group_moves_thrust_alike
from inference.workflows.diagnose.statistics import holm, ljung_box

QUIET = {"sun": False, "moon": False}
CASES = {
    "srp": ({**QUIET, "extra_srp_area_to_mass_m2_kg": 1.0}, 6.0, "srp"),
    "moon": ({"sun": False}, 12.0, "third_body_moon"),
    "crosstrack": ({**QUIET, "thrust_yaw_deg": 20.0}, 6.0, "thrust_misalignment_crosstrack"),
    "timing": ({**QUIET, "thrust_end_offset_s": 1200.0}, 6.0, "thrust_timing_offset"),
    "bias": ({**QUIET, "measurement_bias_m": (8.0, -6.0, 5.0)}, 6.0, "measurement_bias"),
    "drift": ({**QUIET, "thrust_drift_frac": 0.3}, 6.0, "thrust_drift"),
}
THRUST_COUPLED = ("crosstrack", "timing")  # base-model thrust bias > 2 sigma


@pytest.fixture(scope="module")
def scen(make_scenario):
    """``scen(hours)``: seed 000's orbit, 25 um/s^2 over the first half, every 5 min (no
    minimum spacing), prior on the position only."""

    def build(hours=6.0):
        return make_scenario("seed000-example", name=f"diagnose-{hours:g}h", prior={"position_sigma_m": 10.0 / 3.0},
                             **{"maneuver.duration_h": hours, "maneuver.segments_h": [[0.0, hours / 2]],
                                "measurements.interval_min": 5.0, "measurements.min_spacing_min": None})

    return build


@pytest.fixture(scope="module")
def run(scen):
    """``run(key, include, hours, seed)``: the diagnosis of brahe data with ``include``
    hidden, computed once per key in this module."""
    cache: dict = {}

    def diagnosed(key, include, hours=6.0, seed=3):
        k = (key, hours, seed)
        if k not in cache:
            s = scen(hours)
            tr = simulate_truth(s, seed=seed, include=include)
            cache[k] = diagnose(s, tr.times_s, tr.measured_positions_m, true_thrust_um_s2=[25.0])
        return cache[k]

    return diagnosed


def test_holm_and_ljung_box():
    assert np.allclose(holm([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    rng = np.random.default_rng(0)
    assert ljung_box(rng.standard_normal(2000), 10)[1] > 0.01
    x = np.sin(np.arange(500) / 5.0)
    assert ljung_box(x, 10)[1] < 1e-10


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_no_false_alarm_on_data_with_nothing_hidden(seed, run):
    res, _ = run("null", QUIET, seed=seed)
    assert res["named_effects"] == [] and res["unexplained"] == []
    lo, hi = res["gap_bounds"]
    assert res["gap"][0] <= hi
    assert abs(res["thrust_before"]["a1"]["bias_over_sigma"]) < 3


@pytest.mark.parametrize("case", list(CASES))
def test_hidden_effect_is_named_and_gap_closes(case, run):
    include, hours, expected = CASES[case]
    res, _ = run(case, include, hours)
    found = set(res["named_effects"]) | {n for group in res["ambiguous"] for n in group}
    assert expected in found, res["named_effects"]
    assert res["named_effects"][0] == expected or any(expected in g for g in res["ambiguous"])
    lo, hi = res["gap_bounds"]
    assert res["gap"][-1] <= hi
    assert res["gap"][-1] <= res["gap"][0]
    assert len(res["candidates"][0]["candidates"]) == 11  # all but gravity_harmonics (GP on)


@pytest.mark.parametrize("case", THRUST_COUPLED)
def test_thrust_bias_that_matters_is_removed(case, run):
    """The hidden effect biases the base model's thrust by more than 2 sigma; with the
    named effect added the bias is below 1 sigma (and the report shows both)."""
    include, hours, _ = CASES[case]
    res, _ = run(case, include, hours)
    assert abs(res["thrust_before"]["a1"]["bias_over_sigma"]) > 2.0
    assert abs(res["thrust_after"]["a1"]["bias_over_sigma"]) < 1.0


@pytest.mark.parametrize("case", ["srp", "moon", "bias"])
def test_thrust_stays_unbiased_for_effects_that_do_not_push_along_track(case, run):
    include, hours, _ = CASES[case]
    res, _ = run(case, include, hours)
    b, a = res["thrust_before"]["a1"], res["thrust_after"]["a1"]
    assert abs(a["bias_over_sigma"]) < 1.0
    assert a["sigma_um_s2"] < 1.1 * b["sigma_um_s2"]


def test_estimates_are_physical(run):
    res, _ = run("crosstrack", CASES["crosstrack"][0])
    p = res["final_parameters"]["thrust_misalignment_crosstrack.yaw_deg"]
    assert abs(p["value"] - 20.0) < 3 * p["sigma"]
    res, _ = run("timing", CASES["timing"][0])
    p = res["final_parameters"]["thrust_timing_offset.end_shift_s"]
    assert abs(p["value"] - 1200.0) < 3 * p["sigma"] and p["sigma"] < 150.0
    res, _ = run("bias", CASES["bias"][0])
    for ax, true in zip("xyz", (8.0, -6.0, 5.0)):
        p = res["final_parameters"][f"measurement_bias.bias_{ax}_m"]
        assert abs(p["value"] - true) < 3 * p["sigma"]


def test_two_hidden_effects_are_both_named_and_thrust_bias_falls(run):
    res, _ = run("two", {**QUIET, "thrust_yaw_deg": 20.0, "measurement_bias_m": (8.0, -6.0, 5.0)})
    assert set(res["named_effects"]) == {"measurement_bias", "thrust_misalignment_crosstrack"}
    assert len(res["gap"]) == 3 and res["gap"][-1] <= res["gap_bounds"][1]
    before = abs(res["thrust_before"]["a1"]["bias_over_sigma"])
    after = abs(res["thrust_after"]["a1"]["bias_over_sigma"])
    assert after < before and after < 1.0


def test_command_writes_outputs(tmp_path, scen):
    from oed.cli import main
    from oed.measurements import write_measurements_csv

    s = scen(6.0)
    tr = simulate_truth(s, seed=5, include=CASES["bias"][0])
    csv = write_measurements_csv(tmp_path / "m.csv", tr.times_s, tr.measured_positions_m)
    toml = tmp_path / "s.toml"
    toml.write_text(tomli_w.dumps(s.raw))  # the same scenario as a TOML file
    rc = main(["diagnose", str(toml), str(csv), "--out", str(tmp_path / "out"), "--truth-thrust"])
    assert rc in (0, None)
    d = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    for key in ("named_effects", "gap", "candidates", "ambiguous", "thrust_before", "thrust_after"):
        assert key in d
    assert d["named_effects"][0] == "measurement_bias"
    assert "bias/sigma" in (tmp_path / "out" / "report.md").read_text()
    for fig in ("residuals.png", "periodogram.png", "gap.png"):
        assert (tmp_path / "out" / fig).stat().st_size > 1000


def test_bad_inputs(scen):
    s = scen(6.0)
    with pytest.raises(ValueError, match="positions_m"):
        diagnose(s, np.arange(20) * 300.0, np.zeros((19, 3)))
    with pytest.raises(ValueError, match="alpha"):
        DiagnosisSettings(alpha=2.0)
    with pytest.raises(ValueError, match=r"times_s: only 5 time\(s\); at least 10"):
        diagnose(s, np.arange(5) * 300.0, np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"times_s\[2\]: duplicate time: 300 s after 300 s"):
        diagnose(s, np.r_[0.0, 300.0, 300.0, np.arange(3, 20) * 300.0], np.zeros((20, 3)))
    with pytest.raises(ValueError, match="true_thrust_um_s2: expected 1 value"):
        diagnose(s, np.arange(20) * 300.0, np.full((20, 3), 7e6), true_thrust_um_s2=[25.0, 10.0])
    with pytest.raises(ValueError, match="max_steps"):
        DiagnosisSettings(max_steps=-1)


def test_effect_that_closes_no_gap_is_named_but_not_kept(run):
    """The Moon on a 12 h arc: the base gap is closed, the Moon is confirmed (named) but
    moves the thrust by less than its sigma, so the final model leaves it out and the
    reported thrust (and its sigma) are the base model's; what it would cost is reported."""
    include, hours, _ = CASES["moon"]
    res, _ = run("moon", include, hours)
    assert res["gap_details"][0]["closed"]
    cost = res["costs"]["third_body_moon"]
    assert not cost["closes_gap"] and not cost["moves_thrust"] and not cost["kept"]
    assert abs(cost["thrust"]["a1"]["change_over_sigma"]) < 1.0
    assert res["final_model"] == [] and res["not_kept"] == ["third_body_moon"]
    assert res["thrust_after"] == res["thrust_before"]
    assert res["status"] == "gap closed" and res["exit_status"] == 0


def test_keep_significant_keeps_it(scen):
    s = scen(12.0)
    tr = simulate_truth(s, seed=3, include=CASES["moon"][0])
    res, _ = diagnose(s, tr.times_s, tr.measured_positions_m, settings=DiagnosisSettings(keep_significant=True),
                      true_thrust_um_s2=[25.0])
    assert "third_body_moon" in res["final_model"] and res["costs"]["third_body_moon"]["kept"]
    assert res["thrust_after"]["a1"]["sigma_um_s2"] >= res["thrust_before"]["a1"]["sigma_um_s2"]


def test_open_gap_is_never_reported_closed(tmp_path, scen, capsys):
    """With the 20 deg yaw hidden and no addition allowed, the gap stays open: the CLI line,
    diagnosis.json and report.md say "gap NOT closed" with what is left, exit status 3."""
    from oed.cli import main
    from oed.measurements import write_measurements_csv

    s = scen(6.0)
    tr = simulate_truth(s, seed=3, include=CASES["crosstrack"][0])
    csv = write_measurements_csv(tmp_path / "m.csv", tr.times_s, tr.measured_positions_m)
    toml = tmp_path / "s.toml"
    toml.write_text(tomli_w.dumps(s.raw))
    rc = main(["diagnose", str(toml), str(csv), "--out", str(tmp_path / "out"), "--max-steps", "0"])
    assert rc == 3
    out = capsys.readouterr().out
    assert "gap NOT closed: chi^2/dof" in out and "min. detectable" in out
    d = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert d["status"] == "gap NOT closed" and not d["gap_closed"] and d["exit_status"] == 3
    assert any("above its bound" in x for x in d["left"])
    assert any(x.startswith("thrust_misalignment_crosstrack") for x in d["left"])
    md = (tmp_path / "out" / "report.md").read_text()
    assert "gap NOT closed" in md and "What the data could have seen" in md


def test_plan_from_a_schedule_output(tmp_path, scen, capsys):
    """``diagnose SCENARIO --plan --schedule result.json``: the table of the schedule's
    times, the same numbers as :func:`plan` on them (and not those of the uniform times)."""
    from inference.workflows.diagnose.plan import plan
    from oed.cli import main

    s = scen(6.0)
    m = s.measurement_count
    tau = np.sin(np.linspace(0.0, 0.5 * np.pi, m)) * s.maneuver.duration_s  # crowded late: 0 .. T
    (tmp_path / "result.json").write_text(json.dumps({"measurement_times_s": tau.tolist()}))
    toml = tmp_path / "s.toml"
    toml.write_text(tomli_w.dumps(s.raw))
    rc = main(["diagnose", str(toml), "--plan", "--schedule", str(tmp_path / "result.json"),
               "--out", str(tmp_path / "plan")])
    assert rc == 0 and "min. detectable" in capsys.readouterr().out
    p = json.loads((tmp_path / "plan" / "plan.json").read_text())
    ref = plan(s, tau)
    for a, b in zip(p["detectability"], ref["detectability"]):
        mds = [[-1.0 if x["mds"] is None else x["mds"] for x in e["parameters"]] for e in (a, b)]
        assert mds[0] == pytest.approx(mds[1], rel=1e-9)
    uniform = plan(s)
    yaw = [next(e for e in r["detectability"] if e["name"] == "thrust_misalignment_crosstrack")["parameters"][0]["mds"]
           for r in (ref, uniform)]
    assert yaw[0] != pytest.approx(yaw[1], rel=0.01)
    assert (tmp_path / "plan" / "plan.md").read_text().count("| thrust_misalignment_crosstrack |") == 1


@pytest.mark.slow
@pytest.mark.parametrize("kernel", ["seed000-example", "seed000-calibrated", "empirical"])
def test_seed_geometry_yaw_is_named_and_thrust_recovered(kernel):
    """Issue 12's case: seed 000's own geometry (16 h, every 10 min, 8 h firing at 25
    um/s^2) with the thrust yawed 20 deg: the cross-track misalignment is named with both
    kernels, and with the empirical covariance a new scenario gets (``"nrlmsise"`` drag), and
    the thrust magnitude comes back within 1 sigma."""
    from inference.workflows.auto_kernel import resolve_kernel
    from oed.scenario import GP_KEYS, load_scenario, scenario_from_dict

    if kernel == "empirical":
        raw = load_scenario("seed000-example").raw
        inf = {k: v for k, v in raw["inference"].items() if k not in GP_KEYS}
        s, _ = resolve_kernel(scenario_from_dict({**raw, "inference": {**inf, "kernel": "empirical",
                                                                      "drag_density": "nrlmsise"}}))
    else:
        s = load_scenario(kernel)
    tr = simulate_truth(s, seed=0, include={"thrust_yaw_deg": 20.0})
    res, _ = diagnose(s, tr.times_s, tr.measured_positions_m, true_thrust_um_s2=[25.0])
    assert "thrust_misalignment_crosstrack" in res["named_effects"]
    assert "thrust_misalignment_crosstrack" in res["final_model"]
    assert abs(res["thrust_after"]["a1"]["bias_over_sigma"]) < 1.0
    assert res["runtime_s"] < 120


def test_an_ambiguous_group_that_moves_the_thrust_alike_is_kept():
    """Two aliases that both move a1 up by more than its sigma: the base thrust is wrong
    whichever is true (kept); aliases that disagree, or a move within the sigma, are not."""
    def cost(*moves):
        return {"thrust": {f"a{k + 1}": {"change_over_sigma": m} for k, m in enumerate(moves)}}

    assert group_moves_thrust_alike([cost(12.0), cost(3.5)])
    assert group_moves_thrust_alike([cost(-2.0, 0.1), cost(-1.5, 4.0)])  # a1 down under both
    assert not group_moves_thrust_alike([cost(12.0), cost(-3.0)])  # they disagree
    assert not group_moves_thrust_alike([cost(12.0), cost(0.8)])  # one explanation leaves it
    assert group_moves_thrust_alike([cost(1.2)]) and not group_moves_thrust_alike([cost(0.9)])


def test_exclude_rules_an_alias_out(tmp_path, capsys):
    """``diagnose --plan --exclude mass_depletion`` on seed 000's example: the drift's alias on
    one 8 h firing (told apart only at 29x its MDS) is gone, so the drift gets another alias
    that separates at a few times its MDS, and one candidate fewer lowers the Holm threshold (a
    smaller MDS); a misspelt name is an error naming the option."""
    from oed.cli import main

    rows = {}
    for tag, extra in (("all", []), ("excl", ["--exclude", "mass_depletion"])):
        assert main(["diagnose", "seed000-example", "--plan", "--out", str(tmp_path / tag), *extra]) == 0
        p = json.loads((tmp_path / tag / "plan.json").read_text())
        rows[tag] = {e["name"]: e for e in p["detectability"]}
    assert "mass_depletion" not in rows["excl"] and len(rows["excl"]) == len(rows["all"]) - 1
    drift = {k: r["thrust_drift"] for k, r in rows.items()}
    assert drift["all"]["alias"] == "mass_depletion" and drift["excl"]["alias"] != "mass_depletion"
    ratio = {k: d["parameters"][0]["separable_mds"] / d["parameters"][0]["mds"] for k, d in drift.items()}
    assert ratio["all"] > 20 and ratio["excl"] < 5
    assert drift["excl"]["parameters"][0]["mds"] < drift["all"]["parameters"][0]["mds"]
    capsys.readouterr()
    assert main(["diagnose", "seed000-example", "--plan", "--exclude", "srp,mass_depletoin"]) == 2
    assert "--exclude" in capsys.readouterr().err
