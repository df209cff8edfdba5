"""The brahe truth simulator: outputs, noise, and the thrust and drag effects against
Clohessy-Wiltshire theory (short arcs, low gravity degree: fast)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import tomli_w

from inference.dynamics.atmosphere import kp_to_ap
from inference.truth.forces import ForceToggles, spacecraft_parameters
from inference.truth.io import load_times_file, write_truth_outputs
from inference.truth.simulate import simulate_truth
from oed.constants import GM_EARTH_M3_S2
from oed.frames import rsw_basis
from oed.measurements import read_measurements

HOURS = 2.0


# a 410 km, 51.6 deg circular orbit (below seed 001's 425 km)
LEO_410 = {"orbit.altitude_km": 410.0, "orbit.inclination_deg": 51.6}


@pytest.fixture(scope="module")
def short_scenario(make_scenario):
    """``short_scenario(hours, degree, **overrides)``: 410 km, RAAN 76 deg, 25 um/s^2 for the
    whole arc, drag not estimated, measurements every 10 min with sigma 3 m, truth gravity
    of ``degree``."""

    def build(hours=HOURS, degree=8, **overrides):
        return make_scenario("single-segment", name="short-truth", prior=None, truth={"gravity_degree": degree},
                             measurements={"interval_min": 10.0, "sigma_m": 3.0},
                             **LEO_410, **{"orbit.raan_deg": 76.0, "maneuver.duration_h": hours,
                                           "maneuver.segments_h": [[0.0, hours]], "maneuver.estimate_drag": False,
                                           **overrides})

    return build


def along_track_offsets(ref, other):
    """(along-track, radial) offsets of ``other`` from ``ref`` at the dense samples, m:
    along-track as the in-plane angle times the reference radius."""
    r0, v0 = ref.dense_states[:, :3], ref.dense_states[:, 3:]
    r1 = other.dense_states[:, :3]
    basis = rsw_basis(r0, v0)
    r_hat, s_hat = basis[:, 0], basis[:, 1]
    rn = np.linalg.norm(r0, axis=1)
    angle = np.arctan2(np.sum(r1 * s_hat, axis=1), np.sum(r1 * r_hat, axis=1))
    return angle * rn, np.linalg.norm(r1, axis=1) - rn


def cw_along_track(a_m_s2, n, t):
    """Clohessy-Wiltshire along-track offset for a constant along-track acceleration from
    rest: y(t) = (4a/n^2)(1 - cos nt) - 1.5 a t^2."""
    return 4 * a_m_s2 / n**2 * (1 - np.cos(n * t)) - 1.5 * a_m_s2 * t**2


@pytest.fixture(scope="module")
def runs(short_scenario):
    sc = short_scenario()
    quiet = {"drag": False, "srp": False}
    base = dict(times_s=None, noise_sigma_m=0.0, dense_step_s=30.0)
    return {
        "scenario": sc,
        "thrust": simulate_truth(sc, include=quiet, **base),
        "coast": simulate_truth(sc, include={**quiet, "thrust": False}, **base),
        "drag": simulate_truth(sc, include={"thrust": False, "srp": False}, **base),
        "yaw": simulate_truth(sc, include={**quiet, "thrust_yaw_deg": 90.0}, **base),
        "extra": simulate_truth(
            sc, include={**quiet, "thrust": False, "extra_acceleration_rsw_um_s2": (0.0, 25.0, 0.0)}, **base
        ),
    }


def test_kp_to_ap():
    assert kp_to_ap(3.0) == 15.0
    assert kp_to_ap(0.0) == 0.0
    with pytest.raises(ValueError, match="kp"):
        kp_to_ap(10.0)


def test_force_toggles_validation(seed000):
    with pytest.raises(ValueError, match="gravity_degree"):
        ForceToggles(gravity_degree=80)
    with pytest.raises(ValueError, match="drag_model"):
        ForceToggles(drag_model="jacchia")
    t = ForceToggles.from_scenario(seed000)
    assert (t.gravity_degree, t.drag, t.srp, t.sun, t.moon) == (70, True, True, True, True)


def test_spacecraft_parameters_follow_the_toggles(seed000):
    """[mass, drag area, Cd, SRP area, Cr] for brahe: the scenario's values, SRP area zero when
    SRP is off (brahe applies SRP whenever the area is positive), Cd scaled, excess SRP added."""
    sc = seed000.spacecraft
    base = ForceToggles.from_scenario(seed000)
    np.testing.assert_array_equal(spacecraft_parameters(sc, base), [4.0, 0.1, 1.0, 0.1, 1.0])
    p = spacecraft_parameters(sc, base.replace(srp=False, drag_scale=2.5, extra_srp_area_to_mass_m2_kg=0.5))
    np.testing.assert_allclose(p, [4.0, 0.1, 2.5, 0.5 * 4.0, 1.0])


def test_thrust_along_track_matches_cw(runs):
    sc = runs["scenario"]
    n = sc.orbit.mean_motion_rad_s
    s, dr = along_track_offsets(runs["coast"], runs["thrust"])
    t = runs["thrust"].dense_times_s
    a = 25e-6
    cw = cw_along_track(a, n, t)
    late = t > 0.5 * t[-1]
    rel = np.abs(s[late] - cw[late]) / np.abs(cw[late])
    assert rel.max() < 0.02, rel.max()  # measured 0.02 % (J2..J8 and the Sun/Moon on both)
    # magnitude: ~1.5 a t^2 at the end (about 1.9 km after 2 h)
    assert abs(s[-1]) == pytest.approx(1.5 * a * t[-1] ** 2, rel=0.10)  # secular term
    # radial: x(t) = (2a/n^2)(n t - sin n t)
    x_cw = 2 * a / n**2 * (n * t[-1] - math.sin(n * t[-1]))
    assert dr[-1] == pytest.approx(x_cw, rel=0.05)


def test_extra_rsw_acceleration_equals_thrust(runs):
    np.testing.assert_allclose(runs["extra"].dense_states[:, :3], runs["thrust"].dense_states[:, :3], atol=1e-3)


def test_cross_track_thrust_has_no_along_track_drift(runs):
    s, _ = along_track_offsets(runs["coast"], runs["yaw"])
    assert np.abs(s).max() < 0.02 * 1.5 * 25e-6 * (HOURS * 3600) ** 2


def test_planned_radial_thrust_matches_cw_and_composes_with_the_misalignment(runs, short_scenario):
    """maneuver.thrust_pitch_deg = 90 (radial thrust): the along-track offset follows
    Clohessy-Wiltshire's ``y = (2a/n^2)(sin nt - nt)``; the flown direction is the planned
    one composed with the ForceToggles misalignment (planned pitch 60 + 30 = 90 flies the
    same orbit; planned yaw 90 = the misalignment yaw 90 run)."""
    quiet = {"drag": False, "srp": False}
    base = dict(times_s=None, noise_sigma_m=0.0, dense_step_s=30.0)
    radial = simulate_truth(short_scenario(**{"maneuver.thrust_pitch_deg": [90.0]}), include=quiet, **base)
    composed = simulate_truth(short_scenario(**{"maneuver.thrust_pitch_deg": [60.0]}),
                              include={**quiet, "thrust_pitch_deg": 30.0}, **base)
    yawed = simulate_truth(short_scenario(**{"maneuver.thrust_yaw_deg": [90.0]}), include=quiet, **base)
    n = runs["scenario"].orbit.mean_motion_rad_s
    s, _ = along_track_offsets(runs["coast"], radial)
    t = radial.dense_times_s
    cw = 2 * 25e-6 / n**2 * (np.sin(n * t) - n * t)
    late = t > 0.5 * t[-1]
    rel = np.abs(s[late] - cw[late]) / np.abs(cw[late])
    assert rel.max() < 0.02, rel.max()  # measured 0.6 % (J2..J8 and the Sun/Moon on both); composed: 0 m
    np.testing.assert_allclose(composed.dense_states, radial.dense_states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(yawed.dense_states, runs["yaw"].dense_states, rtol=0, atol=1e-6)
    assert np.abs(radial.dense_states[:, :3] - runs["thrust"].dense_states[:, :3]).max() > 500.0


def test_drag_samples_are_what_the_propagator_applies(runs):
    """The sampled along-track drag, fed through the CW along-track impulse response
    g(s) = (4/n) sin(ns) - 3s, reproduces the along-track offset the propagator's
    NRLMSISE-00 drag produced (measured: 0.03 %); the mean alone (constant deceleration)
    is within ~10 % because density varies around the orbit."""
    drag = runs["drag"]
    assert 0.5 < drag.mean_along_track_drag_um_s2 < 10.0  # 410 km, F10.7 = 150, 4 kg, 0.1 m^2
    assert drag.mean_drag_magnitude_um_s2 >= drag.mean_along_track_drag_um_s2 * 0.999
    s, _ = along_track_offsets(runs["coast"], drag)
    t = drag.dense_times_s
    T = t[-1]
    n = runs["scenario"].orbit.mean_motion_rad_s
    g = (4 / n) * np.sin(n * (T - t)) - 3 * (T - t)
    predicted = np.trapezoid(g * (-drag.drag_along_track_um_s2 * 1e-6), t)
    assert s[-1] == pytest.approx(predicted, rel=0.02)
    assert s[-1] == pytest.approx(cw_along_track(-drag.mean_along_track_drag_um_s2 * 1e-6, n, T), rel=0.15)


def test_shapes_noise_and_outputs(tmp_path, short_scenario):
    sc = short_scenario(hours=1.0, degree=4)
    truth = simulate_truth(sc, seed=7, dense_step_s=30.0)
    m = sc.measurement_count
    assert truth.times_s.shape == (m,) and truth.states.shape == (m, 6)
    assert truth.measured_positions_m.shape == (m, 3)
    np.testing.assert_allclose(truth.states[0], truth.initial_state)
    r0 = np.linalg.norm(truth.initial_state[:3])
    assert r0 == pytest.approx(sc.orbit.semi_major_axis_m, rel=1e-9)
    v0 = np.linalg.norm(truth.initial_state[3:])
    assert v0 == pytest.approx(math.sqrt(GM_EARTH_M3_S2 / r0), rel=1e-9)
    # the noise is the seeded draw
    noise = truth.measured_positions_m - truth.positions_m
    expected = np.random.default_rng(7).normal(0.0, 1.0, size=(m, 3)) * 3.0
    np.testing.assert_allclose(noise, expected, atol=1e-6)
    again = simulate_truth(sc, seed=7, dense_step_s=30.0)
    np.testing.assert_array_equal(again.measured_positions_m, truth.measured_positions_m)

    files = write_truth_outputs(truth, tmp_path)
    assert {p.name for p in files.values()} == {"measurements.csv", "measurements.oem", "truth.json", "truth.png"}
    meas = read_measurements(tmp_path / "measurements.csv", sc)
    np.testing.assert_array_equal(meas.positions_m, truth.measured_positions_m)
    oem = read_measurements(tmp_path / "measurements.oem", sc)
    np.testing.assert_allclose(oem.positions_m, truth.measured_positions_m, atol=1e-3)
    data = json.loads((tmp_path / "truth.json").read_text())
    assert np.asarray(data["positions_m"]).shape == (m, 3)
    assert data["seed"] == 7 and data["true_acceleration_um_s2"] == [25.0]
    assert data["true_mean_along_track_drag_um_s2"] > 0


def test_schedule_times(tmp_path, short_scenario):
    sc = short_scenario(hours=1.0, degree=2)
    p = tmp_path / "result.json"
    p.write_text(json.dumps({"design": {"measurement_times_s": [0.0, 100.0, 3000.0]}}))
    np.testing.assert_array_equal(load_times_file(p, sc), [0.0, 100.0, 3000.0])
    q = tmp_path / "times.txt"
    q.write_text("time_s\n0\n50\n# c\n70\n")
    np.testing.assert_array_equal(load_times_file(q, sc), [0.0, 50.0, 70.0])
    q.write_text("0\n50\n40\n")
    with pytest.raises(ValueError, match="line 3"):
        load_times_file(q, sc)
    p.write_text(json.dumps({"measurement_times_s": [0.0, 99999.0]}))
    with pytest.raises(ValueError, match="outside the maneuver"):
        load_times_file(p, sc)
    p.write_text(json.dumps({"other": 1}))
    with pytest.raises(ValueError, match="measurement_times_s"):
        load_times_file(p, sc)
    truth = simulate_truth(sc, times_s=[0.0, 100.0, 3000.0], include={"drag": False}, dense_step_s=60.0)
    assert truth.states.shape == (3, 6)
    # schedule times go through oed.measurements.check_times: file and entry named, plain numbers
    p.write_text(json.dumps({"measurement_times_s": [0.0, 100.0, 100.0]}))
    with pytest.raises(ValueError, match=r"result.json: measurement_times_s\[2\]: duplicate time: 100 s after 100 s"):
        load_times_file(p, sc)
    q.write_text("time_s\n-5\n50\n")
    with pytest.raises(ValueError, match=r"times.txt: line 2: time -5 s is before the scenario epoch"):
        load_times_file(q, sc)
    np.testing.assert_array_equal(load_times_file(q), [-5.0, 50.0])  # no scenario: no epoch to be before
    with pytest.raises(ValueError, match=r"^times_s\[1\]: time goes backwards: 50 s after 100 s"):
        simulate_truth(sc, times_s=[100.0, 50.0])


def test_missing_true_acceleration(short_scenario):
    sc = short_scenario(hours=1.0, degree=2, **{"maneuver.true_acceleration_um_s2": None})
    with pytest.raises(ValueError, match="true_acceleration_um_s2"):
        simulate_truth(sc)


def test_simulate_command(tmp_path, make_scenario):
    import argparse

    from oed.cli import inference_commands as commands

    toml = tmp_path / "short.toml"  # 1 h at 410 km (raan 0), half of it thrusting, sigma 2 m, degree 6
    cli = make_scenario("single-segment", name="short-cli", prior=None, truth={"gravity_degree": 6},
                        measurements={"interval_min": 10.0, "sigma_m": 2.0},
                        **LEO_410, **{"maneuver.duration_h": 1.0, "maneuver.segments_h": [[0.0, 0.5]]})
    toml.write_text(tomli_w.dumps(cli.raw))
    sched = tmp_path / "result.json"
    sched.write_text(json.dumps({"measurement_times_s": [0.0, 600.0, 1500.0, 3600.0]}))
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers(dest="command"))
    out = tmp_path / "sim"
    args = parser.parse_args(["simulate", str(toml), "--schedule", str(sched), "--seed", "3", "--out", str(out)])
    assert args.handler(args) == 0
    m = read_measurements(out / "measurements.csv")
    np.testing.assert_array_equal(m.times_s, [0.0, 600.0, 1500.0, 3600.0])
    data = json.loads((out / "truth.json").read_text())
    assert data["seed"] == 3 and data["noise_sigma_m"] == 2.0 and data["scenario"] == "short-cli"
    assert (out / "truth.png").exists()


def test_a_time_just_below_zero_is_the_initial_state(short_scenario):
    # a designer's optimum can put the first time at -1e-13 s (inside check_times' tolerance)
    sc = short_scenario(hours=0.5, degree=2)
    a = simulate_truth(sc, times_s=[-1.7e-13, 600.0, 1800.0], noise_sigma_m=0.0)
    b = simulate_truth(sc, times_s=[0.0, 600.0, 1800.0], noise_sigma_m=0.0)
    np.testing.assert_array_equal(a.positions_m, b.positions_m)
    r0 = a.positions_m[0]
    assert abs(np.linalg.norm(r0) - (6378136.3 + 410e3)) < 30e3  # the 410 km orbit's initial position
