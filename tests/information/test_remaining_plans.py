"""The candidate plans predicted in one pass (:func:`inference.information.remaining_plan.remaining_plans`:
identical plans once, the empirical step covariance on unions of the plans' chunk grids) against
each plan predicted on its own by the direct formula (its own linearisation, central-difference
Jacobian and chained filter, every chunk's step covariance computed on that chunk's own grid):
every sigma to 1e-6 relative, now, at 30 h and at the end.

A 40 h campaign on seed 000's orbit (two chunks of 20 h), firings at 2-8 h and 26.01-31.013 h
(switches off the minute), 10-min fixes, 120 s steps; the state after 24 h of data (chunk 0
folded, 4 h of data in chunk 1 still filtered, the second firing not begun), built by hand: the
test is about which rows, times and chunks each plan's prediction gets, not about a fit.  The
candidates are replan's: the plan, the budget's fixes, the fixes on the firings, the longer
firings (the plan's fixes with other firings: a sharing keyed on the fixes alone would give them
the plan's answer), both, stop now (data only, its chunk cut at 24 h), and the plan again.  With
seed 000's kernels and with an empirical covariance of synthetic calibration arcs (the sliding
sums, with nodes off the minute).  Checked to fail when the shared plans ignore the firings, when
the coarsening takes the wrong fine steps and when every chunk takes the first union's
covariance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from inference.dynamics.linearization import Linearization
from inference.estimation.chained import ChainedWhitener, DifferencedJacobian
from inference.estimation.sequential import (
    ChainState,
    campaign_boundaries_s,
    campaign_bounds,
)
from inference.information.remaining_plan import remaining_plan, remaining_plans
from inference.workflows.replan import candidate_plans

T_NOW_H = 24.0


@pytest.fixture(scope="module", params=["kernels", "empirical"])
def campaign(request, make_scenario, tmp_path_factory):
    extra = {}
    if request.param == "empirical":
        from conftest import synthetic_error_arcs

        arcs = synthetic_error_arcs(5, hours=22.0, window_s=20 * 3600.0, along_from_radial=0.5, noise=0.02)
        extra = {"inference.error_series": str(arcs.save(tmp_path_factory.mktemp("arcs") / "arcs.npz"))}
    sc = make_scenario("seed000-example", name="plans-40h", **{
        "maneuver.duration_h": 40.0, "maneuver.segments_h": [[2.0, 8.0], [26.01, 31.013]],
        "maneuver.true_acceleration_um_s2": [24.0, 26.0], "measurements.interval_min": 10.0,
        "measurements.min_spacing_min": None, "inference.step_s": 120.0, **extra})
    times = sc.uniform_times_s()
    data = times[times <= T_NOW_H * 3600.0 + 1e-6]
    lin = Linearization(sc, data, step_s=sc.inference.step_s)
    names = lin.parameter_names
    q = len(names)
    rng = np.random.default_rng(3)
    psi = lin.nominal_psi()
    psi[names.index("drag")] = 1.5
    scales = np.array([30.0, 30.0, 30.0, 0.03, 0.03, 0.03, 0.5, 10.0, 10.0])
    A = rng.normal(size=(q, q))
    info = A @ A.T + np.diag([50.0] * 7 + [400.0, 1e-6])  # the folded chunk's information (a2 not yet fired)
    P = np.diag([25.0, 25.0, 25.0, 1e-4, 1e-4, 1e-4])
    folded = int(np.count_nonzero(data <= 20 * 3600.0 + 1e-6))
    cov = np.broadcast_to(np.eye(3) * sc.measurements.sigma_m ** 2, (data.size, 3, 3)).copy()
    state = ChainState(list(names), np.ones(q, bool), scales, psi.copy(), psi, campaign_boundaries_s(40 * 3600.0), 1,
                       folded, P, rng.normal(scale=0.1, size=(6, 1 + q)), info, np.zeros(q), 0.0, data,
                       np.zeros((data.size, 3)), cov, [], sc.name)
    plans = candidate_plans(sc, float(data[-1]), budget_fixes=2 * int(np.sum(times > data[-1] + 1e-6)))
    plans.append({**plans[0], "name": "as planned, again"})
    return sc, state, plans


def _direct(sc, state, plan_times_s):
    """The prediction of one plan on its own (the formula before the plans were shared)."""
    data_t = state.times_s
    times = np.concatenate([data_t, plan_times_s])
    lin = Linearization(sc, times, degree=sc.inference.gravity_degree, step_s=sc.inference.step_s)
    fi = np.nonzero(state.free)[0]
    J = DifferencedJacobian(lin, sc, times, fi, state.scales, len(state.parameters)).evaluate(state.psi)[1]
    J = J[:, fi] * state.scales[None, :]
    cov = np.concatenate([state.covariance_m2, np.broadcast_to(np.eye(3) * sc.measurements.sigma_m ** 2,
                                                               (plan_times_s.size, 3, 3))])
    bounds, _ = campaign_bounds(lin.grid.nodes_s, state.boundaries_s)
    F = np.diag(np.ones(fi.size)) + state.info
    if state.chunk < len(bounds) - 1:
        W = ChainedWhitener(lin, state.psi, lin.step_covariance, cov, bounds=bounds, start_chunk=state.chunk,
                            carried_covariance=state.P)
        Z = W.whiten(J, carried=state.d[:, 1:]).reshape(-1, 3, fi.size)
    else:
        Z = np.zeros((0, 3, fi.size))
    active = times[state.folded_fixes:]

    def sigma(t):
        j = int(np.searchsorted(active, t + 1e-6))
        return np.sqrt(np.diag(np.linalg.inv(F + np.einsum("jai,jak->ik", Z[:j], Z[:j])))) * state.scales

    return sigma(data_t[-1]), sigma(times[-1]), sigma(30 * 3600.0)


def test_shared_plans_predict_what_each_plan_predicts_alone(campaign, monkeypatch):
    sc, state, plans = campaign
    calls = []
    step_covariance = Linearization.step_covariance
    monkeypatch.setattr(Linearization, "step_covariance", lambda self, nodes: calls.append(len(nodes)) or
                        step_covariance(self, nodes))
    names = [plan["name"] for plan in plans]
    assert names[:6] == ["as planned", "every fix of the budget", "fixes on the firings", "longer firings",
                         "longer firings, fixes on them", "stop now"]
    assert np.array_equal(plans[3]["times_s"], plans[0]["times_s"]) and plans[3]["segments_h"] is not None
    shared = remaining_plans(sc, state, state.covariance_m2, plans, report_times_s=[30 * 3600.0])
    assert [p["same_as"] for p in shared] == [None] * 6 + [0]
    # the 6 chunk grids ahead (chunk 1 of the 5 distinct plans, stop now's cut at 24 h): the empirical
    # covariance on fewer unions of them (each keeps its nodes off the minute few enough for the
    # sliding sums), the kernels' on every grid
    assert len(calls) < 6 if sc.inference.error_series else len(calls) == 6
    monkeypatch.undo()
    for plan, pred in zip(plans, shared):
        own = sc if plan["segments_h"] is None else sc.replace(
            maneuver=dataclasses.replace(sc.maneuver, segments_h=plan["segments_h"]))
        now, final, at30 = _direct(own, state, plan["times_s"])
        got_final = np.array([pred["sigma_final"][n] for n in state.parameters])
        got_now = np.array([pred["sigma_now"][n] for n in state.parameters])
        np.testing.assert_allclose(got_final, final, rtol=1e-6, err_msg=plan["name"])
        np.testing.assert_allclose(got_now, now, rtol=1e-6, err_msg=plan["name"])
        np.testing.assert_allclose(pred["curve_sigma"][0], at30, rtol=1e-6, err_msg=plan["name"])
    by = dict(zip(names, shared))
    # the cases differ where they should: the longer second firing, the data-only stop
    assert by["longer firings"]["sigma_final"]["a2"] != pytest.approx(by["as planned"]["sigma_final"]["a2"], rel=1e-3)
    assert by["stop now"]["sigma_final"]["a2"] > 3 * by["as planned"]["sigma_final"]["a2"]
    single = remaining_plan(sc, state, state.covariance_m2, plans[2]["times_s"])
    assert single["sigma_final"] == pytest.approx(by["fixes on the firings"]["sigma_final"], rel=1e-12)


def test_bad_plans(campaign):
    sc, state, plans = campaign
    with pytest.raises(ValueError, match=r"plans\[1\] \(late\): times_s: expected increasing times after the last fix"):
        remaining_plans(sc, state, state.covariance_m2, [plans[0], {"name": "late", "times_s": [3600.0]}])
    with pytest.raises(ValueError, match="plans: expected a list of dicts"):
        remaining_plans(sc, state, state.covariance_m2, [np.array([90000.0])])
    with pytest.raises(ValueError, match="plan_times_s: the plan ends at"):
        remaining_plan(sc, state, state.covariance_m2, [200000.0])
    with pytest.raises(ValueError, match="prior_sigma: expected 9 positive sigmas"):
        remaining_plan(sc, state, state.covariance_m2, [], prior_sigma=[1.0])
