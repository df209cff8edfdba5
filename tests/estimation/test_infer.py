"""Orchestration of the seed 000 inference (prior -> propagation -> ensemble Kalman update).

* a fast consistency test with an exact numpy two-body + J2 forward model standing in for
  :class:`inference.dynamics.propagator.ForwardModel` (the data come from the same model, so the
  posterior must cover the truth);
* an end-to-end run on brahe truth data with the real forward model (short arc, small
  ensemble);
* the ``thrust-oed infer`` command and the errors for bad inputs.
"""

import argparse

import numpy as np
import pytest
import tomli_w

from inference.estimation.methods import infer
from inference.estimation.posterior import read_posterior
from inference.estimation.priors import two_body_j2_acceleration
from oed.measurements import (
    MeasuredPositions,
    measurement_vector,
    write_measurements_csv,
)
from oed.results import read_json


class J2ForwardModel:
    """Vectorised RK4 two-body + J2 + constant drag (along -v) + thrust (along h x r) in
    the inertial frame; no process noise.  Same API as inference.dynamics.propagator.ForwardModel."""

    def __init__(self, scenario, measurement_times_s, step_s=20.0):
        self.scenario = scenario
        self.measurement_times_s = np.asarray(measurement_times_s, dtype=float)
        self.step_s = self.step_max_s = step_s
        self.degree = 2
        self.parameter_names = ["x0", "y0", "z0", "vx0", "vy0", "vz0", "drag"] + scenario.model_parameters.thrust
        self.segments_s = scenario.maneuver.segments_s

    def noise_times_s(self):
        return np.arange(0.0, self.measurement_times_s[-1] + self.step_s, self.step_s)

    def _acc(self, t, x, drag, thrust):
        r, v = x[:, :3], x[:, 3:]
        a = two_body_j2_acceleration(r)
        vhat = v / np.linalg.norm(v, axis=1, keepdims=True)
        h = np.cross(r, v)
        s = np.cross(h / np.linalg.norm(h, axis=1, keepdims=True), r / np.linalg.norm(r, axis=1, keepdims=True))
        on = ((self.segments_s[:, 0] <= t) & (t < self.segments_s[:, 1])).astype(float)
        a_thr = (thrust * on).sum(axis=1, keepdims=True) * 1e-6
        return a - drag[:, None] * 1e-6 * vhat + a_thr * s

    def _run(self, psi):
        psi = np.atleast_2d(psi)
        x = psi[:, :6].copy()
        drag, thrust = psi[:, 6], psi[:, 7:]
        out = np.empty((psi.shape[0], self.measurement_times_s.size, 6))
        t, k = 0.0, 0
        f = lambda tt, xx: np.hstack([xx[:, 3:], self._acc(tt, xx, drag, thrust)])
        for k, tm in enumerate(self.measurement_times_s):
            while t < tm - 1e-9:
                h = min(self.step_s, tm - t)
                k1 = f(t, x)
                k2 = f(t + h / 2, x + h / 2 * k1)
                k3 = f(t + h / 2, x + h / 2 * k2)
                k4 = f(t + h, x + h * k3)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                t += h
            out[:, k] = x
        return out

    def propagate(self, psi, noise=None):
        assert noise is None
        return self._run(psi)[:, :, :3]

    def trajectory(self, psi_row, noise_row=None):
        return self._run(psi_row[None])[0]


@pytest.fixture(scope="module")
def exact_arc(make_scenario, short_arc):
    """The short arc without process noise: the J2 model above is exact for it."""
    return make_scenario(short_arc, **{"inference.process_noise": False})


def _synthetic(scenario, psi_true, seed=5):
    times = scenario.uniform_times_s()
    fm = J2ForwardModel(scenario, times)
    pos = fm.propagate(np.asarray(psi_true)[None])[0]
    rng = np.random.default_rng(seed)
    return fm, MeasuredPositions(times, pos + rng.normal(0.0, scenario.measurements.sigma_m, pos.shape), "synthetic")


def _true_psi(scenario):
    from oed.frames import initial_state_eci

    return np.concatenate([initial_state_eci(scenario.orbit), [3.0, 25.0]])


def test_measurement_vector_order_is_eq3():
    P = np.arange(12.0).reshape(1, 4, 3)  # one member, 4 times, xyz
    assert measurement_vector(P)[0].tolist() == [0, 3, 6, 9, 1, 4, 7, 10, 2, 5, 8, 11]
    m = MeasuredPositions(np.arange(4.0), P[0])
    assert np.array_equal(measurement_vector(P[0]), m.measurement_vector())


def test_exact_model_posterior_covers_truth(exact_arc):
    sc = exact_arc
    psi_true = _true_psi(sc)
    fm, meas = _synthetic(sc, psi_true)
    post = infer(sc, meas, ensemble_size=600, seed=3, progress=False, forward=fm, chunk_size=200)
    assert post.ensemble.shape == (600, 8)
    z = (post.mean - psi_true) / post.sigma
    assert np.all(np.abs(z) < 3.5), z
    a_mu, a_sd = post.estimate("a1")
    assert a_sd < 2.0  # informative: the prior sigma is 11.5
    # NIS of the prior predictive is consistent for an exact model
    assert post.nis is not None and post.nis.dof == 3 * meas.count
    assert post.nis.lower * 0.7 < post.nis.value < post.nis.upper * 1.3
    # the posterior-mean fit is at the noise level
    assert 0.5 < post.fit["chi2"] / post.fit["measurement_components"] < 1.6
    assert post.residuals["residual_rsw_m"].shape == (meas.count, 3)
    # reproducible
    again = infer(sc, meas, ensemble_size=600, seed=3, progress=False, forward=fm, chunk_size=200)
    assert np.array_equal(post.ensemble, again.ensemble)


def test_posterior_files_roundtrip(tmp_path, exact_arc):
    sc = exact_arc
    fm, meas = _synthetic(sc, _true_psi(sc))
    post = infer(sc, meas, ensemble_size=100, seed=1, progress=False, forward=fm)
    files = post.write(tmp_path)
    d = read_json(files["posterior"])
    for key in ("parameters", "mean", "sigma", "correlation", "ensemble_size", "wall_time_s", "quantiles", "nis",
                "seed", "scenario", "estimates", "prior"):
        assert key in d
    assert d["ensemble_size"] == 100 and d["scenario"] == "short-arc" and d["seed"] == 1
    assert d["quantiles"]["levels"] == [0.025, 0.16, 0.5, 0.84, 0.975]
    back = read_posterior(tmp_path)
    assert np.allclose(back.ensemble, post.ensemble, rtol=0, atol=0)
    assert back.parameters == post.parameters
    from inference.workflows.plots import write_figures

    figs = write_figures(post, tmp_path, truth={"a1": 25.0, "drag": 3.0}, sigma_m=3.3,
                         segments_s=sc.maneuver.segments_s)
    assert set(figs) == {"marginals", "thrust_drag", "residuals"}
    assert all(p.stat().st_size > 1000 for p in figs.values())


def test_bad_inputs_name_the_input(exact_arc, single_segment):
    sc = exact_arc
    fm, meas = _synthetic(sc, _true_psi(sc))
    with pytest.raises(ValueError, match="ensemble size"):
        infer(sc, meas, ensemble_size=1, forward=fm, progress=False)
    with pytest.raises(ValueError, match="seed"):
        infer(sc, meas, ensemble_size=10, seed=-1, forward=fm, progress=False)
    with pytest.raises(ValueError, match="method"):
        infer(sc, meas, ensemble_size=10, method="mcmc", forward=fm, progress=False)
    # data of this orbit checked against another scenario's orbit
    with pytest.raises(ValueError, match="do not belong to scenario"):
        infer(single_segment, meas, ensemble_size=10, forward=fm, progress=False)
    # times beyond the maneuver
    late = MeasuredPositions(meas.times_s + 3 * 3600.0, meas.positions_m, "late")
    with pytest.raises(ValueError, match="outside the maneuver"):
        infer(sc, late, ensemble_size=10, forward=fm, progress=False)


# --------------------------------------------------------------------------------------
# with the real forward model and brahe truth
# --------------------------------------------------------------------------------------


def _real_forward_available():
    try:
        import inference.dynamics.propagator  # noqa: F401
        import inference.noise.kernels  # noqa: F401
    except ImportError:
        return False
    return True


needs_forward = pytest.mark.skipif(not _real_forward_available(), reason="inference.dynamics.propagator not available")

# degree 30: the Gaussian-process kernel of seed 000 Table 3 describes the 30-vs-70
# truncation error; at degree 10 the model error is larger than the kernel and the NIS
# flags it (measured: thrust 27.0 +/- 0.8, drag 3.9 vs 2.3, NIS 154 > 80)
E2E_DEGREE = 30
E2E_STEP_S = 30.0


@needs_forward
def test_end_to_end_recovers_thrust_on_brahe_data(simulated_arc):
    sc, truth = simulated_arc
    post = infer(sc, truth.measurements(), ensemble_size=300, seed=2, progress=False,
                 degree=E2E_DEGREE, step_s=E2E_STEP_S)
    a_mu, a_sd = post.estimate("a1")
    assert abs(a_mu - 25.0) < 3 * a_sd, (a_mu, a_sd)
    assert a_sd < 4.0
    d_mu, d_sd = post.estimate("drag")
    assert abs(d_mu - truth.mean_along_track_drag_um_s2) < 3 * d_sd
    assert np.linalg.norm(post.mean[:3] - truth.initial_state[:3]) < 20.0
    assert post.nis.consistent, post.nis


@needs_forward
def test_cli_infer_writes_files(tmp_path, simulated_arc, make_scenario, short_arc):
    from oed.cli import inference_commands as commands

    _, truth = simulated_arc
    toml = tmp_path / "short.toml"  # the short arc as a file, without [prior] and min_spacing_min
    toml.write_text(tomli_w.dumps(make_scenario(short_arc, prior=None, **{"measurements.min_spacing_min": None}).raw))
    csv = write_measurements_csv(tmp_path / "measurements.csv", truth.times_s, truth.measured_positions_m)
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    commands.register(sub)
    out = tmp_path / "out"
    args = parser.parse_args(["infer", str(toml), str(csv), "--ensemble", "120", "--seed", "4", "--degree",
                              str(E2E_DEGREE), "--step", str(E2E_STEP_S), "--no-progress", "--out", str(out)])
    assert args.handler(args) == 0
    for f in ("posterior.json", "posterior_ensemble.csv", "posterior_marginals.png", "thrust_drag_scatter.png",
              "fit_residuals.png"):
        assert (out / f).stat().st_size > 0, f
    d = read_json(out / "posterior.json")
    assert d["ensemble_size"] == 120 and d["parameters"][-1] == "a1"
    bad = parser.parse_args(["infer", str(toml), str(csv), "--ensemble", "1", "--out", str(out)])
    with pytest.raises(ValueError, match="--ensemble"):
        bad.handler(bad)
    bad = parser.parse_args(["infer", str(toml), str(csv), "--seed", "-3", "--out", str(out)])
    with pytest.raises(ValueError, match="--seed"):
        bad.handler(bad)
    bad = parser.parse_args(["infer", "single-segment", str(csv), "--ensemble", "10", "--out", str(out)])
    with pytest.raises(ValueError):
        bad.handler(bad)


def test_es_mda_on_exact_model_covers_truth(exact_arc):
    sc = exact_arc
    psi_true = _true_psi(sc)
    fm, meas = _synthetic(sc, psi_true)
    post = infer(sc, meas, ensemble_size=400, seed=3, progress=False, forward=fm, method="es-mda", iterations=3)
    z = (post.mean - psi_true) / post.sigma
    assert np.all(np.abs(z) < 3.5), z
    assert post.extra["iterations"] == 3 and "propagation_3_s" in post.timings_s
    assert post.fit["chi2"] / post.fit["measurement_components"] < 1.6
    with pytest.raises(ValueError, match="iterations"):
        infer(sc, meas, ensemble_size=10, forward=fm, method="es-mda", iterations=0, progress=False)


@needs_forward
def test_every_method_writes_the_same_posterior_schema(tmp_path, simulated_arc):
    from inference.estimation.fit import FIT_KEYS
    from inference.estimation.methods import METHODS
    from inference.estimation.posterior import POSTERIOR_KEYS
    from inference.estimation.settings import ensemble_floor

    sc, truth = simulated_arc
    meas = truth.measurements()
    d3 = 3 * meas.count
    members = ensemble_floor(d3, 8)
    docs, posts = {}, {}
    for method in METHODS:
        posts[method] = infer(sc, meas, ensemble_size=members, seed=1, method=method, progress=False,
                              degree=E2E_DEGREE, step_s=E2E_STEP_S, iterations=2)
        docs[method] = read_json(posts[method].write(tmp_path / method)["posterior"])
    assert set(METHODS) == {"ensemble", "es-mda", "ies", "linearized", "batch"}
    for method, d in docs.items():
        assert tuple(d) == POSTERIOR_KEYS, method
        assert set(d["fit"]) == set(FIT_KEYS), method
        assert set(d["prior"]) == set(docs["ensemble"]["prior"]), method
        assert d["method"] == method
        # the verdict, the thrust in mN (F = m a) and the prior named, for every method
        assert d["verdict"]["level"] in ("consistent", "conservative", "over-confident", "FAILED"), method
        assert d["thrust_mN"]["a1"]["value"] == pytest.approx(sc.spacecraft.mass_kg * d["estimates"]["a1"]["mean"]
                                                              * 1e-3, rel=1e-12)
        assert d["prior"]["summary"].startswith("[inference] (seed 000 Section 6)")
        # chi^2 per degree of freedom and its band: dof = 3m - 8 free parameters
        f = d["fit"]
        assert f["dof"] == d3 - 8 and f["measurement_components"] == d3
        assert f["chi2_per_dof"] == pytest.approx(f["chi2"] / f["dof"], rel=1e-12)
        lo, hi = f["chi2_per_dof_bounds_95"]
        k = f["dof"]  # Wilson-Hilferty: chi2_p / k ~ (1 - 2/(9k) + z_p sqrt(2/(9k)))^3
        wh = [(1 - 2 / (9 * k) + z * np.sqrt(2 / (9 * k))) ** 3 for z in (-1.959964, 1.959964)]
        np.testing.assert_allclose([lo, hi], wh, rtol=2e-3)
    # the ensemble methods: members and NIS; the Gauss-Newton fits: neither
    assert docs["ensemble"]["ensemble_size"] == docs["es-mda"]["ensemble_size"] == members
    assert docs["linearized"]["ensemble_size"] is None and docs["batch"]["ensemble_size"] is None
    assert docs["linearized"]["nis"] is None and docs["batch"]["nis"] is None
    # both ensemble methods start from the same seeded prior predictive, so their NIS is the same
    assert docs["ensemble"]["nis"]["value"] == docs["es-mda"]["nis"]["value"]
    assert docs["ensemble"]["nis"]["dof"] == d3
    # iteration history where there is one
    assert docs["ensemble"]["history"] is None
    assert [h["iteration"] for h in docs["es-mda"]["history"]] == [1, 2]
    assert len(docs["linearized"]["history"]) == 2 and len(docs["batch"]["history"]) == 1
    # chi^2 in the metric sigma^2 I, recomputed from the residual arrays
    sigma = sc.measurements.sigma_m
    for method in ("ensemble", "es-mda", "batch"):
        r = posts[method].residuals["residual_m"]
        assert docs[method]["fit"]["chi2"] == pytest.approx(np.sum((r / sigma) ** 2), rel=1e-9), method
        assert docs[method]["fit"]["residual_rms_m"] == pytest.approx(np.sqrt(np.mean(r**2)), rel=1e-12)
    # the Gauss-Newton posterior reads back with its exact (not sampled) moments
    back = read_posterior(tmp_path / "linearized")
    assert back.ensemble_size is None and back.history == docs["linearized"]["history"]
    np.testing.assert_allclose(back.sigma, posts["linearized"].sigma, rtol=1e-12)
