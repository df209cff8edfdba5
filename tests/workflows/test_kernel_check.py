"""The kernel check (:mod:`inference.workflows.kernel_check`): the thrust functional reproduces
the thrust error of the linearised fit itself, on model data with an injected modelling error
(the nonlinear model, not the functional's linear algebra) and on noise-free brahe truth data
(the whole truth-minus-model error of an arc); step averages against closed-form integrals."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from inference.workflows.kernel_check import kernel_check, step_averages, thrust_functional
from oed.scenario import scenario_from_dict

# the seed 000 orbit, 3 h, one firing; a kernel with bands so R carries low frequencies
KERNEL = {"inference.gp_kernel": ["deq", "deq", "deq"], "inference.gp_scale_um_s2": [6.0, 4.0, 4.0],
          "inference.gp_length_s": [40.0, 30.0, 60.0],
          "inference.gp_bands": [{"frequency_cpr": 0.0, "length_s": 5600.0, "scale_um_s2": [0.5, 0.05, 0.5]},
                                 {"frequency_cpr": 1.0, "length_s": 5600.0, "scale_um_s2": [1.0, 1.0, 1.0]}]}


@pytest.fixture(scope="module")
def arc(make_scenario):
    return make_scenario(name="check-arc", **{"maneuver.duration_h": 4.0, "maneuver.segments_h": [[0.5, 2.5]],
                                              "inference.drag_density": "nrlmsise"}, **KERNEL)


def test_step_averages_of_a_sinusoid():
    t = np.arange(0.0, 3600.0 + 1e-9, 5.0)
    w = 2 * math.pi / 1800.0
    x = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    nodes = np.array([0.0, 60.0, 200.0, 1000.0, 3600.0])
    got = step_averages(nodes, t, x)
    a, b = nodes[:-1], nodes[1:]
    exact = np.column_stack([(np.cos(w * a) - np.cos(w * b)) / (w * (b - a)), (np.sin(w * b) - np.sin(w * a)) / (w * (b - a)),
                             np.ones(a.size)])
    np.testing.assert_allclose(got, exact, atol=2e-4)  # trapezoid on 5 s samples of an 1800 s period
    with pytest.raises(ValueError, match="series: covers"):
        step_averages(np.array([0.0, 4000.0]), t, x)
    with pytest.raises(ValueError, match=r"series: expected shape \(721, 3\)"):
        step_averages(nodes, t, x[:, :2])


def test_functional_is_the_fit_on_model_data_with_an_injected_error(arc):
    """Model positions with a smooth RSW error held over the steps (0.3-1 um/s^2 at 0.3 and
    1 cpr); one Gauss-Newton step of the GLS fit in the metric R from the nominal parameters
    moves the thrust by g . n (to 1 % of it: the model is nonlinear, the functional linear)."""
    from inference.dynamics.linearization import Linearization
    from inference.estimation.priors import prior_spec

    fn = thrust_functional(arc, compiled=True)
    lin = Linearization(arc, arc.uniform_times_s())
    psi = lin.nominal_psi()
    t = 0.5 * (fn.nodes_s[1:] + fn.nodes_s[:-1])
    P = 2 * math.pi / arc.orbit.mean_motion_rad_s
    n = np.column_stack([0.8 * np.cos(2 * math.pi * 0.3 * t / P + 0.4), 1.0 * np.sin(2 * math.pi * t / P),
                         0.3 * np.cos(2 * math.pi * t / P)])
    y = lin.evaluate(psi, noise=n)[0].T.reshape(-1)
    pos, J, _ = lin.evaluate(psi)
    spec = prior_spec(arc, arc.uniform_times_s(), pos, names=list(lin.parameter_names))
    fi = [i for i, k in enumerate(spec.kinds) if k != "fixed"]
    R = lin.noise_covariance(psi)
    Jf = J[:, fi]
    F = Jf.T @ np.linalg.solve(R, Jf) + np.diag(1 / spec.sigma[fi] ** 2)
    step = np.linalg.solve(F, Jf.T @ np.linalg.solve(R, y - pos.T.reshape(-1)))
    fit_error = step[[list(lin.parameter_names)[i] for i in fi].index("a1")]
    assert abs(fit_error) > 0.02  # a real error, not a zero compared with a zero
    assert fn.apply(n).sum() == pytest.approx(fit_error, rel=0.01)
    assert fn.names == ["a1"] and fn.sigma_um_s2[0] > 0
    with pytest.raises(ValueError, match="noise_rsw_um_s2: expected shape"):
        fn.apply(n[:-1])


def test_check_reproduces_the_linearised_fit_on_noise_free_brahe_data(arc):
    """Two arcs at the check's RAAN: noise-free brahe truth (70x70, NRLMSISE-00, SRP, Sun and
    Moon) fitted by ``infer --method linearized``; its thrust error against the check's
    g . n of the model-error series of the same arc.  Measured: 0.436 against 0.449 and 0.223
    against 0.190 um/s^2 here (the fit iterates and re-linearises R, and the series is sampled
    along an orbit without the firing), -0.046 / -0.045 and +0.039 / +0.043 at 350 km SSO, 16 h.
    The split by force adds up to the total, and the gravity truncation sets it."""
    from inference.estimation.methods import infer
    from inference.truth.simulate import simulate_truth

    kc = kernel_check(arc, arcs=2, step_s=5.0)
    assert [round(r, 6) for r in kc.raan_deg] == [round((arc.orbit.raan_deg + d) % 360, 6) for d in (90.0, 270.0)]
    errs = []
    for j, raan in enumerate(kc.raan_deg):
        doc = copy.deepcopy(arc.raw)
        doc["orbit"]["raan_deg"] = raan
        sj = scenario_from_dict(doc)
        post = infer(sj, simulate_truth(sj, noise_sigma_m=0.0).measurements(), method="linearized", progress=False,
                     residuals=False)
        errs.append(post.estimate("a1")[0] - sj.maneuver.true_acceleration_um_s2[0])
        assert kc.errors_um_s2[0, j].sum() == pytest.approx(errs[-1], rel=0.1, abs=0.035), raan
    big = int(np.argmax(np.abs(errs)))
    assert abs(errs[big]) > 0.3 and kc.errors_um_s2[0, big].sum() == pytest.approx(errs[big], rel=0.08)
    d = kc.to_dict()["parameters"]["a1"]
    assert d["ratio"] == pytest.approx(np.mean(kc.errors_um_s2[0].sum(1) ** 2) / kc.predicted_um2_s4[0].sum())
    assert d["ratio_95"][0] < d["ratio"] < d["ratio_95"][1]
    # the split by force: linear, so the forces' thrust errors add up to each arc's total
    parts = kc.force_errors_um_s2
    assert {"gravity", "drag", "srp", "sun", "moon"} <= set(parts)
    np.testing.assert_allclose(sum(parts.values())[0], kc.errors_um_s2[0].sum(axis=1), rtol=1e-10, atol=1e-12)
    by_force = d["realised_by_force_um2_s4"]
    assert by_force["gravity"] == pytest.approx(np.mean(parts["gravity"][0] ** 2))
    # measured: gravity truncation 0.144 (um/s^2)^2, Moon 2e-3, SRP 1.5e-4, Sun 5e-5, and the
    # drag 7.5e-8 now that the model density follows NRLMSISE-00 around the orbit
    assert by_force["gravity"] > 10 * sum(v for k, v in by_force.items() if k != "gravity")
    assert by_force["drag"] < 1e-4


def test_bad_inputs(arc, make_scenario):
    with pytest.raises(ValueError, match="arcs: expected an integer >= 2"):
        kernel_check(arc, arcs=1)
    with pytest.raises(ValueError, match="kernel = 'auto' is unresolved"):
        kernel_check(make_scenario(**{"inference.kernel": "auto"}), arcs=2)
