"""The empirical modelling-error covariance (:mod:`inference.noise.empirical`): windows against
closed-form step averages, the factor against the mean of the windows' outer products (NumPy),
the linearised R, the kernel check's prediction and the ensemble's member noise against the
same windows, the file round trip and the errors a user meets."""

from __future__ import annotations


import numpy as np
import pytest

from inference.noise.empirical import ErrorArcs, covariance_factor, scenario_error_arcs, window_covariance
from oed.scenario import ScenarioError


def _arcs(seed=0, arcs=2, hours=2.0):
    """Smooth synthetic RSW errors: sinusoids at 0.3-2 cpr of a 5400 s orbit, random phases, white noise."""
    from conftest import synthetic_error_arcs

    return synthetic_error_arcs(seed, arcs, hours, amplitude=(0.2, 1.0), period_s=5400.0, noise=0.05)


def test_windows_are_the_step_averages_of_each_shifted_window():
    t = np.arange(0.0, 7200.0 + 1e-9, 5.0)
    x = np.column_stack([1.0 + 1e-3 * t, -2.0 + 0 * t, 3e-4 * t])  # linear: the trapezoid is exact
    arcs = ErrorArcs(np.stack([x, 2 * x]), 5.0)
    nodes = np.array([0.0, 60.0, 600.0, 3600.0])
    w = arcs.windows(nodes, shift_s=600.0)
    shifts = np.arange(0.0, 3600.0 + 1e-9, 600.0)
    assert w.shape == (2 * shifts.size, 3, 3)
    mid = 0.5 * (nodes[1:] + nodes[:-1])
    for i, u in enumerate(shifts):
        exact = np.column_stack([1.0 + 1e-3 * (mid + u), np.full(3, -2.0), 3e-4 * (mid + u)])
        np.testing.assert_allclose(w[i], exact, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(w[shifts.size + i], 2 * exact, rtol=1e-12, atol=1e-12)


def _block(v):
    """NumPy re-derivation: mean v v^T with the in-plane x cross-track terms zeroed."""
    C = v.T @ v / v.shape[0]
    axis = np.arange(C.shape[0]) % 3
    C[(axis[:, None] == 2) != (axis[None, :] == 2)] = 0.0
    return C


def test_covariance_is_the_mean_outer_product_of_the_windows():
    arcs = _arcs()
    nodes = np.arange(0.0, 3600.0 + 1e-9, 300.0)
    S = window_covariance(arcs, nodes, shift_s=300.0)
    w = arcs.windows(nodes, shift_s=300.0)
    assert w.shape == (2 * 13, 12, 3)  # 2 arcs x 13 shifts of 300 s over the spare hour
    v = w.reshape(w.shape[0], -1)       # row 3k + axis, as the noise columns
    np.testing.assert_allclose(S, _block(v), rtol=1e-12, atol=1e-14)
    assert S[3 * 2 + 1, 3 * 5] != 0.0 and S[3 * 2 + 1, 3 * 5 + 2] == 0.0  # along x radial kept, x cross-track not
    F = covariance_factor(S)            # rank 26 < 36: the jitter or the eigen-decomposition
    np.testing.assert_allclose(F @ F.T, S, atol=1e-8 * np.abs(S).max())


def test_a_window_length_makes_every_grid_take_the_same_windows():
    """With ``window_s`` a grid that ends early (fixes stop before the arc's end) averages the
    same windows as the whole arc's grid: its step averages are the first steps of those."""
    x = _arcs(hours=3.0).series_um_s2
    arcs = ErrorArcs(x, 5.0, window_s=3600.0)
    full = arcs.windows(np.arange(0.0, 3600.0 + 1e-9, 300.0), shift_s=600.0)
    part = arcs.windows(np.arange(0.0, 1800.0 + 1e-9, 300.0), shift_s=600.0)
    assert full.shape == (2 * 13, 12, 3) and part.shape == (2 * 13, 6, 3)
    np.testing.assert_allclose(part, full[:, :6], rtol=1e-12)
    assert ErrorArcs(x, 5.0).windows(np.arange(0.0, 1800.0 + 1e-9, 300.0), shift_s=600.0).shape[0] == 2 * 16
    with pytest.raises(ValueError, match="windows of 1 h, the step grid 1.5 h"):
        arcs.windows(np.array([0.0, 5400.0]))
    with pytest.raises(ValueError, match="window_s: expected a window length"):
        ErrorArcs(x, 5.0, window_s=4 * 3600.0)


def test_bad_inputs_and_the_file_round_trip(tmp_path):
    with pytest.raises(ValueError, match=r"series_um_s2: expected \(arcs, samples, 3\)"):
        ErrorArcs(np.zeros((10, 3)), 5.0)
    with pytest.raises(ValueError, match="step_s: expected a positive"):
        ErrorArcs(np.zeros((1, 10, 3)), 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        ErrorArcs(np.full((1, 10, 3), np.nan), 5.0)
    arcs = _arcs(hours=1.0)
    with pytest.raises(ValueError, match="recalibrate with arcs at least as long"):
        arcs.windows(np.array([0.0, 7200.0]))
    with pytest.raises(ValueError, match="increasing step grid"):
        arcs.windows(np.array([0.0, 0.0]))
    path = arcs.save(tmp_path / "e.npz")
    back = ErrorArcs.load(path)
    np.testing.assert_allclose(back.series_um_s2, arcs.series_um_s2, rtol=1e-6, atol=1e-6)  # float32 on disk
    assert back.step_s == 5.0 and back.raan_deg == arcs.raan_deg and back.window_s is None
    assert ErrorArcs.load(ErrorArcs(arcs.series_um_s2, 5.0, window_s=1800.0).save(tmp_path / "w.npz")).window_s == 1800.0
    with pytest.raises(FileNotFoundError, match="no file"):
        ErrorArcs.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not an error-series file"):
        ErrorArcs.load(tmp_path / "other.npz")


@pytest.fixture
def empirical_arc(make_scenario, tmp_path):
    """A 1 h arc of the seed 000 orbit whose modelling error is the synthetic arcs' (2 h each)."""
    path = _arcs(hours=2.0).save(tmp_path / "arcs.npz")
    sc = make_scenario(name="emp-arc", **{"maneuver.duration_h": 1.0, "maneuver.segments_h": [[0.0, 0.5]],
                                          "measurements.interval_min": 10.0, "inference.error_series": str(path)})
    return sc, path


def test_scenario_key_resolves_relative_paths_and_refuses_conflicts(make_scenario, tmp_path, empirical_arc):
    import tomli_w

    from oed.scenario import load_scenario

    sc, path = empirical_arc
    assert sc.inference.error_series == str(path) and scenario_error_arcs(sc).series_um_s2.shape[0] == 2
    doc = dict(sc.raw)
    doc["inference"] = {**doc["inference"], "error_series": "arcs.npz"}
    (tmp_path / "s.toml").write_text(tomli_w.dumps(doc))
    assert load_scenario(tmp_path / "s.toml").inference.error_series == str(path.resolve())
    with pytest.raises(ScenarioError, match="kernel = 'empirical' calibrates"):
        make_scenario(**{"inference.kernel": "empirical", "inference.gp_scale_um_s2": [1.0, 1.0, 1.0]})
    missing = make_scenario(**{"inference.error_series": str(tmp_path / "none.npz")})
    with pytest.raises(FileNotFoundError, match="inference.error_series"):
        scenario_error_arcs(missing)


def test_a_scenario_without_a_kernel_gets_the_empirical_covariance_of_its_orbit():
    """The default: no ``kernel`` and no ``gp_*`` key -> "empirical"; ``gp_*`` keys -> "explicit";
    the built-ins pin "explicit" (seed 000 Table 3, the seeds' reproductions)."""
    import copy

    from oed.scenario import load_scenario, scenario_from_dict

    base = load_scenario("seed000-example")
    assert base.inference.kernel == "explicit"
    doc = copy.deepcopy(base.raw)
    del doc["inference"]["kernel"]
    assert scenario_from_dict(doc).inference.kernel == "empirical"
    doc["inference"]["gp_scale_um_s2"] = [1.0, 1.0, 1.0]
    assert scenario_from_dict(doc).inference.kernel == "explicit"
    del doc["inference"]
    assert scenario_from_dict(doc).inference.kernel == "empirical"
    for name in ("single-segment", "three-segment", "three-segment-a2", "seed000-calibrated"):
        assert load_scenario(name).inference.kernel == "explicit", name


def test_linearised_covariance_and_thrust_prediction_use_the_windows(empirical_arc):
    """R = sigma^2 I + J_n (mean v v^T) J_n^T, and the kernel check's predicted thrust variance is
    the mean of (g . v)^2 over the windows: both against NumPy on the windows themselves."""
    from inference.dynamics.linearization import Linearization
    from inference.workflows.kernel_check import thrust_functional

    sc, _ = empirical_arc
    lin = Linearization(sc, sc.uniform_times_s(), degree=4, compiled=False)
    psi = lin.nominal_psi()
    Jn = lin.noise_jacobian(psi)
    v = scenario_error_arcs(sc).windows(lin.grid.nodes_s).reshape(-1, 3 * lin.grid.n_steps)
    R = lin.noise_covariance(psi, jacobian=Jn)
    expect = Jn @ _block(v) @ Jn.T + sc.measurements.sigma_m**2 * np.eye(Jn.shape[0])
    np.testing.assert_allclose(R, expect, rtol=1e-9, atol=1e-9 * np.abs(expect).max())
    fn = thrust_functional(sc, compiled=False)
    e = np.einsum("pka,wka->pwa", fn.weights, v.reshape(v.shape[0], -1, 3))
    np.testing.assert_allclose(fn.predicted_um2_s4, np.mean(e**2, axis=1), rtol=1e-9)
    np.testing.assert_allclose(fn.predicted_cross_um2_s4[:, 0], 2 * np.mean(e[:, :, 0] * e[:, :, 1], axis=1), rtol=1e-9)
    np.testing.assert_array_equal(fn.predicted_cross_um2_s4[:, 1:], 0.0)  # in plane x cross-track: zero


def test_ensemble_members_have_the_empirical_covariance(empirical_arc):
    from inference.noise.step_noise import StepNoise

    sc, _ = empirical_arc
    starts = np.arange(0.0, 3600.0, 300.0)
    noise = StepNoise(starts, np.full(starts.size, 300.0), sc, seed=3)
    a = noise.members(range(4000))
    v = scenario_error_arcs(sc).windows(np.append(starts, 3600.0)).reshape(-1, 3 * starts.size)
    C = _block(v)
    S = np.einsum("nk,nl->kl", a.reshape(4000, -1), a.reshape(4000, -1)) / 4000
    scale = np.sqrt(np.outer(np.diag(C), np.diag(C))) + 1e-12
    assert np.max(np.abs(S - C) / scale) < 0.08  # 4000 members: s.e. of a correlation ~0.016
    np.testing.assert_array_equal(noise.members([7, 2])[0], a[7])  # member 7 whatever the batch
    np.testing.assert_allclose(noise.members([5], scale=2.0)[0], 2 * a[5])
    assert not np.allclose(noise.members([5], stream=1)[0], a[5])


def test_windows_in_batches_are_the_same_windows():
    """The covariance is summed over batches of windows (memory of one batch): the same windows in
    the same order, and the covariance equal to the mean outer product of all of them at once."""
    from conftest import synthetic_error_arcs
    from inference.noise.empirical import window_covariance

    arcs = synthetic_error_arcs(3, hours=8.0, window_s=3 * 3600.0)
    nodes = np.arange(0.0, 3 * 3600.0 + 1.0, 60.0)
    whole = arcs.windows(nodes)
    assert np.array_equal(np.concatenate(list(arcs.windows(nodes, batch=100))), whole)
    n, K = whole.shape[:2]
    v = whole[:, :, :2].reshape(n, -1)
    S = window_covariance(arcs, nodes).reshape(K, 3, K, 3)
    np.testing.assert_allclose(S[:, :2, :, :2].reshape(2 * K, 2 * K), v.T @ v / n, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(S[:, 2, :, 2], whole[:, :, 2].T @ whole[:, :, 2] / n, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("nodes", [
    np.array([0.0, 300.0, 900.0, 1200.0, 2400.0, 3600.0]),  # uneven steps on the shifts: one pass over the lags
    np.array([0.0, 300.0, 750.0, 1234.5, 3600.0]),          # thrust switches off the shifts: cut cells
    np.array([0.0, 310.0, 320.0, 900.0, 1234.5, 3500.7]),   # two in one shift cell, an end off the shifts
])
def test_uneven_grids_have_the_mean_outer_product_of_their_windows(nodes):
    arcs = _arcs(seed=4)
    S = window_covariance(arcs, nodes, shift_s=300.0)
    v = arcs.windows(nodes, shift_s=300.0)
    np.testing.assert_allclose(S, _block(v.reshape(v.shape[0], -1)), rtol=1e-11, atol=1e-14)


def test_chunk_grids_share_one_covariance_on_their_union():
    """Chunks whose switches fall at different offsets: each one's covariance averaged from the
    covariance on the union of their grids is its own (exact: a step average is the length-weighted
    mean of the sub-steps it covers)."""
    from inference.noise.empirical import coarsen_steps, union_grid

    arcs = _arcs(seed=5)
    grids = [np.array([0.0, 300.0, 420.0, 900.0, 3600.0]), np.array([0.0, 300.0, 600.0, 1777.0, 3600.0])]
    fine = union_grid(grids + [np.array([420.0 + 1e-8])])
    assert fine.tolist() == [0.0, 300.0, 420.0, 600.0, 900.0, 1777.0, 3600.0]
    S_fine = window_covariance(arcs, fine, shift_s=300.0)
    for g in grids:
        np.testing.assert_allclose(coarsen_steps(S_fine, fine, g), window_covariance(arcs, g, shift_s=300.0),
                                   rtol=1e-11, atol=1e-14)
    with pytest.raises(ValueError, match="nodes_s: every node must lie on the fine grid"):
        coarsen_steps(S_fine, fine, np.array([0.0, 500.0, 3600.0]))


def test_many_cut_cells_fall_back_to_the_windows(monkeypatch):
    """Beyond MAX_CUT_CELLS cells cut by off-shift nodes the windows are summed one by one: the
    same covariance either way."""
    from inference.noise import sliding_moments

    arcs = _arcs(seed=6)
    nodes = np.array([0.0, 310.0, 750.0, 1234.5, 2000.0, 3600.0])
    S = window_covariance(arcs, nodes, shift_s=300.0)
    monkeypatch.setattr(sliding_moments, "MAX_CUT_CELLS", 1)
    assert sliding_moments.sliding_moments(arcs, nodes, 300.0) is None
    np.testing.assert_allclose(window_covariance(arcs, nodes, shift_s=300.0), S, rtol=1e-11, atol=1e-14)
