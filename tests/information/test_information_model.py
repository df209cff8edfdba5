"""The full-dynamics information model against independent references: finite differences
of the nonlinear forward model, the node-based linearisation, a sampled Gaussian process,
the Clohessy-Wiltshire model in its limit, and finite differences of its own gradients."""

import numpy as np
import pytest

from inference.information.design import kernel_note
from inference.information.model import FullInformationModel

ARC = {"maneuver.duration_h": 3.0, "maneuver.segments_h": [[0.25, 1.5]], "inference.gravity_degree": 8}
TAU = np.array([130.0, 1111.0, 2467.5, 4000.0, 5555.5, 7321.0, 9000.0, 10799.0])  # off the 60 s nodes


@pytest.fixture(scope="module")
def directed(make_scenario):
    """A 3 h arc of seed 000's orbit with the calibrated kernel, thrust pitched 20 deg, yawed -10 deg."""
    sc = make_scenario("seed000-calibrated", name="directed-arc", **ARC,
                       **{"maneuver.thrust_pitch_deg": [20.0], "maneuver.thrust_yaw_deg": [-10.0]})
    return sc, FullInformationModel(sc)


def _rows(positions):
    """(N, m, 3) -> (N, 3m) in seed 000 Eq. 3 order."""
    return np.transpose(positions, (0, 2, 1)).reshape(positions.shape[0], -1)


def test_sensitivity_matches_finite_differences_of_the_nonlinear_model(make_scenario):
    """Degree 2: above it the variational step holds the higher-degree field over the step
    (its Jacobian omits that part's gradient, 3e-4 relative at degree 8)."""
    from inference.dynamics.propagator import ForwardModel

    sc = make_scenario("seed000-calibrated", name="directed-arc-j2", **dict(ARC, **{"inference.gravity_degree": 2}),
                       **{"maneuver.thrust_pitch_deg": [20.0], "maneuver.thrust_yaw_deg": [-10.0]})
    fm = FullInformationModel(sc)
    H = fm.sensitivity(TAU)
    fwd = ForwardModel(sc, TAU, degree=2)
    psi = fm.dense.nominal_psi
    steps = np.array([1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3, 0.1, 0.1])
    rows = np.vstack([psi + s * e for s, e in zip(steps, np.eye(8))] + [psi - s * e for s, e in zip(steps, np.eye(8))])
    pos = _rows(fwd.propagate(rows))
    fd = (pos[:8] - pos[8:]).T / (2 * steps)
    err = np.abs(H - fd).max(axis=0) / np.abs(fd).max(axis=0)
    # the thrust column's switches are one-step ramps (C1 in the switch times): 2.3e-5
    assert err[:7].max() < 1e-6 and err[7] < 1e-4, dict(zip(fm.names, err))
    # the thrust column points along the planned direction: an along-track model misses it
    along = FullInformationModel(sc).sensitivity(TAU, angles_deg=[[0.0, 0.0]])[:, 7]
    assert np.abs(along - fd[:, 7]).max() > 0.02 * np.abs(fd[:, 7]).max()   # 4.5 % measured


GEOMETRIES = {
    # calibrated deq kernel + bands, 3 h, pitched/yawed thrust starting after the epoch
    "calibrated-directed-3h": ("seed000-calibrated", dict(ARC, **{"maneuver.thrust_pitch_deg": [20.0],
                                                                 "maneuver.thrust_yaw_deg": [-10.0]})),
    # seed 001's 425 km circular orbit, another epoch, seed 000's EQ kernel, 6 h, a mid-arc segment
    "single-eq-6h-2024": ("single-segment", {"maneuver.duration_h": 6.0, "maneuver.segments_h": [[1.0, 3.0]],
                                             "maneuver.true_acceleration_um_s2": [10.0], "inference.gravity_degree": 8,
                                             "orbit.epoch": "2024-06-01T12:00:00Z", "measurements.count": 25}),
}


@pytest.fixture(scope="module")
def error_file(tmp_path_factory):
    """Synthetic calibration arcs (two of 6 h): 0.3-2 cpr sinusoids, radial and along-track correlated."""
    from conftest import synthetic_error_arcs

    arcs = synthetic_error_arcs(3, amplitude=(0.5, 3.0), along_from_radial=-0.6, window_s=3 * 3600.0)
    return str(arcs.save(tmp_path_factory.mktemp("emp") / "arcs.npz"))


@pytest.mark.parametrize("geometry", list(GEOMETRIES) + ["empirical-3h"])
def test_posterior_matches_the_node_based_linearisation(make_scenario, geometry, request):
    """Independent path: the Linearization at the measurement times themselves (no
    interpolation; R by the backward recursion of its own steps) and a NumPy posterior.
    ``empirical-3h``: the empirical covariance of synthetic error arcs (each path takes the
    step averages of the same windows on its own grid)."""
    from inference.dynamics.linearization import Linearization

    if geometry == "empirical-3h":
        base, overrides = "seed000-example", dict(ARC, **{"inference.error_series": request.getfixturevalue("error_file")})
    else:
        base, overrides = GEOMETRIES[geometry]
    sc = make_scenario(base, name=geometry, **overrides)
    fm = FullInformationModel(sc)
    tau = np.sort(np.random.default_rng(2).uniform(0.0, sc.maneuver.duration_s, 12))
    lin = Linearization(sc, tau, degree=8)
    psi = lin.nominal_psi()
    _, J, _ = lin.evaluate(psi)
    R = lin.noise_covariance(psi)
    keep = [lin.parameter_names.index(n) for n in fm.names]
    F = fm.prior_information + J[:, keep].T @ np.linalg.solve(R, J[:, keep])
    ref = np.sqrt(np.diag(np.linalg.inv(F)))
    got = np.sqrt(np.diag(fm.covariance(tau)))
    assert np.allclose(got, ref, rtol=1e-3), (got / ref - 1)   # 2e-5 measured
    # and the modelling error matters here (so the comparison can fail)
    white = np.sqrt(np.diag(FullInformationModel(sc, modelling_error=False).covariance(tau)))
    assert white[-1] < 0.9 * ref[-1]                             # 0.84 with 33 m GPS noise


def test_measurement_covariance_matches_a_sampled_gaussian_process(directed):
    from inference.dynamics.propagator import ForwardModel
    from inference.noise.step_noise import StepNoise

    sc, fm = directed
    fwd = ForwardModel(sc, TAU, degree=8)
    n = 3000
    noise = StepNoise(fwd.noise_times_s(), fwd.step_lengths_s, sc, seed=11).members(range(n))
    pos = _rows(fwd.propagate(np.tile(fm.dense.nominal_psi, (n, 1)), noise))
    sample = np.cov(pos, rowvar=False)
    model = fm.measurement_covariance(TAU) - sc.measurements.sigma_m**2 * np.eye(3 * TAU.size)
    d = np.sqrt(np.diag(model))
    assert d.max() > 1.0                                   # metres of modelling error: a real test
    ratio = np.diag(sample) / np.diag(model)
    big = d > 0.1 * d.max()
    assert np.all(np.abs(ratio[big] - 1) < 0.12), ratio   # sampling error of a variance: 2.6 % (1 sigma)
    corr_s = sample / np.outer(np.sqrt(np.diag(sample)), np.sqrt(np.diag(sample)))
    corr_m = model / np.outer(d, d)
    assert np.abs(corr_s - corr_m)[np.ix_(big, big)].max() < 0.1


def _cw_oscillation(t, start, end, n):
    """What seed 001's Eqs. 4-5 (the secular terms) leave out of the exact CW response to a
    constant along-track acceleration on [start, end]: ``-2/n^2 sin(n u)`` radial and
    ``4/n^2 (1 - cos(n u))`` along-track per m/s^2, superposed at switch-on and switch-off."""
    def f(u):
        u = np.maximum(u, 0.0)
        return np.stack([-2.0 / n**2 * np.sin(n * u), 4.0 / n**2 * (1 - np.cos(n * u))], axis=1)
    return (f(t - start) - f(t - end)) * 1e-6


def test_cw_limit(make_scenario):
    """Two-body dynamics, a circular orbit, no modelling error: the radial and along-track
    rows of the full model are seed 001's Clohessy-Wiltshire model, Eq. 3 for the initial
    state and Eqs. 4-5 plus their oscillating terms for drag (decelerating) and thrust."""
    from oed.design.linear_model import measurement_matrix
    from oed.frames import rsw_basis

    sc = make_scenario("seed000-example", name="cw-limit", **dict(ARC, **{
        "inference.gravity_degree": 0, "inference.process_noise": False, "orbit.eccentricity": 0.0,
        "maneuver.true_acceleration_um_s2": [0.0]}))
    fm = FullInformationModel(sc)
    tau = np.linspace(0.0, sc.maneuver.duration_s, 13)[1:]
    H = fm.sensitivity(tau)                                  # (3m, 8) inertial
    m = tau.size
    Hx = H.reshape(3, m, -1).transpose(1, 0, 2)              # (m, xyz, p)
    x0 = fm.dense.nominal_psi[:6]
    from inference.dynamics.linearization import Linearization

    lin = Linearization(sc, tau, degree=0, compiled=False)
    ref_pos = lin.evaluate(lin.nominal_psi())[0]
    ref_vel = lin.trajectory(lin.nominal_psi())[lin.grid.measurement_index, 3:]
    M = rsw_basis(ref_pos, ref_vel)                          # (m, RSW, xyz)
    Hl = np.einsum("mij,mjp->mip", M, Hx)                    # RSW components
    # local initial deviations [dr0, ds0, dvr0, dvs0] -> inertial initial state
    M0 = rsw_basis(x0[:3], x0[3:])
    omega = np.cross(x0[:3], x0[3:]) / np.dot(x0[:3], x0[:3])
    T = np.zeros((6, 4))
    T[:3, 0], T[:3, 1] = M0[0], M0[1]
    T[3:, 0], T[3:, 1] = np.cross(omega, M0[0]), np.cross(omega, M0[1])
    T[3:, 2], T[3:, 3] = M0[0], M0[1]
    full = np.concatenate([Hl[:, :, :6] @ T, Hl[:, :, 6:]], axis=2)   # (m, RSW, 4 + drag + a1)
    cw = measurement_matrix(tau, sc.maneuver.segments_s, sc.maneuver.duration_s,
                            np.linalg.norm(x0[:3]), True)
    cw = np.stack([cw[:m], cw[m:]], axis=1)                 # (m, [R, S], p)
    n = np.sqrt(3.986004415e14 / np.dot(x0[:3], x0[:3]) ** 1.5)
    T, (a, b) = sc.maneuver.duration_s, sc.maneuver.segments_s[0]
    exact = cw.copy()
    exact[:, :, 4] -= _cw_oscillation(tau, 0.0, T + 1.0, n)
    exact[:, :, 5] += _cw_oscillation(tau, a, b, n)
    err = np.abs(full[:, :2] - exact).max(axis=(0, 1)) / np.abs(exact).max(axis=(0, 1))
    # drag acts along -v_rel (the atmosphere co-rotates, Eq. 9 of seed 000): its along-track
    # part is cos(angle to v) ~ 1 - 7e-4 on this orbit; everything else is CW to rounding
    # (and the thrust's one-step switch ramps, 3e-5)
    assert err[:4].max() < 1e-9 and err[4] < 2e-3 and err[5] < 1e-4, err
    secular = np.abs(full[:, :2] - cw).max(axis=(0, 1)) / np.abs(cw).max(axis=(0, 1))
    assert secular[4:].min() > 0.01                         # Eqs. 4-5 alone: 3.6 % and 6.1 % over 3 h
    cross = np.abs(full[:, 2]).max(axis=0) / np.abs(full).max()
    assert np.delete(cross, 4).max() < 1e-9 and cross[4] < 1e-4   # in plane, but drag's v_rel leaves it


@pytest.mark.parametrize("criterion", ["A", "D"])
def test_gradients_match_finite_differences(directed, criterion):
    _sc, fm = directed
    tau = TAU[1:-1]
    seg = np.array([[1234.5, 5432.1]])
    ang = np.array([[15.0, -8.0]])
    idx = [fm.names.index("a1"), fm.names.index("drag")]
    ev = fm.evaluate(tau, seg, ang, idx=idx, criterion=criterion, gradient=True)

    def f(t=tau, s=seg, a=ang):
        return fm.evaluate(t, s, a, idx=idx, criterion=criterion).value

    for i in range(tau.size):
        e = np.zeros_like(tau)
        e[i] = 0.05
        assert ev.d_tau[i] == pytest.approx((f(t=tau + e) - f(t=tau - e)) / 0.1, rel=2e-3, abs=1e-12)
    for k in range(2):
        e = np.zeros_like(seg)
        e[0, k] = 0.5                                        # within one 60 s step: the derivative is smooth there
        assert ev.d_segments[0, k] == pytest.approx((f(s=seg + e) - f(s=seg - e)) / 1.0, rel=2e-3)
        e = np.zeros_like(ang)
        e[0, k] = 1e-3
        assert ev.d_angles[0, k] == pytest.approx((f(a=ang + e) - f(a=ang - e)) / np.radians(2e-3), rel=1e-4)


def test_seed000_kernel_is_announced(builtin):
    note = kernel_note(builtin("seed000-example"))
    assert note["source"].startswith("seed 000 Table 3") and "calibrate" in note["message"]
    assert kernel_note(builtin("seed000-calibrated"))["source"] == "scenario [inference]"
