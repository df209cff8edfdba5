"""The truth's density variation (inference/truth/density_variation.py): its shape is the
model's ``drag_variation`` (the CasADi effect evaluated at the same states), and a constant
factor is brahe's own drag with Cd scaled (an independent reference)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from inference.dynamics.effects import get_effect
from inference.dynamics.forces import ForceContext
from inference.truth import forces
from inference.truth.density_variation import density_factor
from inference.truth.simulate import simulate_truth


@pytest.fixture(scope="module")
def bh():
    import brahe

    brahe.initialize_eop()
    return brahe


@pytest.mark.parametrize("coef", [(0.4, -0.3, 0.2), (-1.0, 0.0, 0.7)])
def test_the_truth_factor_is_the_model_effect_shape(bh, coef):
    """f of the truth against the model's accel_drag_variation / its base drag, at states
    around the orbit and times over the arc (the model's Earth pole set to GCRF z, which the
    truth uses; its Sun from its own ephemeris, the truth's from brahe)."""
    e0 = bh.Epoch(2023, 3, 20, 6, 0, 0.0, 0.0, time_system=bh.UTC)
    T = 16 * 3600.0
    eye = ca.DM.eye(3)
    for t, u in ((0.0, 0.3), (4000.0, 2.0), (T / 2, 4.0), (T, 5.5)):
        r = 6.78e6 * np.array([np.cos(u), np.sin(u) * np.cos(1.7), np.sin(u) * np.sin(1.7)])
        v = np.cross([0.0, 0.0, 1.0], r)
        v *= 7.66e3 / np.linalg.norm(v)
        e = e0 + t
        T_tt = (e.jd_as_time_system(bh.TT) - 2451545.0) / 36525.0
        ctx = ForceContext(r=ca.DM(r), v=ca.DM(v), t_s=t, frame=(eye, eye, ca.DM.zeros(3)), drag_um_s2=20.0,
                           T_tt_centuries=T_tt, duration_s=T)
        a = np.asarray(ca.DM(get_effect("drag_variation").accel(ctx, ca.DM(coef)))).ravel()
        d = np.asarray(ca.DM(ctx.drag_m_s2)).ravel()
        f_model = float(a @ d / (d @ d))
        assert np.linalg.norm(a - f_model * d) < 1e-12 * np.linalg.norm(d)  # a density factor: along the drag
        f_truth = density_factor(coef, T, t, r, np.asarray(bh.sun_position(e)))
        assert f_truth == pytest.approx(f_model, abs=2e-4)


def test_a_constant_factor_is_brahe_drag_with_cd_scaled(short_arc):
    """A trend over an arc far longer than the propagation is a constant factor -c_t / 2 over
    it: the truth then equals brahe's own drag with Cd x (1 - c_t / 2)."""
    ct = -0.6
    varied = simulate_truth(short_arc, seed=1, noise_sigma_m=0.0,
                            include={"drag_density_variation": (ct, 0.0, 0.0), "drag_variation_duration_s": 1e12})
    scaled = simulate_truth(short_arc, seed=1, noise_sigma_m=0.0, include={"drag_scale": 1.0 - ct / 2})
    quiet = simulate_truth(short_arc, seed=1, noise_sigma_m=0.0)
    # measured: 30 % more drag moves it 137 m over 3 h; the two agree to 1.1 mm
    assert np.linalg.norm(quiet.positions_m - scaled.positions_m, axis=1).max() > 50.0
    assert np.linalg.norm(varied.positions_m - scaled.positions_m, axis=1).max() < 1e-2


def test_density_variation_inputs_are_checked(short_arc):
    with pytest.raises(ValueError, match="drag_variation_duration_s: a density trend needs the arc's duration"):
        forces.ForceToggles(drag_density_variation=(0.2, 0.0, 0.0))
    with pytest.raises(ValueError, match="drag_density_variation: expected 3 finite numbers"):
        forces.ForceToggles(drag_density_variation=(0.2, 0.0))
    with pytest.raises(ValueError, match="it needs drag on"):
        simulate_truth(short_arc, include={"drag_density_variation": (0.0, 0.3, 0.0), "drag": False})
    forces.ForceToggles(drag_density_variation=(0.0, 0.3, 0.0))  # no trend: no duration needed
