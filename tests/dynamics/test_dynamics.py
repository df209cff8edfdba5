"""Eq. 9 dynamics (seed 000) and the ensemble forward model against brahe."""

import numpy as np
import pytest

brahe = pytest.importorskip("brahe")

from inference.dynamics.grid import integration_grid  # noqa: E402
from inference.dynamics.linearization import Linearization  # noqa: E402
from inference.dynamics.propagator import ForwardModel  # noqa: E402
from inference.truth.forces import ForceToggles  # noqa: E402
from inference.truth.thrust import propagate_piecewise, thrust_control  # noqa: E402
from oed.frames import (  # noqa: E402
    EarthRotation,
    brahe_epoch,
    initial_state_eci,
    thrust_frame_rsw,
)

H = 3600.0


@pytest.fixture(scope="module")
def one_hour_firing(make_scenario):
    """Seed 000's 16 h example with the thrust on for the first hour only."""
    return make_scenario("seed000-example", **{"maneuver.segments_h": [[0.0, 1.0]]})


def _brahe_positions(scenario, times_s, degree=30, thrust=None):
    """brahe RKN12(10) (high precision) with JGM-3 degree/order ``degree`` only; stops at
    every time (its dense output between steps is not accurate to the metre) and, with a
    ``thrust`` (:func:`inference.truth.thrust.thrust_control`), restarts at every switch
    (:func:`inference.truth.thrust.propagate_piecewise`)."""
    brahe.initialize_eop()
    e0 = brahe_epoch(scenario.orbit.epoch)
    force = brahe.ForceModelConfig(gravity=brahe.GravityConfiguration(
        degree=degree, order=degree, model_type=brahe.GravityModelType.JGM3))
    trajectory = propagate_piecewise(e0, initial_state_eci(scenario.orbit), force, np.array([4.0, 0.1, 1.0, 0.1, 1.0]),
                                     times_s, thrust, brahe.NumericalPropagationConfig.high_precision())
    return np.array([trajectory.state(t)[:3] for t in times_s])


# ------------------------------------------------------------------------------ grid
def test_grid_hits_measurements_and_switches():
    g = integration_grid([0.0, 700.0, 1234.5, 3000.0], [[100.0, 1000.0]], 60.0)
    assert g.nodes_s[0] == 0.0 and g.nodes_s[-1] == 3000.0
    assert np.all(g.step_s <= 60.0 + 1e-12) and np.all(g.step_s > 0)
    np.testing.assert_allclose(g.nodes_s[g.measurement_index], [0.0, 700.0, 1234.5, 3000.0])
    assert 100.0 in g.nodes_s and 1000.0 in g.nodes_s
    on_t = g.nodes_s[:-1][g.thrust_on[:, 0] == 1]
    assert on_t.min() == 100.0 and on_t.max() < 1000.0
    with pytest.raises(ValueError, match="measurement_times_s"):
        integration_grid([-1.0, 10.0], [[0, 1]], 60.0)
    with pytest.raises(ValueError, match=r"measurement_times_s\[1\]: time goes backwards: 700 s after 3000 s"):
        integration_grid([3000.0, 700.0], [[0, 1]], 60.0)
    with pytest.raises(ValueError, match="step_s"):
        integration_grid([10.0], [[0, 1]], 0.0)


# ------------------------------------------------------------------------------ forward model
@pytest.fixture(scope="module")
def gravity_only(one_hour_firing):
    """Degree 30, 6 h, 10-min measurements, our default integrator (VM, no compile)."""
    s = one_hour_firing
    t = np.arange(0.0, 6 * H + 1, 600.0)
    fm = ForwardModel(s, t, degree=30, compiled=False)
    return s, t, fm


def test_gravity_only_vs_brahe_6h(gravity_only):
    s, t, fm = gravity_only
    psi = np.concatenate([initial_state_eci(s.orbit), [0.0, 0.0]])[None]
    ours = fm.propagate(psi)[0]
    ref = _brahe_positions(s, t)
    err = np.linalg.norm(ours - ref, axis=1)
    assert err.max() < 0.05  # measured 0.009 m over 6 h (DOP853, 60 s, gauss2 split gravity)


@pytest.fixture(scope="module")
def two_hours(one_hour_firing):
    """Thrust segment [0, 1] h of a 2-h arc, degree 30, VM."""
    s = one_hour_firing
    t = np.arange(0.0, 2 * H + 1, 600.0)
    return s, t, ForwardModel(s, t, degree=30, compiled=False)


def test_thrust_vs_brahe(two_hours):
    """Along-track thrust 25 um/s^2 for the first hour, given to brahe's RKN12(10)
    through control_input (h_hat x r_hat, seed 000 Eq. 11), restarted at the switch."""
    s, t, fm = two_hours
    thrust = thrust_control(np.array([[0.0, H]]), np.array([25e-6]), ForceToggles())
    ref = _brahe_positions(s, t, thrust=thrust)
    x0 = initial_state_eci(s.orbit)
    ours = fm.propagate(np.array([np.concatenate([x0, [0.0, 25.0]]), np.concatenate([x0, [0.0, 0.0]])]))
    err = np.linalg.norm(ours[0] - ref, axis=1)
    assert np.linalg.norm(ours[0] - ours[1], axis=1)[-1] > 100.0  # the thrust moves it ~km
    assert err.max() < 0.05  # measured 4.1 mm (the switch inside one propagator moved brahe by 0.17 mm)


@pytest.mark.parametrize("density", ["exponential", "nrlmsise"])
def test_drag_vs_independent_integration(two_hours, make_scenario, density):
    """Drag 5 um/s^2 against v - omega x r, with the exponential density shape of the
    scenario, and with NRLMSISE-00's slow drift on top.  Reference: scipy DOP853 (rtol 1e-13)
    on brahe's gravity (accel_gravity_spherical_harmonics with our rotation) and a NumPy
    drag ``a_d exp(-(h - h_ref)/H + g(t, phi))`` with the ellipsoid altitude h and NumPy's
    Chebyshev series g in the state's own argument of latitude phi.  (brahe's control_input
    is not used here: with this velocity-dependent acceleration its RKN12(10) run differs
    from both by 3.4 m after 2 h.)"""
    from scipy.integrate import solve_ivp

    from inference.dynamics.atmosphere import FLATTENING
    from oed.constants import R_EARTH_M

    s, t, _ = two_hours
    from inference.dynamics.density_trend import latitude_phase, trend_values
    from inference.dynamics.forces import FRAME_SIZE

    fm = ForwardModel(make_scenario(s, **{"inference.drag_density": density}), t, degree=30, compiled=False)
    rot = fm.rotation
    model = brahe.GravityModel.from_model_type(brahe.GravityModelType.JGM3)
    a_d = 5e-6
    h_ref, inv_h = fm.frame[FRAME_SIZE:FRAME_SIZE + 2]
    trend = fm.frame[FRAME_SIZE + 2:]
    assert np.any(trend[1:] != 0.0) == (density == "nrlmsise")
    assert 1 / inv_h == pytest.approx(60e3, rel=0.25)  # NRLMSISE-00 at 411 km, F10.7 150
    pole = rot.omega_eci_rad_s / np.linalg.norm(rot.omega_eci_rad_s)

    def rhs(tt, x):
        r, v = x[:3], x[3:6]
        v_rel = v - np.cross(rot.omega_eci_rad_s, r)
        rn = np.linalg.norm(r)
        h = rn - R_EARTH_M * (1.0 - FLATTENING * (pole @ r / rn) ** 2)
        g = brahe.accel_gravity_spherical_harmonics(r, rot.matrix(tt), model, 30, 30)
        rho = np.exp(-(h - h_ref) * inv_h + trend_values(tt, trend, latitude_phase(r[None], v[None]))[0])
        return np.concatenate([v, g - a_d * rho * v_rel / np.linalg.norm(v_rel)])

    x0 = initial_state_eci(s.orbit)
    sol = solve_ivp(rhs, (0.0, t[-1]), x0, method="DOP853", rtol=1e-13, atol=1e-6, t_eval=t)
    ours = fm.propagate(np.array([np.concatenate([x0, [5.0, 0.0]]), np.concatenate([x0, [0.0, 0.0]])]))
    err = np.linalg.norm(ours[0] - sol.y[:3].T, axis=1)
    assert np.linalg.norm(ours[0] - ours[1], axis=1)[-1] > 50.0
    assert err.max() < 0.02  # measured 3.5 mm


def test_noise_along_track_equals_thrust(gravity_only):
    """RSW noise (0, a, 0) is the along-track thrust a: checks the RSW rotation."""
    s, t, fm = gravity_only
    x0 = initial_state_eci(s.orbit)
    K = fm.noise_shape[0]
    on = (fm.noise_times_s() < H).astype(float)
    noise = np.zeros((1, K, 3))
    noise[0, :, 1] = 25.0 * on
    a = fm.propagate(np.concatenate([x0, [0.0, 0.0]])[None], noise)
    b = fm.propagate(np.concatenate([x0, [0.0, 25.0]])[None])
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)
    # radial and cross-track noise do move it, differently
    noise2 = np.zeros((1, K, 3))
    noise2[0, :, 0] = 5.0
    noise2[0, :, 2] = 5.0
    c = fm.propagate(np.concatenate([x0, [0.0, 0.0]])[None], noise2)
    d = fm.propagate(np.concatenate([x0, [0.0, 0.0]])[None])
    assert np.linalg.norm(c - d, axis=-1).max() > 10.0


def test_ensemble_rows_independent_and_trajectory(gravity_only):
    s, t, fm = gravity_only
    x0 = initial_state_eci(s.orbit)
    psi = np.array([np.concatenate([x0, [0.0, 0.0]]),
                    np.concatenate([x0 + [5, -3, 2, 0.1, 0, -0.05], [3.0, 20.0]]),
                    np.concatenate([x0, [7.0, 40.0]])])
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 5.0, (3,) + fm.noise_shape)
    both = fm.propagate(psi, noise, chunk=2)
    for i in range(3):
        single = fm.propagate(psi[i:i + 1], noise[i:i + 1])
        np.testing.assert_allclose(both[i], single[0], rtol=0, atol=1e-9)
    traj = fm.trajectory(psi[1], noise[1])
    assert traj.shape == (fm.grid.n_steps + 1, 6)
    np.testing.assert_allclose(traj[fm.grid.measurement_index, :3], both[1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(traj[0], psi[1, :6])
    assert fm.parameter_names == ["x0", "y0", "z0", "vx0", "vy0", "vz0", "drag", "a1"]


def test_step_convergence(gravity_only):
    """Halving the step changes the 6-h positions by < 1 cm (thrust + drag on)."""
    s, t, fm = gravity_only
    fm2 = ForwardModel(s, t, degree=30, step_s=fm.step_max_s / 2, compiled=False)
    psi = np.concatenate([initial_state_eci(s.orbit), [5.0, 25.0]])[None]
    diff = np.linalg.norm(fm.propagate(psi) - fm2.propagate(psi), axis=-1).max()
    assert diff < 0.01  # measured ~2 mm


def test_bad_inputs(gravity_only):
    s, t, fm = gravity_only
    with pytest.raises(ValueError, match="psi"):
        fm.propagate(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="noise"):
        fm.propagate(np.zeros((1, 8)) + 7e6, np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match="measurement_times_s"):
        ForwardModel(s, [np.nan], degree=2, compiled=False)
    with pytest.raises(ValueError, match="method"):
        ForwardModel(s, t, degree=2, compiled=False, method="euler")
    with pytest.raises(ValueError, match="gravity_mode"):
        ForwardModel(s, t, degree=2, compiled=False, gravity_mode="sometimes")
    with pytest.raises(ValueError, match="backend"):
        ForwardModel(s, t, degree=2, compiled=False, backend="gpu")
    from inference.dynamics.simd import simd_source
    from inference.dynamics.step import rk_step_function

    with pytest.raises(ValueError, match="width"):
        simd_source(rk_step_function(2), 3)


# ------------------------------------------------------------------------------ one step, one map
def test_one_step_builder_one_map(one_hour_firing):
    """The ensemble step and the variational step (with and without the candidate effects,
    at zero) advance the state by the same discrete map; the sensitivity output is the
    Jacobian of that map (against central differences)."""
    from inference.dynamics.forces import BASE_FORCES, FORCES, active_forces
    from inference.dynamics.step import effect_layout, rk_step_function

    assert [f.name for f in active_forces(False)] == ["gravity", "drag", "thrust", "process_noise"]
    assert len(FORCES) == len(BASE_FORCES) + len(effect_layout()[0]) and all(f.candidate for f in FORCES.values()
                                                                              if f not in BASE_FORCES)
    s = one_hour_firing
    from inference.dynamics.density_trend import zero_trend

    # constant drag: no altitude term, no drift
    frame = np.concatenate([EarthRotation.from_epoch(s.orbit.epoch).frame_vector, np.zeros(2), zero_trend()])
    x0 = initial_state_eci(s.orbit)
    h, t, thr, drag, noise = 60.0, 1800.0, 25.0, 3.0, np.array([1.0, -2.0, 0.5])
    tframe = thrust_frame_rsw([30.0], [10.0])  # a pitched and yawed thrust direction
    ens = np.array(rk_step_function(8)(x0, h, t, thr * tframe[0, 0], drag, noise, frame)).ravel()
    q_dyn = effect_layout()[1]
    for effects, nq in ((False, 0), (True, q_dyn)):
        var = rk_step_function(8, variational=True, effects=effects, n_segments=1)
        P = 8 + nq
        s0 = np.zeros((6, P))
        s0[:, :6] = np.eye(6)
        p = np.concatenate([[drag, thr], np.zeros(nq)])

        def step(x, pp):
            return var(x, s0.reshape(-1, order="F"), h, t, 1.0, tframe.reshape(-1), 0.5, 1e-4, 600.0, 1.0, 1800.0,
                       -1800.0, noise, pp, frame, [0.22, 57600.0])

        x_next, s_next, A, _ = step(x0, p)
        np.testing.assert_allclose(np.array(x_next).ravel(), ens, rtol=0, atol=1e-9)
        S = np.array(s_next).reshape(P, 6).T
        np.testing.assert_allclose(S[:, :6], np.array(A).reshape(6, 6).T, rtol=0, atol=0)
        for j, d in ((0, 1.0), (4, 1e-3)):  # x0 and vy0 columns
            e = np.zeros(6)
            e[j] = d
            fd = (np.array(step(x0 + e, p)[0]) - np.array(step(x0 - e, p)[0])).ravel() / (2 * d)
            # the held Gauss-point gravity is a constant in the Jacobian: ~1e-6 relative per step
            assert np.abs(fd - S[:, j]).max() < 1e-5 * np.abs(fd).max()
        e = np.zeros(p.size)
        e[1] = 1.0  # thrust a1: column 7 of [x0, drag, a1, theta]
        fd = (np.array(step(x0, p + e)[0]) - np.array(step(x0, p - e)[0])).ravel() / 2
        np.testing.assert_allclose(S[:, 7], fd, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("name,hours", [("seed000-example", 16.0), ("single-segment", 6.0)])
def test_ensemble_and_linearization_trajectories_agree(name, hours, builtin):
    """The issue's requirement: the ensemble's trajectory (ForwardModel, compiled, zero noise)
    and the linearisation's (Linearization.evaluate) at the same psi agree to < 1 mm,
    degree 30 over the arc; measured 5.4e-7 m (16 h) and 4.1e-7 m (6 h), rounding only
    (before the one step builder: 6.5 mm and 4.9 mm, a second predictor)."""
    s = builtin(name)
    t = np.arange(0.0, hours * H + 1, 600.0)
    fm = ForwardModel(s, t, degree=30, compiled=True)
    lin = Linearization(s, t, degree=30, compiled=True)
    assert fm.compiled and lin.compiled
    psi = fm.nominal_psi()
    psi[6] = 2.0  # drag on too
    np.testing.assert_array_equal(psi, lin.nominal_psi() + np.eye(psi.size)[6] * 2.0)
    d = np.linalg.norm(fm.propagate(psi[None])[0] - lin.evaluate(psi)[0], axis=1)
    assert d.max() < 1e-4
    assert np.linalg.norm(fm.propagate(psi[None])[0, -1] - fm.propagate(fm.nominal_psi()[None])[0, -1]) > 1.0



def test_differenced_jacobian_is_the_derivative_of_the_map(builtin):
    """ForwardModel.jacobian (central differences of the propagated positions, one mapped call)
    against central differences of the linearisation's own positions (the same discrete map,
    other code): within 5e-5 of each column's norm.  The variational step's Jacobian holds the
    split gravity's Gauss-point terms constant, ~1e-6 a step: over 6 h its columns are off by
    up to ~1e-3 of their norm, which the differences do not share."""
    from oed.measurements import measurement_vector

    s = builtin("single-segment")
    t = np.arange(0.0, 6.0 * H + 1, 600.0)
    fm = ForwardModel(s, t, degree=30, compiled=True)
    lin = Linearization(s, t, degree=30, compiled=True)
    psi = fm.nominal_psi()
    psi[6] = 2.0
    steps = np.array([3.0, 3.0, 3.0, 0.5, 0.5, 0.5, 2.0] + [10.0] * (psi.size - 7)) * 1e-3
    pos, J = fm.jacobian(psi, steps)
    pos_l, J_v, _ = lin.evaluate(psi)
    assert J.shape == J_v.shape == (3 * t.size, psi.size)
    np.testing.assert_allclose(pos, pos_l, atol=1e-4)
    worst = 0.0
    for i, h in enumerate(steps):
        e = np.eye(psi.size)[i] * h
        ref = (measurement_vector(lin.evaluate(psi + e)[0]) - measurement_vector(lin.evaluate(psi - e)[0])) / (2 * h)
        n = np.linalg.norm(ref)
        assert np.linalg.norm(J[:, i] - ref) < 5e-5 * n, i       # measured <= 1.4e-5 (the maps' rounding)
        worst = max(worst, np.linalg.norm(J_v[:, i] - ref) / n)  # measured 1.0e-4 to 1.0e-3
    assert 2e-4 < worst < 5e-3, worst
    _, J2 = fm.jacobian(psi, steps[[6, 7]], columns=[6, 7])
    np.testing.assert_allclose(J2, J[:, [6, 7]], rtol=1e-12)
    with pytest.raises(ValueError, match="steps"):
        fm.jacobian(psi, np.zeros(psi.size))

# ------------------------------------------------------------------------------ no compiler
def test_no_compiler_falls_back_to_the_vm_with_one_warning(monkeypatch, caplog, tmp_path, one_hour_firing):
    """CC pointing at no compiler: one warning line naming the cost, the VM's (correct)
    numbers, no traceback; THRUST_OED_COMPILE=0 is the silent switch."""
    import logging

    from inference.dynamics.codegen import COMPILE_ENV, VM_SLOWDOWN, compiler_ready

    s = one_hour_firing
    t = np.array([0.0, 600.0, 1800.0])
    ref = ForwardModel(s, t, degree=2, compiled=False)
    psi = np.concatenate([initial_state_eci(s.orbit), [3.0, 25.0]])[None]
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    # an earlier logging.config.dictConfig (import-linter's, in tests/core/test_architecture.py)
    # disables existing loggers; a plain process has it enabled
    monkeypatch.setattr(logging.getLogger("thrust_oed"), "disabled", False)
    with caplog.at_level(logging.WARNING, logger="thrust_oed"):
        fm = ForwardModel(s, t, degree=2, compiled=True)
        lin = Linearization(s, t, degree=2, compiled=True)
    warnings = [r.getMessage() for r in caplog.records]
    assert len(warnings) == 1 and "\n" not in warnings[0], warnings
    assert "no-such-cc" in warnings[0] and VM_SLOWDOWN in warnings[0] and COMPILE_ENV in warnings[0]
    assert not fm.compiled and fm.backend == "casadi" and not lin.compiled and lin.library_path is None
    np.testing.assert_array_equal(fm.propagate(psi), ref.propagate(psi))
    np.testing.assert_allclose(lin.evaluate(psi[0])[0], ref.propagate(psi)[0], rtol=0, atol=1e-6)
    monkeypatch.delenv("CC")
    caplog.clear()
    monkeypatch.setenv(COMPILE_ENV, "0")
    with caplog.at_level(logging.WARNING, logger="thrust_oed"):
        assert not ForwardModel(s, t, degree=2, compiled=True).compiled
    assert caplog.records == []
    monkeypatch.setenv(COMPILE_ENV, "sometimes")
    with pytest.raises(ValueError, match="THRUST_OED_COMPILE: expected 0 or 1"):
        compiler_ready()


# ------------------------------------------------------------------------------ compiled path
@pytest.fixture(scope="module")
def compiled_models(tmp_path_factory, one_hour_firing):
    """Small-degree models compiled into a fresh cache dir: SIMD twice (the second from
    the cache), the CasADi map backend, and the VM reference."""
    mp = pytest.MonkeyPatch()
    mp.setenv("THRUST_OED_CACHE", str(tmp_path_factory.mktemp("cache")))
    s = one_hour_firing
    t = np.array([0.0, 900.0, 1800.0, 3600.0, 4000.0, 5400.0, 7200.0])
    models = {
        "simd": ForwardModel(s, t, degree=4, compiled=True),
        "simd_again": ForwardModel(s, t, degree=4, compiled=True),
        "casadi": ForwardModel(s, t, degree=4, compiled=True, backend="casadi"),
        "vm": ForwardModel(s, t, degree=4, compiled=False),
    }
    yield models
    mp.undo()


def test_compiled_cached_and_equal(compiled_models):
    import os

    first, second = compiled_models["simd"], compiled_models["simd_again"]
    assert first.backend == "simd" and first.compiled_now and not second.compiled_now
    assert first.library_path == second.library_path and first.library_path.exists()
    assert str(first.library_path).startswith(os.environ["THRUST_OED_CACHE"])
    vm = compiled_models["vm"]
    x0 = initial_state_eci(vm.scenario.orbit)
    rng = np.random.default_rng(0)
    psi = np.array([np.concatenate([x0 + rng.normal(0, 10, 6) * [1, 1, 1, 0.01, 0.01, 0.01],
                                    [rng.uniform(0, 7), rng.uniform(0, 40)]]) for _ in range(7)])
    noise = rng.normal(0, 5, (7,) + vm.noise_shape)
    ref = vm.propagate(psi, noise)
    # same arithmetic up to rounding (the compiled code contracts to FMA): 1e-12 relative
    for key in ("simd_again", "casadi"):
        np.testing.assert_allclose(compiled_models[key].propagate(psi, noise, chunk=3), ref, rtol=0, atol=1e-5)
    np.testing.assert_allclose(second.propagate(psi), vm.propagate(psi), rtol=0, atol=1e-5)
    with pytest.raises(ValueError, match=r"measurement_times_s\[2\]: duplicate time: 900 s"):
        ForwardModel(vm.scenario, [0.0, 900.0, 900.0], degree=4, compiled=False)  # one validator: check_times
    # the trajectory runs on the ensemble's library (no second compile), equal to propagate
    traj = second.trajectory(psi[2], noise[2])
    assert traj.shape == (second.grid.n_steps + 1, 6)
    np.testing.assert_allclose(traj[second.grid.measurement_index, :3], second.propagate(psi[2:3], noise[2:3])[0],
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(traj[second.grid.measurement_index, :3], ref[2], rtol=0, atol=1e-5)
    np.testing.assert_allclose(traj, vm.trajectory(psi[2], noise[2]), rtol=0, atol=1e-5)
    cas = compiled_models["casadi"]
    np.testing.assert_allclose(cas.trajectory(psi[2], noise[2]), traj, rtol=0, atol=1e-5)


def test_cache_refuses_repo_dir(monkeypatch):
    from pathlib import Path

    from inference.dynamics.codegen import cache_dir

    monkeypatch.setenv("THRUST_OED_CACHE", str(Path(__file__).resolve().parents[2] / "build_cache"))
    with pytest.raises(ValueError, match="THRUST_OED_CACHE"):
        cache_dir()


@pytest.mark.slow
def test_compiled_degree30_16h_vs_brahe(one_hour_firing):
    """The production configuration (compiled, degree 30, DOP853 at 60 s, gauss2) over
    seed 000's 16 h: measured 0.013 m from brahe's RKN12(10) degree-30 arc."""
    s = one_hour_firing
    t = np.arange(0.0, 16 * H + 1, 600.0)
    fm = ForwardModel(s, t, degree=30, compiled=True)
    ours = fm.propagate(np.concatenate([initial_state_eci(s.orbit), [0.0, 0.0]])[None])[0]
    err = np.linalg.norm(ours - _brahe_positions(s, t), axis=1)
    assert err.max() < 0.05
