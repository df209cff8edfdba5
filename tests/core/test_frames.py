"""The frames of oed.frames on seed 000's orbit: the Earth-rotation model against brahe,
the RSW basis (the thrust direction h x r of seed 000 Eq. 11) and the initial state."""

import numpy as np
import pytest

pytest.importorskip("brahe")

from oed.frames import (  # noqa: E402
    EarthRotation,
    brahe_epoch,
    inertial_to_rsw,
    initial_state_eci,
    rotation_model_error_rad,
    rsw_basis,
    rsw_to_inertial,
)

H = 3600.0


def test_rotation_model_vs_brahe_16h(seed000):
    err = rotation_model_error_rad(seed000.orbit.epoch, 16 * H, 17)
    assert err[:, 1].max() < 3e-8  # measured 2.2e-8 rad (fitted precession-nutation drift)
    err0 = rotation_model_error_rad(seed000.orbit.epoch, 16 * H, 3, drift=False)
    assert 3e-7 < err0[-1, 1] < 6e-7  # measured 4.5e-7 rad with Q held fixed


def test_rotation_matrix_vectorised_and_orthonormal(seed000):
    rot = EarthRotation.from_epoch(seed000.orbit.epoch)
    M = rot.matrix(np.array([0.0, 100.0, 5e4]))
    assert M.shape == (3, 3, 3)
    for Mi in M:
        np.testing.assert_allclose(Mi @ Mi.T, np.eye(3), atol=1e-12)
    # the CIP maps to the (polar-motion-shifted) Earth-fixed pole; it drifts ~1e-11 rad/s
    np.testing.assert_allclose(M[0] @ rot.pole_eci, rot.A @ [0, 0, 1], atol=1e-14)
    np.testing.assert_allclose(M[2] @ rot.pole_eci, rot.A @ [0, 0, 1], atol=1e-6)


def test_rsw_basis(seed000):
    x = initial_state_eci(seed000.orbit)
    r, v = x[:3], x[3:]
    B = rsw_basis(np.stack([r, 2 * r]), np.stack([v, v]))
    assert B.shape == (2, 3, 3)
    np.testing.assert_allclose(B[0] @ B[0].T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(B[0][0], r / np.linalg.norm(r))
    assert B[0][1] @ v > 0.99 * np.linalg.norm(v)  # along-track ~ velocity (near-circular)
    vec = np.array([1.0, -2.0, 3.0])
    np.testing.assert_allclose(inertial_to_rsw(r, v, rsw_to_inertial(r, v, vec)), vec, atol=1e-14)
    with pytest.raises(ValueError, match="v"):
        rsw_basis(r, v[:2])


def test_epoch_and_initial_state(seed000):
    s = seed000
    assert str(brahe_epoch(s.orbit.epoch)).startswith("2022-01-01 00:00:00")
    x = initial_state_eci(s.orbit)
    assert np.linalg.norm(x[:3]) == pytest.approx(s.orbit.semi_major_axis_m, rel=1e-3)
    with pytest.raises(ValueError, match="epoch"):
        brahe_epoch(s.orbit.epoch.replace(tzinfo=None))


def test_thrust_frame_rows_are_the_direction_and_its_derivatives():
    """thrust_frame_rsw: rows u, du/dp, du/dy (central differences of
    thrust_direction_rsw); the exact pitch / yaw compositions its docstring states."""
    from oed.frames import thrust_direction_rsw, thrust_frame_rsw

    p, y = np.array([0.0, 30.0, -60.0, 15.0]), np.array([0.0, 10.0, 45.0, -90.0])
    F = thrust_frame_rsw(p, y)
    np.testing.assert_allclose(np.linalg.norm(F[:, 0], axis=1), 1.0, rtol=0, atol=1e-15)
    d = 1e-4  # deg
    for row, (dp, dy) in ((1, (d, 0.0)), (2, (0.0, d))):
        fd = (thrust_direction_rsw(p + dp, y + dy) - thrust_direction_rsw(p - dp, y - dy)) / (2 * np.radians(d))
        np.testing.assert_allclose(F[:, row], fd, rtol=0, atol=1e-9)
    a = np.radians(7.0)
    u, up, uy = F[:, 0], F[:, 1], F[:, 2]
    inplane = u * [1.0, 1.0, 0.0]
    np.testing.assert_allclose(u + np.sin(a) * up + (np.cos(a) - 1) * inplane, thrust_direction_rsw(p + 7.0, y),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.cos(a) * u + np.sin(a) * uy, thrust_direction_rsw(p, y + 7.0), rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="pitch_deg, yaw_deg"):
        thrust_direction_rsw([0.0, 1.0], [0.0])


def test_rsw_basis_of_one_state_is_the_vectorised_one_bit_for_bit():
    """The plain-float path of one state (the truth's thrust control) gives exactly the rows the
    vectorised path gives for the same state inside a batch."""
    from oed.frames import rsw_basis

    rng = np.random.default_rng(5)
    r = rng.standard_normal((500, 3)) * 7e6
    v = rng.standard_normal((500, 3)) * 7.5e3
    batch = rsw_basis(r, v)
    assert all(np.array_equal(rsw_basis(r[i], v[i]), batch[i]) for i in range(500))
    with pytest.raises(ValueError, match="zero angular momentum"):
        rsw_basis(np.array([7e6, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
