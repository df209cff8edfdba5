"""Seed 000 Section 6 priors and the two-point velocity fit."""

import math

import numpy as np
import pytest

from inference.estimation import priors


@pytest.fixture(scope="module")
def brahe_arc():
    """Seed 000's orbit (Table 2) propagated 10 min with brahe's 20x20 gravity."""
    bh = pytest.importorskip("brahe")
    bh.initialize_eop()
    ep = bh.Epoch.from_datetime(2022, 1, 1, 0, 0, 0.0, 0.0, bh.TimeSystem.UTC)
    oe = np.array([6789048.8, 0.0003393, 51.6441, 76.2242, 119.8379, 30.2224])
    x0 = np.asarray(bh.state_koe_to_eci(oe, bh.AngleFormat.DEGREES))
    cfg = bh.ForceModelConfig(gravity=bh.GravityConfiguration(degree=20, order=20))
    prop = bh.NumericalOrbitPropagator(ep, x0, bh.NumericalPropagationConfig.default(), cfg,
                                       np.array([4.0, 0.1, 1.0, 0.1, 1.0]))
    prop.propagate_to(ep + 1200.0)
    x1 = np.asarray(prop.state(ep + 600.0))
    x2 = np.asarray(prop.state(ep + 1200.0))
    return x0, x1, x2


def test_two_point_velocity_exact_for_two_body_j2():
    x0 = np.array([6.7e6, 1.0e5, 2.0e5, -100.0, 5000.0, 5500.0])
    x1 = priors.propagate_two_body_j2(x0[None], 600.0)[0]
    v = priors.two_point_velocity(x0[:3], x1[:3], 600.0)
    assert np.max(np.abs(v - x0[3:])) < 1e-6


@pytest.mark.parametrize("dt_s", [1800.0, 3600.0, 4500.0, 7200.0])
def test_two_point_velocity_long_gaps(dt_s):
    """Gaps beyond half a revolution (period ~5560 s here) go the long way round, and beyond
    one revolution add it: the shooting lands on the true two-body + J2 velocity."""
    x0 = np.array([6.78e6, 0.0, 0.0, 5.0, 4763.0, 6008.0])  # near-circular, 51.6 deg
    x1 = priors.propagate_two_body_j2(x0[None], dt_s)[0]
    v = priors.two_point_velocity(x0[:3], x1[:3], dt_s)
    assert np.max(np.abs(v - x0[3:])) < 1e-5


def test_two_point_velocity_rejects_an_undefined_plane():
    x0 = np.array([6.78e6, 0.0, 0.0, 5.0, 4763.0, 6008.0])
    period = 2 * np.pi * np.sqrt(6.78e6**3 / 3.986004415e14)
    x1 = priors.propagate_two_body_j2(x0[None], period)[0]  # a whole revolution: r2 ~ r1
    with pytest.raises(ValueError, match="parallel"):
        priors.two_point_velocity(x0[:3], x1[:3], period)


def test_two_point_velocity_accuracy_on_brahe_orbit(brahe_arc):
    x0, x1, _ = brahe_arc
    v = priors.two_point_velocity(x0[:3], x1[:3], 600.0)
    assert np.linalg.norm(v - x0[3:]) < 0.15  # measured 0.068 m/s; the prior is +/-1 m/s
    rng = np.random.default_rng(0)
    sigma = 10.0 / 3.0
    errs = [np.linalg.norm(priors.two_point_velocity(x0[:3] + rng.normal(0, sigma, 3),
                                                     x1[:3] + rng.normal(0, sigma, 3), 600.0) - x0[3:])
            for _ in range(10)]
    assert max(errs) < 0.25


def test_prior_moments_follow_section6(seed000, brahe_arc):
    x0, x1, _ = brahe_arc
    t = np.array([0.0, 600.0])
    r = np.vstack([x0[:3], x1[:3]])
    spec = priors.prior_spec(seed000, t, r)
    assert spec.names == ["x0", "y0", "z0", "vx0", "vy0", "vz0", "drag", "a1"]
    assert spec.kinds == ["gaussian"] * 3 + ["uniform"] * 5
    Psi = priors.sample_prior(seed000, t, r, 200000, 3)
    n = Psi.shape[0]
    mean, sd = Psi.mean(0), Psi.std(0, ddof=1)
    exp_sd = np.array([10 / 3] * 3 + [2 / math.sqrt(12)] * 3 + [7 / math.sqrt(12), 40 / math.sqrt(12)])
    exp_mean = np.concatenate([r[0], spec.center[3:6], [3.5, 20.0]])
    assert np.all(np.abs(mean - exp_mean) < 5 * exp_sd / math.sqrt(n))
    assert np.allclose(sd, exp_sd, rtol=0.01)
    assert np.allclose(spec.sigma, exp_sd)
    # uniform supports: velocity within +/-1 m/s of the fit, drag [0, 7], thrust [0, 40]
    assert np.all(np.abs(Psi[:, 3:6] - spec.center[3:6]) <= 1.0)
    assert Psi[:, 6].min() >= 0 and Psi[:, 6].max() <= 7 and Psi[:, 7].min() >= 0 and Psi[:, 7].max() <= 40
    # the velocity centre is the two-point fit, well inside the +/-1 m/s width
    assert np.linalg.norm(spec.center[3:6] - x0[3:]) < 0.15
    # Gaussian: the fraction within 1 sigma is 68.3 %
    frac = np.mean(np.abs(Psi[:, 0] - r[0, 0]) < 10 / 3)
    assert abs(frac - 0.6827) < 0.005
    # excess kurtosis: Gaussian 0, uniform -1.2
    z = (Psi - mean) / sd
    kurt = (z**4).mean(0) - 3
    assert np.allclose(kurt[:3], 0.0, atol=0.05) and np.allclose(kurt[3:], -1.2, atol=0.05)


def test_kind_switch_keeps_moments_and_seeds_reproduce(seed000, brahe_arc):
    x0, x1, _ = brahe_arc
    t, r = np.array([0.0, 600.0]), np.vstack([x0[:3], x1[:3]])
    sc = seed000.replace(inference=seed000.inference.__class__(
        position_prior="uniform", velocity_prior="gaussian", thrust_prior="gaussian", drag_range_um_s2=(1.0, 5.0)))
    spec = priors.prior_spec(sc, t, r)
    assert spec.kinds == ["uniform"] * 3 + ["gaussian"] * 3 + ["uniform", "gaussian"]
    assert np.allclose(spec.sigma, [10 / 3] * 3 + [2 / math.sqrt(12)] * 3 + [4 / math.sqrt(12), 40 / math.sqrt(12)])
    a = priors.sample_prior(sc, t, r, 50, 11)
    b = priors.sample_prior(sc, t, r, 50, np.random.default_rng(11))
    assert np.array_equal(a, b)
    assert np.all(np.abs(a[:, 0] - r[0, 0]) <= math.sqrt(3) * 10 / 3)


def test_first_measurement_after_epoch_is_propagated_back(seed000, brahe_arc):
    x0, x1, x2 = brahe_arc
    spec = priors.prior_spec(seed000, np.array([600.0, 1200.0]), np.vstack([x1[:3], x2[:3]]))
    assert np.linalg.norm(spec.center[:3] - x0[:3]) < 100.0  # 10 min of neglected harmonics
    assert np.linalg.norm(spec.center[3:6] - x0[3:]) < 0.3


def test_bad_inputs_name_the_input(seed000, brahe_arc):
    x0, x1, _ = brahe_arc
    t, r = np.array([0.0, 600.0]), np.vstack([x0[:3], x1[:3]])
    with pytest.raises(ValueError, match="inference.position_prior"):
        sc = seed000.replace(inference=seed000.inference.__class__(position_prior="laplace"))
        priors.prior_spec(sc, t, r)
    with pytest.raises(ValueError, match="seed"):
        priors.sample_prior(seed000, t, r, 10, -1)
    with pytest.raises(ValueError, match="ensemble size"):
        priors.sample_prior(seed000, t, r, 0, 1)
    with pytest.raises(ValueError, match="dt_s"):
        priors.two_point_velocity(r[1], r[0], -600.0)
    with pytest.raises(ValueError, match="inference.thrust_range_um_s2"):
        sc = seed000.replace(inference=seed000.inference.__class__(thrust_range_um_s2=(40.0, 10.0)))
        priors.prior_spec(sc, t, r)


def test_drag_fixed_at_zero_when_not_estimated(make_scenario, brahe_arc):
    x0, x1, _ = brahe_arc
    t, r = np.array([0.0, 600.0]), np.vstack([x0[:3], x1[:3]])
    sc = make_scenario("seed000-example", **{"maneuver.estimate_drag": False, "maneuver.true_acceleration_um_s2": None})
    names = ["x0", "y0", "z0", "vx0", "vy0", "vz0", "drag", "a1"]  # the forward model always has drag
    spec = priors.prior_spec(sc, t, r, names=names)
    assert spec.kinds[6] == "fixed"
    Psi = spec.sample(100, np.random.default_rng(0))
    assert np.all(Psi[:, 6] == 0.0)
    assert priors.parameter_names(sc) == ["x0", "y0", "z0", "vx0", "vy0", "vz0", "a1"]
