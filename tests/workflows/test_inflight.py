"""In flight, downlink by downlink (:mod:`inference.workflows.inflight`): the sequential update
against the full fit of the same fixes, the prediction of the end of the campaign against the
error bar the full fit then reports, the target's answers and the downlinks' bad inputs.

A 40 h campaign on seed 000's orbit with seed 000's kernels (two chunks of 20 h), two firings
(2-8 h at 24 um/s^2, 22-28 h at 26 um/s^2), 10-min fixes of brahe truth, three downlinks at
6 h (mid-firing), 21 h (mid-chunk, before the second firing; the arc more than doubles: a staged
update) and 40 h (the end)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from inference.estimation.methods import infer
from inference.truth.simulate import simulate_truth
from inference.workflows.inflight import target_verdict, update
from oed.measurements import MeasuredPositions

DOWNLINKS_H = (6.0, 21.0, 40.0)


def _downlink(meas, a, b, source, *, dt_s=0.0, dr_m=0.0):
    """Fixes ``a:b`` of ``meas`` as the downlink ``source``, their times and positions moved by
    ``dt_s`` and ``dr_m``."""
    return MeasuredPositions(meas.times_s[a:b] + dt_s, meas.positions_m[a:b] + dr_m, source)


@pytest.fixture(scope="module")
def campaign(make_scenario):
    sc = make_scenario("seed000-example", name="inflight-40h", **{
        "maneuver.duration_h": 40.0, "maneuver.segments_h": [[2.0, 8.0], [22.0, 28.0]],
        "maneuver.true_acceleration_um_s2": [24.0, 26.0], "measurements.interval_min": 10.0,
        "measurements.min_spacing_min": None})
    meas = simulate_truth(sc, seed=11).measurements()
    return sc, meas


@pytest.fixture(scope="module")
def flown(campaign):
    """Every downlink's update, and the full fit of all the fixes."""
    sc, meas = campaign
    state, out, a = None, [], 0
    for end_h in DOWNLINKS_H:
        b = int(np.searchsorted(meas.times_s, end_h * 3600.0 + 1e-6))
        u = update(sc, _downlink(meas, a, b, f"downlink to {end_h} h"), state=state, target_sigma_um_s2=0.05)
        out.append(u)
        state, a = u.state, b
    return out, infer(sc, meas, method="linearized")


def test_the_last_update_is_the_full_fit_of_the_same_fixes(flown):
    """The folded chunk's information summary and the carried filter state reproduce the full fit
    (arc continuation, the chained covariance built afresh over the whole arc): sigmas within 1 %,
    means within 0.2 sigma (the folded rows keep the linearisation of the update that folded them)."""
    updates, full = flown
    last = updates[-1].posterior
    assert last.measurement_count == full.measurement_count
    assert updates[1].downlink["stages"] == 2  # 6 h -> 21 h: by 12 h, then 21 h (the continuation's doubling)
    assert updates[-1].state.chunk == 2  # both campaign chunks complete and folded
    for p in ("drag", "a1", "a2"):
        (m, s), (mf, sf) = last.estimate(p), full.estimate(p)
        assert abs(s / sf - 1) < 0.01, (p, s, sf)
        assert abs(m - mf) < 0.2 * sf, (p, m, mf, sf)  # the folded chunk linearised where it was folded: 0.11
    assert last.verdict["level"] != "FAILED"
    for p, true in (("a1", 24.0), ("a2", 26.0)):
        m, s = last.estimate(p)
        assert abs(m - true) < 3 * s, (p, m, s)


def test_the_first_downlink_predicts_the_end_of_campaign_error_bar(flown):
    """At 6 h (the first firing under way, the second not begun) the plan's predicted final sigma of each
    thrust within 5 % of the full fit's at the end; the unflown thrust is at its prior now."""
    updates, full = flown
    first = updates[0]
    for p in ("a1", "a2"):
        assert abs(first.prediction["sigma_final"][p] / full.estimate(p)[1] - 1) < 0.05, (p, first.prediction)
    prior_a2 = first.posterior.prior["sigma"][first.posterior.parameters.index("a2")]
    assert abs(first.posterior.estimate("a2")[1] / prior_a2 - 1) < 1e-3
    curve = np.asarray(first.to_dict()["sigma_vs_time"]["a2"])
    assert curve[0] > 10.0 and curve[-1] < 0.5 and np.all(np.diff(curve) <= 1e-9)  # prior, then falls as it fires


def test_an_update_costs_about_the_new_data(flown):
    """Only the chunks the new fixes fall in are filtered: at 21 h the first 20 h chunk is complete
    and folded, and the last downlink filters the second chunk alone; only the first downlink runs
    the full fit."""
    updates, _ = flown
    assert [u.state.chunk for u in updates] == [0, 1, 2]
    assert updates[2].posterior.extra["sequential"]["filtered"] == 1
    assert "first_fit_s" in updates[0].timings_s and "first_fit_s" not in updates[1].timings_s


def test_target_answers():
    t = [0.0, 3600.0, 7200.0]
    assert target_verdict({"a1": 0.04}, {"a1": 0.039}, t, {"a1": [0.04, 0.039, 0.039]}, 0.05)["answer"].startswith(
        "stop now")
    v = target_verdict({"a1": 0.2}, {"a1": 0.08}, t, {"a1": [0.2, 0.1, 0.08]}, 0.05)
    assert "not reached in this campaign" in v["answer"] and v["reached_at_s"] == {"a1": None}
    v = target_verdict({"a1": 0.2}, {"a1": 0.04}, t, {"a1": [0.2, 0.04, 0.04]}, 0.05)
    assert v["reached_at_s"] == {"a1": 3600.0} and "1.0 h" in v["answer"]
    v = target_verdict({"a1": 0.05}, {"a1": 0.0495}, t, {"a1": [0.05, 0.0497, 0.0495]}, None)
    assert v["small_gain"] and "adds < 2 %" in v["answer"]


def test_bad_downlinks(campaign, flown):
    sc, meas = campaign
    state = flown[0][1].state  # after the 21 h downlink
    k = state.times_s.size
    shifted = _downlink(meas, k - 5, k + 5, "shifted.csv", dr_m=1.0)
    with pytest.raises(ValueError, match="shifted.csv: the fix at .* overlaps the previous downlink"):
        update(sc, shifted, state=state)
    with pytest.raises(ValueError, match="nothing new"):
        update(sc, _downlink(meas, 0, k, "again.csv"), state=state)
    late = _downlink(meas, k, k + 3, "late.csv", dt_s=40 * 3600.0)
    with pytest.raises(ValueError, match="late.csv: a fix at .* past the campaign's end"):
        update(sc, late, state=state)


def test_update_command(campaign, tmp_path):
    """``thrust-oed update`` twice into one folder: the second call resumes from the state."""
    from oed.cli import main
    from oed.measurements import write_measurements_csv
    from oed.scenario import builtin_toml

    _, meas = campaign
    scen = tmp_path / "campaign.toml"
    text = builtin_toml("seed000-example").replace('name = "seed000-example"', 'name = "inflight-40h"')
    for old, new in (("duration_h = 16.0", "duration_h = 40.0"),
                     ("segments_h = [[0.0, 8.0]]", "segments_h = [[2.0, 8.0], [22.0, 28.0]]"),
                     ("true_acceleration_um_s2 = [25.0]", "true_acceleration_um_s2 = [24.0, 26.0]"),
                     ("min_spacing_min = 5.0", "")):
        assert old in text
        text = text.replace(old, new)
    scen.write_text(text)
    k1 = int(np.searchsorted(meas.times_s, 6 * 3600.0 + 1e-6))
    k2 = int(np.searchsorted(meas.times_s, 21 * 3600.0 + 1e-6))
    d1 = write_measurements_csv(tmp_path / "d1.csv", meas.times_s[:k1], meas.positions_m[:k1])
    d2 = write_measurements_csv(tmp_path / "d2.csv", meas.times_s[:k2], meas.positions_m[:k2])  # every fix so far
    out = tmp_path / "inflight"
    assert main(["update", str(scen), str(d1), "--out", str(out), "--target", "0.05"]) == 0
    assert main(["update", str(scen), str(d2), "--out", str(out), "--target", "0.05"]) == 0
    rec = json.loads((out / "update.json").read_text())
    assert rec["downlink"]["repeated_fixes"] == k1 and rec["downlink"]["new_fixes"] == k2 - k1
    assert (out / "sigma_vs_time.png").stat().st_size > 0
    assert main(["update", "seed000-example", str(d2), "--out", str(out)]) == 2  # another scenario's state


def test_replan_from_the_first_downlink(campaign, flown):
    """The candidate plans from the 6 h state: 'as planned' is the update's own prediction, 'stop
    now' the error bar of the fit so far, a larger downlink budget never raises a final sigma, the
    lengthened firings keep the campaign's constraints, and the chosen plan is the best of them."""
    from inference.workflows.replan import candidate_plans, replan

    sc, _ = campaign
    first = flown[0][0]
    state = first.state
    n_plan = int(np.sum(sc.uniform_times_s() > state.times_s[-1] + 1e-6))
    plan = replan(sc, state, target_sigma_um_s2=0.3, budget_fixes=2 * n_plan)
    by = {c["name"]: c for c in plan["candidates"]}
    assert {"as planned", "every fix of the budget", "fixes on the firings", "longer firings", "stop now"} <= set(by)
    for p in ("a1", "a2"):
        assert abs(by["as planned"]["sigma_final"][p] / first.prediction["sigma_final"][p] - 1) < 1e-9
        assert by["every fix of the budget"]["sigma_final"][p] <= by["as planned"]["sigma_final"][p] * (1 + 1e-9)
    assert abs(by["stop now"]["sigma_final"]["a1"] / first.posterior.estimate("a1")[1] - 1) < 0.01
    assert by["as planned"]["fixes"] == n_plan and by["every fix of the budget"]["fixes"] == 2 * n_plan
    longer = np.asarray(next(c for c in candidate_plans(sc, state.times_s[-1], None)
                             if c["name"] == "longer firings")["segments_h"])
    assert longer[0].tolist() == [2.0, 8.0]  # under way at 6 h: not changed
    assert longer[1, 0] == 22.0 and 28.0 < longer[1, 1] <= min(34.0, 40.0)
    objective = {c["name"]: tuple(np.inf if x is None else x for x in c["objective"]) for c in plan["candidates"]}
    assert objective[plan["best"]] == min(objective.values())
    done = replan(sc, flown[0][-1].state)  # the last downlink reached the end
    assert done["best"] is None and done["answer"].startswith("nothing left to fly")


def test_a_glitch_in_a_downlink_is_flagged_and_kept(campaign, flown):
    """A fix 300 m off in the next downlink: the update names it (time, sigma) and keeps it."""
    sc, meas = campaign
    state = flown[0][0].state  # after the 6 h downlink
    k = state.times_s.size
    r = meas.positions_m[k:k + 12].copy()
    r[5] += [300.0, 0.0, 0.0]
    d = MeasuredPositions(meas.times_s[k:k + 12], r, "glitch.csv")
    u = update(sc, d, state=state)
    flagged = u.downlink["flagged_new_fixes"]
    assert [round(f["time_h"] * 3600.0) for f in flagged] == [round(float(meas.times_s[k + 5]))]
    assert flagged[0]["sigma"] > 10 and u.downlink["new_fixes"] == 12 and u.posterior.measurement_count == k + 12
