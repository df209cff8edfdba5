"""The diagnose test matrix (issue 12): its draws and knobs, and the fast subset of its arcs
(the rest is the resumable study ``studies/diagnose_matrix.py``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from inference.dynamics.effects import get_effect
from inference.truth.forces import ForceToggles
from inference.dynamics.linearization import Linearization
from inference.workflows.diagnose.matrix import (
    BASE,
    CALIBRATED_KERNEL,
    DOMAIN,
    KERNELS,
    MATRIX_EFFECTS,
    arc_scenario,
    calibrated_kernel_settings,
    draw_cell,
    named_or_inseparable,
    run_arc,
    screened_first,
    summarize,
    truth_include,
)
from oed.scenario import load_scenario


def test_draws_fill_the_domain_and_extend():
    s = draw_cell("srp", 1.5, 0, 32)
    x = np.array([[d[k] for k in DOMAIN] for d in s])
    lo, hi = np.array([v[0] for v in DOMAIN.values()]), np.array([v[1] for v in DOMAIN.values()])
    assert np.all(x >= lo) and np.all(x <= hi)
    # space-filling: every quarter of every axis holds 8 of the 32 points (a Sobol net)
    q = np.floor(4 * (x - lo) / (hi - lo)).astype(int)
    for j in range(len(DOMAIN)):
        assert np.bincount(q[:, j], minlength=4).tolist() == [8, 8, 8, 8]
    assert [d["kernel"] for d in s[:4]] == [KERNELS[0], KERNELS[1]] * 2
    assert draw_cell("srp", 1.5, 20, 12) == s[20:]  # a top-up continues the cell's sequence
    assert draw_cell("srp", 1.5, 4, 0) == []  # an empty cell (--per-cell 0) draws nothing
    with pytest.raises(ValueError, match="count"):
        draw_cell("srp", 1.5, 0, -1)
    assert draw_cell("srp", 1.5, 0, 3)[0]["seed"] != draw_cell("srp", 3.0, 0, 3)[0]["seed"]
    for e in MATRIX_EFFECTS:
        u = np.asarray(draw_cell(e, 3.0, 0, 1)[0]["direction"])
        assert np.linalg.norm(u) == pytest.approx(1.0) and u.size == get_effect(e).n_parameters
    with pytest.raises(ValueError, match="effect"):
        draw_cell("gravity_harmonics", 1.5, 0, 1)  # no truth knob


def test_knobs_hide_the_effect_at_its_strength():
    """Every knob is a valid truth toggle that puts the effect's own parameter in the truth."""
    s = draw_cell("srp", 1.5, 0, 1)[0]
    sc = arc_scenario(s)
    assert sc.maneuver.duration_s == pytest.approx(s["duration_h"] * 3600)
    assert sc.maneuver.segments_s[0, 1] == pytest.approx(s["firing_fraction"] * s["duration_h"] * 3600)
    assert sc.uniform_times_s()[1] == pytest.approx(s["interval_min"] * 60)
    # seed 000's orbit at the drawn RAAN (each arc another gravity-error realisation and Sun angle)
    base = load_scenario(BASE).orbit
    assert sc.orbit.raan_deg == pytest.approx(s["raan_deg"]) != pytest.approx(base.raan_deg)
    assert dataclasses.replace(sc.orbit, raan_deg=base.raan_deg) == base
    raans = [d["raan_deg"] for d in draw_cell("srp", 1.5, 0, 16)]
    assert np.histogram(raans, bins=4, range=(0, 360))[0].tolist() == [4, 4, 4, 4]
    inc = truth_include("srp", [0.3], sc)  # total Cr A/m 0.3 = nominal 0.025 + 0.275
    assert inc["extra_srp_area_to_mass_m2_kg"] == pytest.approx(0.275)
    assert not inc["sun"] and not inc["moon"]
    assert truth_include("thrust_timing_offset", [0.0, -300.0], sc)["thrust_end_offset_s"] == -300.0
    assert truth_include("measurement_bias", [1.0, 2.0, 3.0], sc)["measurement_bias_m"] == (1.0, 2.0, 3.0)
    assert truth_include("third_body_moon", [1.7], sc) == {"sun": False, "moon": True, "moon_gm_scale": 1.7}
    assert truth_include(None, None, sc) == {}
    for e in MATRIX_EFFECTS:
        ForceToggles.from_scenario(sc, **truth_include(e, 0.1 * np.ones(get_effect(e).n_parameters), sc))


@pytest.fixture(scope="module")
def short_arcs():
    """Two arcs of the matrix on 6 h (every 10 min, 3 h firing, seed kernel): a null arc
    and the yaw at 3x its minimum detectable strength."""
    fix = {"duration_h": 6.0, "interval_min": 10.0, "firing_fraction": 0.5, "kernel": KERNELS[0]}
    return [run_arc({**draw_cell(None, 1.0, 0, 1)[0], **fix}),
            run_arc({**draw_cell("thrust_misalignment_crosstrack", 3.0, 0, 1)[0], **fix})]


def test_fast_subset(short_arcs):
    null, yaw = short_arcs
    assert null["named_effects"] == [] or set(null["named_effects"]) <= {"third_body_sun", "third_body_moon"}
    assert yaw["named"] and "thrust_misalignment_crosstrack" in yaw["final_model"]
    assert yaw["screened"] and not null["screened"]  # named implies found by the first screening
    assert yaw["trace"][0]["verdict"] == "added" and yaw["trace"][0]["step"] == 0  # the effect's path
    assert "trace" not in null
    assert abs(yaw["strength"][0]) == pytest.approx(3 * yaw["mds_along"])
    # the plan's predicted bias of the missed yaw is what the base fit shows, within the base
    # fit's own error (measured: -6.51 sigma against the predicted -5.43; the fit without the
    # yaw would err by ~1 sigma, -0.54 um/s^2, on this arc)
    assert yaw["thrust_before"]["bias_over_sigma"] == pytest.approx(yaw["predicted_thrust_bias"][0]["bias_over_sigma"],
                                                                    abs=1.5)
    assert abs(yaw["thrust_after"]["bias_over_sigma"]) < 2.0
    # the data's MDS (at the base fit) and the plan's agree within the thrust change
    assert yaw["data_mds"]["thrust_misalignment_crosstrack.yaw_deg"] == pytest.approx(yaw["mds_along"], rel=0.15)
    s = summarize(short_arcs)
    assert s["arcs_diagnosed"] == 2
    # the Sun and Moon's detection power on the null arc, both at gm_scale 1: a 1-dof score
    # whose noncentrality is the squared projection of both bodies' signal on the body's own
    # orthogonalised column (NumPy re-derivation from the plan's columns)
    from scipy import stats

    from inference.workflows.diagnose import DiagnosisSettings, default_candidates
    from inference.workflows.diagnose.plan import plan_problem
    from inference.workflows.diagnose.power import detection_threshold

    sc = arc_scenario({**draw_cell(None, 1.0, 0, 1)[0], "duration_h": 6.0, "interval_min": 10.0,
                       "firing_fraction": 0.5, "kernel": KERNELS[0]})
    cands = default_candidates(sc)
    pb, fit = plan_problem(sc, sc.uniform_times_s(), cands)
    Q, _ = np.linalg.qr(fit.Jw)
    px = {n: pb.candidate_columns(fit, n)[:, 0] for n in ("third_body_sun", "third_body_moon")}
    px = {n: x - Q @ (Q.T @ x) for n, x in px.items()}  # gm_scale's registry scale is 1
    both = px["third_body_sun"] + px["third_body_moon"]
    c = detection_threshold(DiagnosisSettings().alpha, len(cands), 1)
    for n, x in px.items():
        lam = (x @ both) ** 2 / (x @ x)
        assert null["natural_power"][n] == pytest.approx(stats.ncx2.sf(c, 1, lam), rel=1e-6)
        assert isinstance(null["natural_screened"][n], bool)
    assert 0.0 < null["natural_power"]["third_body_sun"] < 0.8 and 0.0 < null["natural_power"]["third_body_moon"] < 0.8
    nat = s["cells"]["null"]["natural_check"]["third_body_moon"]
    assert nat["predicted_power"] == pytest.approx(null["natural_power"]["third_body_moon"]) and nat["screened"]["n"] == 1
    assert s["cells"]["null"]["false_alarm"]["k"] == 0
    assert s["cells"]["thrust_misalignment_crosstrack@3"]["named"]["rate"] == 1.0
    assert s["cells"]["thrust_misalignment_crosstrack@3"]["screened"]["rate"] == 1.0


def test_arcs_model_the_density_as_a_new_scenario_does():
    """The matrix's arcs run with the default drag density of new scenarios, not the built-ins'
    constant drag (whose missing day-night variation aliased onto SRP)."""
    sample = draw_cell("srp", 1.0, 0, 1)[0]
    sc = arc_scenario(sample)
    assert sc.inference.drag_density == "nrlmsise" != load_scenario(BASE).inference.drag_density
    assert sc.maneuver.duration_h == pytest.approx(sample["duration_h"])


def test_calibrated_arm_uses_the_empirical_covariance_of_this_model():
    """The calibrated arm's modelling error is ``kernel = "empirical"`` (the default of new
    scenarios) on seed 000's 16 h arc against the ``"nrlmsise"`` model (one calibration for every
    arc), not Table 3's kernel nor the built-in ``seed000-calibrated`` (fitted against constant
    drag); the seed arm keeps Table 3."""
    sample = draw_cell("srp", 1.0, 0, 1)[0]
    seed_arm, cal_arm = (arc_scenario({**sample, "kernel": k}) for k in KERNELS)
    assert KERNELS == (BASE, CALIBRATED_KERNEL)
    keys = calibrated_kernel_settings()
    assert cal_arm.inference.drag_density == "nrlmsise"
    assert str(cal_arm.inference.error_series) == keys["error_series"] and not seed_arm.inference.error_series
    assert list(seed_arm.inference.gp_scale_um_s2) == pytest.approx(load_scenario(BASE).inference.gp_scale_um_s2)
    # the arc's fit takes the empirical covariance: radial and along-track jointly (a non-zero
    # cross term: the gravity error is a gradient field), cross-track apart
    times = cal_arm.uniform_times_s()
    S = Linearization(cal_arm, times, degree=4).empirical_covariance()
    assert Linearization(seed_arm, times, degree=4).empirical_covariance() is None
    K = S.shape[0] // 3
    R, T, N = (np.diag(S)[a::3] for a in range(3))
    assert S.shape == (3 * K, 3 * K) and np.all(R > 0) and np.all(T > 0) and np.all(N > 0)
    assert np.max(np.abs(S[0::3, 1::3])) > 0.1 * np.sqrt(R.mean() * T.mean())
    assert not np.any(S[0::3, 2::3]) and not np.any(S[1::3, 2::3])
    with pytest.raises(ValueError, match="kernel"):
        arc_scenario({**sample, "kernel": "seed000-calibrated"})


def test_screened_first_reads_the_first_screening():
    res = {"candidates": [{"step": 0, "candidates": [{"name": "srp", "significant": True},
                                                     {"name": "measurement_bias", "significant": False}]},
                          {"step": 1, "candidates": [{"name": "measurement_bias", "significant": True}]}]}
    assert screened_first(res, "srp") and not screened_first(res, "measurement_bias")
    assert not screened_first({"candidates": []}, "srp")


def test_summary_counts():
    runs = [{"id": "srp@3#000", "cell": "srp@3", "effect": "srp", "multiple": 3.0, "kernel": KERNELS[0],
             "named": True, "named_or_ambiguous": True, "gap_closed": True, "runtime_s": 1.0,
             "predicted_thrust_bias": [{"segment": "a1", "bias_over_sigma": -2.5}],
             "thrust_before": {"bias_over_sigma": 3.0}, "thrust_after": {"bias_over_sigma": 0.5}},
            {"id": "srp@3#001", "cell": "srp@3", "effect": "srp", "multiple": 3.0, "kernel": KERNELS[1],
             "named": False, "named_or_ambiguous": True, "gap_closed": False, "runtime_s": 3.0,
             # the base fit 2.2 sigma off by noise, the effect's own bias 0.1 sigma: not a biasing arc
             "predicted_thrust_bias": [{"segment": "a1", "bias_over_sigma": 0.1}],
             "thrust_before": {"bias_over_sigma": 2.2}, "thrust_after": {"bias_over_sigma": 2.2}},
            {"id": "srp@3#002", "cell": "srp@3", "effect": "srp", "multiple": 3.0, "kernel": KERNELS[0],
             "skipped": "strength outside the plausible bounds", "runtime_s": 0.5},
            {"id": "null#000", "cell": "null", "effect": None, "multiple": None, "kernel": KERNELS[0],
             "named_effects": ["third_body_moon"], "unexplained": [], "gap_closed": True, "runtime_s": 1.0},
            {"id": "null#001", "cell": "null", "effect": None, "multiple": None, "kernel": KERNELS[1],
             "named_effects": ["srp"], "unexplained": [], "gap_closed": True, "runtime_s": 1.0}]
    for r in runs:
        r.setdefault("status", "gap closed")
    s = summarize(runs)
    c = s["cells"]["srp@3"]
    assert (c["named"]["k"], c["named"]["n"], c["skipped"]) == (1, 2, 1)
    assert "screened" not in c  # these runs were recorded without the field
    assert c["named_or_ambiguous"]["rate"] == 1.0 and (c["bias_removed"]["k"], c["bias_removed"]["n"]) == (1, 1)
    assert "named_or_inseparable" not in c  # recorded without the field
    lo, hi = c["named"]["interval_95"]
    assert lo < 0.5 < hi  # Wilson interval of 1/2
    n = s["cells"]["null"]
    assert n["false_alarm"]["k"] == 1 and n["real_detections"]["third_body_moon"] == 1


def test_named_or_inseparable_counts_an_ambiguous_pair_only_below_the_separation_strength():
    arc = {"effect": "mass_depletion", "multiple": 3.0, "mds_along": 0.01, "alias": "thrust_drift",
           "separable_along": 0.3}
    pair = ["mass_depletion", "thrust_drift"]
    assert named_or_inseparable(arc, ["thrust_drift"], pair)  # 0.03 < 0.3: the data cannot separate them
    assert named_or_inseparable(arc, ["mass_depletion"], pair)  # named
    assert not named_or_inseparable({**arc, "separable_along": 0.02}, ["thrust_drift"], pair)  # separable: a miss
    assert not named_or_inseparable(arc, ["thrust_drift"], [])  # the alias alone, not reported ambiguous
    assert not named_or_inseparable(arc, ["srp"], ["mass_depletion", "srp"])  # ambiguous with another effect
    assert named_or_inseparable({**arc, "separable_along": None}, [], pair)  # never separable


def test_an_alias_pair_is_reported_with_the_thrust_every_explanation_allows():
    """A matrix arc off the seed geometry (10 h, every 10 min, 5 h firing, seed kernel) with
    the mass depletion at 1.5x its MDS: the plan names thrust_drift its alias, told apart only
    at > 10x the hidden strength; the diagnosis reports the pair ambiguous, and its thrust is the
    envelope of the two explanations (mass depletion: a1 the initial thrust; drift: the mean),
    which holds the truth, where the base fit is > 2 sigma off (measured: +9.9 sigma; after
    +0.83 sigma of the envelope, 26.8 +/- 2.2 um/s^2; the members 25.2 +/- 0.6 and 28.6 +/- 0.4)."""
    fix = {"duration_h": 10.0, "interval_min": 10.0, "firing_fraction": 0.5, "kernel": KERNELS[0]}
    r = run_arc({**draw_cell("mass_depletion", 1.5, 0, 1)[0], **fix})
    assert "skipped" not in r
    assert r["alias"] == "thrust_drift" and r["separable_along"] > 10 * r["strength"][0]
    assert set(r["ambiguous"]) == {"mass_depletion", "thrust_drift"} and r["named_or_inseparable"]
    assert r["predicted_thrust_bias"][0]["bias_over_sigma"] > 2 and r["thrust_before"]["bias_over_sigma"] > 2
    after = r["thrust_after"]
    assert set(after["members"]) == {"mass_depletion", "thrust_drift"}
    for m in after["members"].values():
        assert after["value_um_s2"] - after["sigma_um_s2"] <= m["value_um_s2"] - m["sigma_um_s2"] + 1e-12
        assert m["value_um_s2"] + m["sigma_um_s2"] <= after["value_um_s2"] + after["sigma_um_s2"] + 1e-12
    assert abs(after["bias_over_sigma"]) < 1.0


def test_a_biasing_draw_below_the_threshold_is_skipped_before_its_truth():
    main = draw_cell("thrust_timing_offset", 1.5, 0, 2)
    top = draw_cell("thrust_timing_offset", 1.5, 0, 2, biasing=True)
    assert [s["id"] for s in top] == ["thrust_timing_offset@1.5+biasing#000", "thrust_timing_offset@1.5+biasing#001"]
    assert all(s["cell"] == "thrust_timing_offset@1.5" and s["min_bias_sigma"] == 2.0 for s in top)
    assert top[0]["duration_h"] != main[0]["duration_h"]  # its own space-filling sequence
    with pytest.raises(ValueError, match="biasing"):
        draw_cell(None, 1.0, 0, 1, biasing=True)
    r = run_arc({**top[0], "min_bias_sigma": 1e9})  # no arc biases the thrust by 1e9 sigma
    assert r["skipped"].startswith("predicted thrust bias") and r["min_bias_sigma"] == 1e9
    assert r["predicted_thrust_bias"] and "status" not in r and "include" not in r  # no truth simulated
