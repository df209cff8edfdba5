"""A planned thrust direction per segment (``maneuver.thrust_pitch_deg`` / ``thrust_yaw_deg``)
flown end to end: the model (ForwardModel, Linearization) against the brahe truth, the
thrust Jacobian along the planned direction, the misalignment candidates relative to it,
and a linearised fit of brahe data recovering the thrust."""

import numpy as np
import pytest

brahe = pytest.importorskip("brahe")

from inference.dynamics.linearization import Linearization  # noqa: E402
from inference.dynamics.propagator import ForwardModel  # noqa: E402
from inference.truth.simulate import simulate_truth  # noqa: E402

DIRECTED = {"maneuver.thrust_pitch_deg": [30.0], "maneuver.thrust_yaw_deg": [10.0]}
# the truth with the model's forces only: JGM-3 to degree 30, no drag, SRP or third bodies
QUIET = {"gravity_degree": 30, "drag": False, "srp": False, "sun": False, "moon": False}


def quiet_truth_of(scenario, **toggles):
    """Noise-free brahe truth with the ``QUIET`` forces, integrated with brahe's RKN12(10)
    (``high_precision``, as the other model-vs-brahe tests; without drag).  (The truth's
    default RKF78 departs from both by 1.1 m within 1.5 h after this arc's thrust
    switch-off, along-track or directed alike.)"""
    return simulate_truth(scenario, include={**QUIET, **toggles}, noise_sigma_m=0.0,
                          propagation_config=brahe.NumericalPropagationConfig.high_precision())


@pytest.fixture(scope="module")
def directed(make_scenario, short_arc):
    """The short arc (25 um/s^2 over [0, 1.5] h of 3 h) pitched 30 deg and yawed 10 deg."""
    return make_scenario(short_arc, **DIRECTED)


@pytest.fixture(scope="module")
def quiet_truth(directed):
    return quiet_truth_of(directed)


def test_directed_model_vs_brahe(directed, short_arc, quiet_truth):
    """ForwardModel (degree 30, DOP853 at 60 s) against brahe's RKN12(10) with the same forces:
    the directed thrust agrees to cm over 3 h (measured 1.5 cm; 0.7 cm along-track on both
    sides); the along-track model of the same thrust magnitude misses that truth by
    hundreds of metres (measured 363 m)."""
    t = quiet_truth.times_s
    ref = quiet_truth.states[:, :3]
    psi = ForwardModel(directed, t, degree=30, compiled=False).nominal_psi()
    ours = ForwardModel(directed, t, degree=30, compiled=False).propagate(psi[None])[0]
    along = ForwardModel(short_arc, t, degree=30, compiled=False).propagate(psi[None])[0]
    err = np.linalg.norm(ours - ref, axis=1)
    miss = np.linalg.norm(along - ref, axis=1)
    assert err.max() < 0.05, err.max()
    assert miss.max() > 200.0, miss.max()


def test_thrust_jacobian_along_the_planned_direction(directed, short_arc):
    """Linearization's a1 column with the pitched direction equals a central difference of
    ForwardModel's positions (a1 +- 1 um/s^2; degree 2, where no gravity is held constant
    in the Jacobian: measured 6e-10 relative), and differs from the along-track column."""
    t = np.arange(0.0, 3 * 3600.0 + 1, 600.0)
    fm = ForwardModel(directed, t, degree=2, compiled=False)
    psi = fm.nominal_psi()
    e = np.zeros(psi.size)
    e[7] = 1.0
    fd = (fm.propagate((psi + e)[None])[0] - fm.propagate((psi - e)[None])[0]) / 2.0  # (m, 3) m per um/s^2
    fd_rows = fd.T.reshape(-1)  # seed 000 Eq. 3 order: x(t_1..t_m), y(..), z(..)
    _, J, _ = Linearization(directed, t, degree=2, compiled=False).evaluate(psi)
    _, J_along, _ = Linearization(short_arc, t, degree=2, compiled=False).evaluate(psi)
    col = fm.parameter_names.index("a1")
    assert np.abs(fd_rows).max() > 50.0  # ~metres per um/s^2 after 3 h
    np.testing.assert_allclose(J[:, col], fd_rows, rtol=0, atol=1e-8 * np.abs(fd_rows).max())
    assert np.abs(J_along[:, col] - fd_rows).max() > 0.1 * np.abs(fd_rows).max()


@pytest.mark.parametrize("effect,toggle,angle", [("thrust_misalignment_radial", "thrust_pitch_deg", 4.0),
                                                 ("thrust_misalignment_crosstrack", "thrust_yaw_deg", -3.0)])
def test_misalignment_candidates_rotate_the_planned_direction(directed, effect, toggle, angle):
    """The truth flies the planned pitch/yaw plus its misalignment (pitch adds to pitch, yaw
    to yaw); the model's candidate at the same angle reproduces it to cm (degree 8 on both
    sides; measured 2.9 cm pitch, 2.3 cm yaw), while the planned direction alone misses it
    by 105 m (pitch) and 23 m (yaw)."""
    truth = quiet_truth_of(directed, gravity_degree=8, **{toggle: angle})
    ref = truth.states[:, :3]
    lin = Linearization(directed, truth.times_s, effects=(effect,), degree=8, compiled=False)
    psi = lin.nominal_psi()
    err = np.linalg.norm(lin.evaluate(psi, [angle])[0] - ref, axis=1)
    miss = np.linalg.norm(lin.evaluate(psi, [0.0])[0] - ref, axis=1)
    assert err.max() < 0.05, err.max()
    assert miss.max() > 10.0, miss.max()


def test_linearized_fit_of_directed_brahe_data(make_scenario, directed, short_arc):
    """infer(..., method="linearized") on the full brahe truth (JGM-3 70x70, NRLMSISE-00,
    SRP, Sun, Moon) of the pitched and yawed short arc, measured every 5 min, recovers
    a1 = 25 um/s^2 within 3 sigma (measured 25.17 +- 0.99); the along-track model fits the
    same data as well (chi^2/dof 1.08) but with a1 = 21.89 +- 0.88, 3.5 sigma low."""
    from inference.estimation.methods import infer

    five_min = {"measurements.interval_min": 5.0, "measurements.min_spacing_min": None}
    sc = make_scenario(directed, prior=None, **five_min)
    meas = simulate_truth(sc, seed=5).measurements()
    post = infer(sc, meas, method="linearized")
    mean, sigma = post.estimate("a1")
    assert post.extra["converged"]
    assert abs(mean - 25.0) < 3 * sigma, (mean, sigma)
    assert sigma < 2.0, sigma
    along, along_sigma = infer(make_scenario(short_arc, prior=None, **five_min), meas,
                               method="linearized").estimate("a1")
    assert 25.0 - along > 2.5 * along_sigma, (along, along_sigma)
