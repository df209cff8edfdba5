"""H(tau) against an independent NumPy re-derivation, and CasADi derivatives against
finite differences."""

import casadi as ca
import numpy as np
import pytest

from oed.constants import GM_EARTH_M3_S2
from oed.design.information import measurement_pseudoinverse, posterior_covariance
from oed.design.linear_model import measurement_matrix, sensitivity_model

R0 = 6378136.3 + 425e3


def numpy_H(tau, segs, T, r0):
    """Independent re-derivation: CW in-plane solution and seed 001 Eqs. 4-5 written with
    explicit branches."""
    n = np.sqrt(GM_EARTH_M3_S2 / r0**3)
    v = np.sqrt(GM_EARTH_M3_S2 / r0)
    cols_r, cols_s = [], []
    nt = n * tau
    cols_r += [4 - 3 * np.cos(nt), np.zeros_like(tau), np.sin(nt) / n, 2 * (1 - np.cos(nt)) / n]
    cols_s += [6 * (np.sin(nt) - nt), np.ones_like(tau), 2 * (np.cos(nt) - 1) / n, 4 * np.sin(nt) / n - 3 * tau]
    for k, (a, b) in enumerate([(0.0, T)] + list(segs)):
        sign = -1.0 if k == 0 else 1.0  # drag decelerates
        r = np.where(tau < a, 0.0, np.where(tau < b, 2 * r0 / v * (tau - a), 2 * r0 / v * (b - a)))
        s = np.where(tau < a, 0.0, np.where(tau < b, -1.5 * (tau - a) ** 2, -3 * (b - a) * ((tau - a) - 0.5 * (b - a))))
        cols_r.append(sign * r * 1e-6)
        cols_s.append(sign * s * 1e-6)
    return np.vstack([np.stack(cols_r, 1), np.stack(cols_s, 1)])


@pytest.mark.parametrize("segs,T", [([(0.0, 18000.0)], 36000.0),
                                    ([(0, 14400.0), (14400.0, 28800.0), (28800.0, 43200.0)], 57600.0),
                                    ([(3600.0, 7200.0), (20000.0, 30000.0)], 40000.0)])
def test_H_matches_numpy_rederivation(segs, T):
    rng = np.random.default_rng(0)
    tau = np.sort(rng.uniform(0, T, 40))
    H = measurement_matrix(tau, segs, T, R0)
    Hn = numpy_H(tau, segs, T, R0)
    assert H.shape == (80, 5 + len(segs))
    np.testing.assert_allclose(H, Hn, rtol=1e-12, atol=1e-12 * np.abs(Hn).max())


def test_cw_columns_match_exact_clohessy_wiltshire_propagation():
    # the initial-state columns must propagate CW exactly: compare with the matrix exponential
    from scipy.linalg import expm

    n = np.sqrt(GM_EARTH_M3_S2 / R0**3)
    A = np.zeros((4, 4))  # state [x, y, vx, vy], x radial, y along-track
    A[0, 2] = A[1, 3] = 1
    A[2, 0] = 3 * n**2
    A[2, 3] = 2 * n
    A[3, 2] = -2 * n
    tau = np.array([600.0, 3000.0, 10000.0])
    H = measurement_matrix(tau, [(0, 100.0)], 20000.0, R0)
    for i, t in enumerate(tau):
        Phi = expm(A * t)
        np.testing.assert_allclose(H[i, :4], Phi[0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(H[3 + i, :4], Phi[1], rtol=1e-9, atol=1e-6)


def test_derivatives_match_finite_differences():
    model = sensitivity_model(R0, 2, True)
    tau = ca.SX.sym("tau", 6)
    a = ca.SX.sym("a", 2)
    b = ca.SX.sym("b", 2)
    H = model.symbolic_H(tau, a, b, 40000.0)
    Hv = ca.vec(H)
    J = ca.Function("J", [tau, a, b], [ca.jacobian(Hv, ca.vertcat(tau, a, b))])
    f = ca.Function("f", [tau, a, b], [Hv])
    t0 = np.array([1000.0, 5000.0, 9000.0, 15000.0, 26000.0, 39000.0])
    a0, b0 = np.array([3600.0, 20000.0]), np.array([8000.0, 30000.0])
    z0 = np.concatenate([t0, a0, b0])
    Jn = np.zeros((Hv.shape[0], z0.size))
    h = 1e-2
    for k in range(z0.size):
        zp, zm = z0.copy(), z0.copy()
        zp[k] += h
        zm[k] -= h
        Jn[:, k] = (np.asarray(f(zp[:6], zp[6:8], zp[8:])) - np.asarray(f(zm[:6], zm[6:8], zm[8:]))).ravel() / (2 * h)
    Ja = np.asarray(J(t0, a0, b0))
    np.testing.assert_allclose(Ja, Jn, rtol=1e-6, atol=1e-9 * np.abs(Jn).max())
    assert np.abs(Ja[:, 6:]).max() > 0  # segment times really enter H


def test_posterior_covariance_full_matches_scalar_and_pinv():
    tau = np.linspace(0, 36000, 50)
    H = measurement_matrix(tau, [(0, 18000.0)], 36000.0, R0)
    P0 = np.diag([1 / 33.3**2] * 2 + [9.0] * 2 + [1 / 8.3**2] * 2)
    C1 = posterior_covariance(H, 33.3**2, P0)
    C2 = posterior_covariance(H, np.eye(100) * 33.3**2, P0)
    C3 = np.linalg.inv(P0 + H.T @ H / 33.3**2)
    np.testing.assert_allclose(C1, C3, rtol=1e-8)
    np.testing.assert_allclose(C2, C3, rtol=1e-8)
    np.testing.assert_allclose(measurement_pseudoinverse(H), np.linalg.pinv(H), rtol=1e-6,
                               atol=1e-9 * np.abs(np.linalg.pinv(H)).max())


def test_unobservable_design_is_reported():
    # thrust on for the whole period with drag estimated: drag and thrust are not separable
    tau = np.linspace(0, 36000, 50)
    H = measurement_matrix(tau, [(0, 36000.0)], 36000.0, R0)
    with pytest.raises(ValueError, match="not observable"):
        posterior_covariance(H, 33.3**2, None)
