"""A small verify run: the analytic sigma of seed 001 Eq. 6 against the ensemble Kalman
update on brahe truth data (seed 001, "Numerical Inference" columns)."""

import json

import numpy as np
import pytest

from inference.workflows.verify import verify
from oed.design.schedule import schedule

DEGREE = 8  # model and truth gravity share the degree so the test checks the sigmas, not truncation


@pytest.fixture(scope="module")
def scenario(make_scenario):
    """Seed 001's single-segment case with the truth's gravity at the model's degree."""
    return make_scenario("single-segment", truth={"gravity_degree": DEGREE})


@pytest.fixture(scope="module")
def result(tmp_path_factory, scenario):
    sc = scenario
    sched = schedule(sc, out=None, figures=False, multistart=0)
    out = tmp_path_factory.mktemp("verify")
    res = verify(sc, schedule_result=sched, out=out, ensemble_size=1000, seed=3, degree=DEGREE)
    return res, sched, out


def test_numerical_sigmas_match_analytic(result):
    res, sched, out = result
    for p, r in res["rows"].items():
        for kind in ("uniform", "optimized"):
            a, n = r[f"sigma_analytic_{kind}"], r[f"sigma_numerical_{kind}"]
            # 1000 members: Monte Carlo error of a sigma ~2.2 %; the full-size run agrees to 1.3 %
            assert abs(n / a - 1) < 0.06, (p, kind, a, n)
    for p in ("drag", "a1"):  # same sign convention in both (drag decelerates), same shape
        assert res["rows"][p]["pseudoinverse_correlation_uniform"] > 0.9, p
    r = res["rows"]["a1"]
    assert r["change_analytic_percent"] < -5
    assert abs(r["change_numerical_percent"] - r["change_analytic_percent"]) < 3.0


def test_means_recover_truth_and_files(result):
    res, sched, out = result
    a1 = res["rows"]["a1"]
    assert abs(a1["mean_numerical_uniform"] - 25.0) < 4 * a1["sigma_numerical_uniform"]
    data = json.loads((out / "verify.json").read_text())
    assert set(data["rows"]) == {"drag", "a1"}
    for key in ("sigma_analytic_uniform", "sigma_numerical_uniform", "sigma_analytic_optimized",
                "sigma_numerical_optimized"):
        assert np.isfinite(data["rows"]["a1"][key])
    assert (out / "pseudoinverse_check.png").stat().st_size > 10_000


def test_schedule_result_is_checked_against_the_scenario(single_segment):
    from inference.workflows.verify import optimized_schedule

    sc = single_segment  # T = 10 h, one segment
    tau, seg = optimized_schedule(sc, {"measurement_times_s": [0.0, 600.0, 36000.0]})
    assert tau.tolist() == [0.0, 600.0, 36000.0] and np.allclose(seg, sc.maneuver.segments_s)
    with pytest.raises(ValueError, match="outside the maneuver"):
        optimized_schedule(sc, {"measurement_times_s": [0.0, 600.0, 36001.0]})
    with pytest.raises(ValueError, match="strictly increasing"):
        optimized_schedule(sc, {"measurement_times_s": [0.0, 600.0, 600.0]})
    with pytest.raises(ValueError, match="segments_h"):
        optimized_schedule(sc, {"measurement_times_s": [0.0, 600.0], "segments_h": [[0.0, 1.0], [2.0, 3.0]]})
    with pytest.raises(ValueError, match="measurement_times_s"):
        optimized_schedule(sc, {"sigma_uniform": {}})


def test_one_propagation_to_both_schedules_gives_each_schedules_own_posterior(scenario):
    """The verification ensemble propagated once to the union of two schedules' fixes, against
    each schedule's own propagation: the same draws, so the same posterior to the integration
    error of the two grids."""
    from inference.truth.simulate import simulate_truth
    from inference.workflows.verify import numerical_posterior, propagate_verification

    sc = scenario
    tau_u = sc.uniform_times_s()
    tau_o = np.sort(np.concatenate([tau_u[::2], tau_u[1::2][:-1] + 130.0]))  # other fixes, the same count
    truth = {k: simulate_truth(sc, times_s=t, seed=k == "o") for k, t in (("u", tau_u), ("o", tau_o))}
    args = (truth["u"].initial_state, truth["u"].accelerations_um_s2, float(truth["u"].mean_along_track_drag_um_s2))
    shared = propagate_verification(sc, np.concatenate([tau_u, tau_o]), *args, 300, 4, DEGREE)
    assert shared.times_s.size == np.unique(np.concatenate([tau_u, tau_o])).size
    for k, tau in (("u", tau_u), ("o", tau_o)):
        own = numerical_posterior(sc, tau, truth[k].measured_positions_m, *args, ensemble_size=300, seed=4,
                                  degree=DEGREE)
        one = numerical_posterior(sc, tau, truth[k].measured_positions_m, *args, ensemble_size=300, seed=4,
                                  degree=DEGREE, ensemble=shared)
        np.testing.assert_allclose(one["sigma"], own["sigma"], rtol=1e-4)
        np.testing.assert_allclose(one["mean"], own["mean"], rtol=0, atol=1e-4 * own["sigma"].max())
        np.testing.assert_allclose(one["H_numerical"], own["H_numerical"], rtol=1e-3, atol=1e-6)
    with pytest.raises(ValueError, match="times_s"):
        shared.at(tau_u + 1.0)
