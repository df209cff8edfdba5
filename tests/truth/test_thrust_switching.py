"""The truth's thrust switches (issue 14): no brahe integration step straddles a switch.

Reference: SciPy DOP853 (rtol 1e-12) of point-mass + J2 gravity and the along-track thrust
(h x r, Eq. 11 of seed 000) written here in NumPy, integrated piecewise between the switches;
the truth (:func:`inference.truth.simulate.simulate_truth`) runs with the same reduced force
model (JGM-3 degree 2 order 0, nothing else).  The J2 axis is the ITRF pole in GCRF, taken
from brahe's frame rotation (the only brahe piece the reference uses).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from inference.truth.forces import ForceToggles
from inference.truth.simulate import simulate_truth
from inference.truth.thrust import thrust_control
from oed.constants import GM_EARTH_M3_S2, R_EARTH_M
from oed.frames import brahe_epoch, initial_state_eci

H = 3600.0
A_UM_S2 = 25.0
# JGM-3 C20 (normalised) -4.841695484560e-4: J2 = -sqrt(5) C20
J2 = 4.841695484560e-4 * np.sqrt(5.0)
REDUCED = ForceToggles(gravity_degree=2, gravity_order=0, drag=False, srp=False, sun=False, moon=False)


def _pole_table(epoch, t_end_s, step_s=60.0):
    """(times s, (n, 3) ITRF z axis in GCRF) every ``step_s``: brahe's rotation, tabulated."""
    import brahe as bh

    t = np.arange(0.0, t_end_s + step_s, step_s)
    return t, np.array([np.asarray(bh.rotation_eci_to_ecef(epoch + float(s)))[2] for s in t])


def _reference(scenario, segments_h, times_s):
    """Positions (m, 3) at ``times_s`` (> 0) of the independent piecewise integration."""
    T = scenario.maneuver.duration_s
    t_pole, poles = _pole_table(brahe_epoch(scenario.orbit.epoch), T)
    mu, k_j2 = GM_EARTH_M3_S2, 1.5 * J2 * GM_EARTH_M3_S2 * R_EARTH_M**2

    def rhs(t, x, accel):
        r, v = x[:3], x[3:]
        p = np.array([np.interp(t, t_pole, poles[:, i]) for i in range(3)])
        rn2 = r @ r
        rn = np.sqrt(rn2)
        z = r @ p
        a = -mu * r / (rn2 * rn) - k_j2 / rn2**2 / rn * ((1.0 - 5.0 * z * z / rn2) * r + 2.0 * z * p)
        if accel:
            h = np.array([r[1] * v[2] - r[2] * v[1], r[2] * v[0] - r[0] * v[2], r[0] * v[1] - r[1] * v[0]])
            s = np.array([h[1] * r[2] - h[2] * r[1], h[2] * r[0] - h[0] * r[2], h[0] * r[1] - h[1] * r[0]])
            a = a + accel * s / np.linalg.norm(s)
        return np.concatenate([v, a])

    bounds = sorted({0.0, T} | {b * H for seg in segments_h for b in seg if 0.0 < b * H < T})
    x = initial_state_eci(scenario.orbit)
    out = {}
    for a, b in zip(bounds[:-1], bounds[1:]):
        on = any(s0 * H <= 0.5 * (a + b) < s1 * H for s0, s1 in segments_h)
        t_eval = [t for t in times_s if a < t < b] + [b]
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=1e-6, t_eval=t_eval,
                        args=(A_UM_S2 * 1e-6 if on else 0.0,))
        out.update({float(t): y[:3] for t, y in zip(sol.t, sol.y.T)})
        x = sol.y[:, -1]
    return np.array([out[float(t)] for t in times_s])


@pytest.mark.parametrize("segments_h", [[[4.0, 8.0]], [[1.0, 3.0], [6.0, 8.0], [11.0, 13.0]]],
                         ids=["4-8h", "three-2h"])
def test_switches_inside_the_arc_match_an_independent_integration(make_scenario, segments_h):
    """The done-when of issue 14: < 1 cm at 16 h (measured 1.4 mm for both arcs; the single
    propagator switched by time gave 3.02 m and 3.99 m on this reduced model)."""
    sc = make_scenario("seed000-example", name="switching", **{
        "maneuver.segments_h": segments_h, "maneuver.true_acceleration_um_s2": [A_UM_S2] * len(segments_h),
        "measurements.interval_min": 60.0})
    truth = simulate_truth(sc, include=REDUCED, noise_sigma_m=0.0, dense_step_s=sc.maneuver.duration_s)
    t = truth.times_s[1:]
    err_m = np.linalg.norm(truth.positions_m[1:] - _reference(sc, segments_h, t), axis=1)
    assert t[-1] == 16 * H
    assert err_m[-1] < 0.01 and err_m.max() < 0.01, err_m


def test_control_input_is_constant_on_an_interval_up_to_its_end(seed000):
    """The thrust an interval's propagator sees at its last stage (t = end - start, where
    a time test ``a <= t < b`` read the next interval's thrust state) is the interval's; a
    coast interval has no control; an interval with a switch inside is refused."""
    x = initial_state_eci(seed000.orbit)
    thrust = thrust_control(np.array([[4 * H, 8 * H]]), np.array([A_UM_S2 * 1e-6]), REDUCED)
    assert thrust.switches_s == (4 * H, 8 * H)
    firing = thrust.control_input(4 * H, 8 * H)
    for t_rel in (0.0, 2 * H, 4 * H):
        np.testing.assert_allclose(np.linalg.norm(firing(t_rel, x, None)[3:]), A_UM_S2 * 1e-6, rtol=1e-12)
    assert thrust.control_input(0.0, 4 * H) is None and thrust.control_input(8 * H, 16 * H) is None
    with pytest.raises(ValueError, match=r"control_input: .*\[0, 16000\] s with switches at 14400 s"):
        thrust.control_input(0.0, 16000.0)
    # drift is a function of the time since the segment start: t counts from the interval start
    drifting = thrust_control(np.array([[4 * H, 8 * H]]), np.array([A_UM_S2 * 1e-6]),
                              REDUCED.replace(thrust_drift_frac=0.5)).control_input(6 * H, 8 * H)
    np.testing.assert_allclose(np.linalg.norm(drifting(2 * H, x, None)[3:]), A_UM_S2 * 1e-6 * 1.25, rtol=1e-12)
