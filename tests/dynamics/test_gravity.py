"""JGM-3 spherical-harmonic gravity in CasADi (inference.dynamics.gravity) against brahe."""

import numpy as np
import pytest

brahe = pytest.importorskip("brahe")

from inference.dynamics.gravity import (  # noqa: E402
    gravity_function,
    jgm3_coefficients,
    sh_acceleration_sx,
    unnormalised_coefficients,
)

R_LEO_M = 6378136.3 + 410e3


def _positions():
    """LEO positions (m) at several latitudes, incl. near-polar and the equator."""
    rng = np.random.default_rng(7)
    out = []
    for lat_deg, alt_km in [(0.0, 410), (23.0, 410), (51.6, 420), (-51.6, 400), (75.0, 500),
                            (89.9, 410), (-89.99, 410), (10.0, 1200)]:
        lon = rng.uniform(0, 2 * np.pi)
        la = np.radians(lat_deg)
        r = 6378136.3 + alt_km * 1e3
        out.append(r * np.array([np.cos(la) * np.cos(lon), np.cos(la) * np.sin(lon), np.sin(la)]))
    return out


@pytest.fixture(scope="module")
def model():
    brahe.initialize_eop()
    return brahe.GravityModel.from_model_type(brahe.GravityModelType.JGM3)


@pytest.mark.parametrize("degree", [30, 70])
def test_matches_brahe_ecef(model, degree):
    """Identity rotation: brahe's ECI input and output are our ECEF ones."""
    g = gravity_function(degree)
    for r in _positions():
        ours = np.array(g(r)).ravel()
        ref = brahe.accel_gravity_spherical_harmonics(r, np.eye(3), model, degree, degree)
        central = brahe.accel_gravity_spherical_harmonics(r, np.eye(3), model, 0, 0)
        assert np.linalg.norm(ours - ref) <= 1e-12 * np.linalg.norm(ref)
        # the non-central part alone (what the truncation study cares about): 1e-10 relative
        assert np.linalg.norm(ours - ref) <= 1e-10 * np.linalg.norm(ref - central)


def test_matches_brahe_with_rotation(model):
    """brahe takes ECI position + R_eci->ecef and returns ECI acceleration: ours is
    Earth-fixed, so a_eci = R^T g(R r)."""
    from datetime import datetime, timezone

    from oed.frames import EarthRotation

    R = EarthRotation.from_epoch(datetime(2022, 1, 1, 3, tzinfo=timezone.utc)).matrix(0.0)
    g = gravity_function(30)
    for r_eci in _positions():
        ours = R.T @ np.array(g(R @ r_eci)).ravel()
        ref = brahe.accel_gravity_spherical_harmonics(r_eci, R, model, 30, 30)
        assert np.linalg.norm(ours - ref) <= 1e-12 * np.linalg.norm(ref)


def _parts(*specs):
    """NumPy function of the field parts ``(degree, part, min_degree)`` at one position."""
    import casadi as ca

    r = ca.SX.sym("r", 3)
    f = ca.Function("parts", [r], [sh_acceleration_sx(r, *spec) for spec in specs])
    return lambda x: [np.array(v).ravel() for v in f.call([x])]


def test_split_sums_to_full():
    full, split = gravity_function(30), _parts((30, "central_j2", 0), (30, "rest", 0))
    # the step's split: 3..N held at the Gauss points, N+1..M (gravity_harmonics) likewise
    harm = _parts((40, "rest", 31), (40, "rest", 0))
    for r in _positions():
        cj2, rest = split(r)
        total = np.array(full(r)).ravel()
        assert np.linalg.norm(cj2 + rest - total) <= 2e-15 * np.linalg.norm(total)
        # the rest (C22, J3, ...) is ~1e-5 of the total at LEO: small, but not negligible
        assert 1e-7 < np.linalg.norm(rest) / np.linalg.norm(total) < 1e-4
        high, rest40 = harm(r)
        np.testing.assert_allclose(high + rest, rest40, rtol=0, atol=1e-15 * np.linalg.norm(total))
        assert 1e-4 < np.linalg.norm(high) / np.linalg.norm(rest) < 0.1  # degrees 31..40: ~4 % at LEO


def test_point_mass_and_j2_closed_form():
    GM, R = 3.986004415e14, 6378136.3
    J2 = -np.sqrt(5.0) * jgm3_coefficients(2)[0][2, 0]
    r = np.array([3.1e6, -4.2e6, 4.4e6])
    rn = np.linalg.norm(r)
    k = 1.5 * J2 * GM * R**2 / rn**5
    zz = 5 * r[2] ** 2 / rn**2
    a_ref = -GM * r / rn**3 + k * np.array([r[0] * (zz - 1), r[1] * (zz - 1), r[2] * (zz - 3)])
    cj2 = _parts((30, "central_j2", 0))(r)[0]
    np.testing.assert_allclose(cj2, a_ref, rtol=1e-14, atol=0)


def test_unnormalisation():
    Cb, _ = jgm3_coefficients(4)
    C, _ = unnormalised_coefficients(4)
    assert C[2, 0] == pytest.approx(np.sqrt(5.0) * Cb[2, 0], rel=1e-15)
    assert C[2, 2] == pytest.approx(np.sqrt(5.0 / 12.0) * Cb[2, 2], rel=1e-15)
    assert C[0, 0] == 1.0


def test_function_is_cached():
    assert gravity_function(12) is gravity_function(12)


@pytest.mark.parametrize("bad", [-1, 71, 2.5, "30", True])
def test_bad_degree(bad):
    with pytest.raises(ValueError, match="degree"):
        gravity_function(bad)


def test_bad_part():
    import casadi as ca

    from inference.dynamics.gravity import sh_acceleration_sx

    with pytest.raises(ValueError, match="part"):
        sh_acceleration_sx(ca.SX.sym("r", 3), 4, "zonal")
