"""Low-frequency band terms of the modelling error (the whole-model-error calibration of
``thrust-oed calibrate --error full``): the sampler reproduces the band kernel, the
step-average covariance matches a brute-force double integral, band variances are read
off a known signal, scenarios round-trip the ``[[inference.gp_bands]]`` tables, and the
calibration on brahe data finds the drag and Moon lines."""

from __future__ import annotations

import math

import numpy as np
import pytest

from inference.noise.kernels import AxisKernel, Band, axis_kernels, scenario_kernels
from inference.noise.sampling import ProcessNoise, sample_autocovariance

F1 = 1.0 / 5600.0  # one cycle per 5600 s revolution


def test_band_kernel_closed_form():
    b = Band(F1, 5600.0, 0.7)
    lags = np.array([0.0, 1400.0, 2800.0, 5600.0])
    expected = 0.49 * np.exp(-0.5 * (lags / 5600.0) ** 2) * np.cos(2 * math.pi * lags / 5600.0)
    np.testing.assert_allclose(b.value(lags), expected, rtol=1e-12, atol=1e-15)
    # added to the short kernel
    np.testing.assert_allclose(AxisKernel("deq", 2.0, 40.0, 0.0, (b,)).value(lags),
                               AxisKernel("deq", 2.0, 40.0).value(lags) + expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("bad", [dict(frequency_hz=-1.0, length_s=1.0, scale_um_s2=1.0),
                                 dict(frequency_hz=0.0, length_s=0.0, scale_um_s2=1.0),
                                 dict(frequency_hz=0.0, length_s=1.0, scale_um_s2=-1.0)])
def test_band_rejects_bad_values(bad):
    with pytest.raises(ValueError, match="band"):
        Band(**bad)


def test_sampler_reproduces_band_covariance():
    """Pooled sample autocovariance of band-only paths against the kernel at lags 0, P/4,
    P/2, P: a 1 cpr band of length P (and a 0 cpr one on another axis)."""
    t = np.arange(0.0, 4 * 5600.0, 100.0)
    bands = ((F1, 5600.0, (0.0, 0.7, 0.0)), (0.0, 5600.0, (0.5, 0.0, 0.0)))
    pn = ProcessNoise(t, axis_kernels((0.0, 0.0, 0.0), (30.0, 30.0, 30.0), bands=bands), dtype=np.float64)
    x = pn.members(7, range(4000))
    assert np.all(x[:, :, 2] == 0.0)
    for axis, b in ((1, Band(F1, 5600.0, 0.7)), (0, Band(0.0, 5600.0, 0.5))):
        lags = np.array([0.0, 1400.0, 2800.0, 5600.0])
        j = np.round(lags / 100.0).astype(int)
        c = sample_autocovariance(x[:, :, axis], int(j.max()))[j]
        np.testing.assert_allclose(c, b.value(lags), atol=0.06 * b.scale_um_s2**2, err_msg=f"axis {axis}")


def test_step_average_covariance_with_bands_matches_double_integral():
    """Against a brute-force midpoint double integral of the kernel over each pair of
    steps (200 sub-points per step): an independent NumPy reference."""
    starts = np.array([0.0, 60.0, 120.0, 3000.0])
    h = np.array([60.0, 60.0, 45.0, 60.0])
    bands = (Band(0.0, 5600.0, 0.4), Band(2 * F1, 5600.0, 1.0))
    ker = AxisKernel("deq", 2.0, 40.0, 0.0, bands)
    C = ker.step_average_covariance(starts, h)
    n = 200
    sub = [a + (np.arange(n) + 0.5) / n * hh for a, hh in zip(starts, h)]
    ref = np.array([[np.mean(ker.value(si[:, None] - sj[None, :])) for sj in sub]
                    for si in sub])
    np.testing.assert_allclose(C, ref, rtol=2e-4, atol=2e-5)


def test_band_variances_of_a_known_signal():
    from inference.noise.band_fit import band_variances

    step = 10.0
    t = np.arange(0.0, 10 * 5600.0, step)
    x = 0.3 + 0.8 * np.sin(2 * math.pi * F1 * t) + 0.5 * np.cos(2 * math.pi * 2 * F1 * t + 0.4) \
        + 2.0 * np.sin(2 * math.pi * t / 60.0)
    v, high = band_variances(x, step, F1, (0, 1, 2, 3))
    np.testing.assert_allclose(v, [0.09, 0.32, 0.125, 0.0], atol=0.01)
    # what is left is the 60 s term alone (variance 2)
    assert np.var(high) == pytest.approx(2.0, rel=0.01)


BANDS_TOML = """
name = "with-bands"
[orbit]
altitude_km = 400.0
inclination_deg = 51.6
[maneuver]
duration_h = 4.0
segments_h = [[0.0, 2.0]]
[measurements]
interval_min = 10.0
sigma_m = 3.3333333
[inference]
gp_kernel = ["deq", "deq", "deq"]
[[inference.gp_bands]]
frequency_cpr = 1
length_s = 5600.0
scale_um_s2 = [0.5, 0.7, 1.1]
"""


def test_scenario_gp_bands_round_trip(tmp_path):
    import tomllib

    from oed.scenario import ScenarioError, load_scenario, scenario_from_dict

    p = tmp_path / "s.toml"
    p.write_text(BANDS_TOML)
    sc = load_scenario(p)
    assert sc.inference.gp_bands == ((1.0, 5600.0, (0.5, 0.7, 1.1)),)
    f_hz, L, scales = sc.inference.gp_bands_hz(sc.orbit)[0]
    assert f_hz == pytest.approx(sc.orbit.mean_motion_rad_s / (2 * math.pi))
    kernels = scenario_kernels(sc)
    assert [k.kind for k in kernels] == ["deq", "deq", "deq"]
    assert [k.bands for k in kernels] == [(Band(f_hz, 5600.0, s),) for s in (0.5, 0.7, 1.1)]
    d = tomllib.loads(BANDS_TOML)
    d["inference"]["gp_bands"][0]["scale_um_s2"] = [0.5, -0.7, 1.1]
    with pytest.raises(ScenarioError, match=r"gp_bands\[0\].scale_um_s2"):
        scenario_from_dict(d)
    d = tomllib.loads(BANDS_TOML)
    d["inference"]["gp_bands"][0]["width"] = 3.0
    with pytest.raises(ScenarioError, match="width"):
        scenario_from_dict(d)
    d = tomllib.loads(BANDS_TOML)
    del d["inference"]["gp_bands"][0]["length_s"]
    with pytest.raises(ScenarioError, match="missing length_s"):
        scenario_from_dict(d)


def test_calibrate_full_on_brahe_data(tmp_path, seed000):
    """4 h of the seed 000 orbit: the whole model error has brahe's drag varying once per
    revolution along-track and the Sun/Moon tides at twice per revolution; the gravity
    component equals the gravity-only series; the written scenario loads with its bands."""
    import argparse
    import json

    from inference.truth.model_error import gravity_error_series
    from oed.cli import inference_commands as commands
    from oed.scenario import load_scenario

    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["calibrate", "seed000-example", "--error", "full", "--hours", "4", "--step", "10",
                              "--bands", "0,1,2", "--scenario-kernel", "fitted", "--out", str(tmp_path)])
    assert args.handler(args) == 0
    data = json.loads((tmp_path / "gp_kernel.json").read_text())
    assert data["error"] == "full" and data["kinds"] == ["deq", "deq", "deq"]
    comp = data["components"]
    assert set(comp) == {"gravity", "sun", "moon", "srp", "drag"}
    assert 0.3 < comp["drag"]["std_um_s2"][1] < 2.0      # NRLMSISE-00 day/night variation
    assert comp["drag"]["std_um_s2"][0] < 0.01           # drag has no radial part
    assert 0.3 < comp["moon"]["std_um_s2"][0] < 1.5      # the Moon's tide, ~1 um/s^2
    assert 2.0 < data["mean_drag_um_s2"] < 2.6
    grav = gravity_error_series(seed000, hours=4.0, step_s=10.0)
    np.testing.assert_allclose(comp["gravity"]["std_um_s2"], grav.error_rsw_um_s2.std(0), rtol=0.02)
    rows = {(r["axis"], r["frequency_cpr"]): r for r in data["band_variances"]}
    # along-track: the once-per-revolution drag line dominates the lowest band
    assert rows[("along_track", 1)]["measured_um2_s4"] > 5 * rows[("along_track", 0)]["measured_um2_s4"]
    sc = load_scenario(tmp_path / "scenario_calibrated.toml")
    assert sc.name == "seed000-example-calibrated"
    # the fitted kernel says where it holds: the orbit and the arc it was fitted on
    head = " ".join(line[2:] for line in (tmp_path / "scenario_calibrated.toml").read_text().splitlines()
                    if line.startswith("# "))
    assert "fitted on the orbit of 'seed000-example'" in head and "over the arc 0-4 h from the epoch" in head
    assert data["scenario_kernel"]["kind"] == "fitted" and data["fitted_on"]["arc_h"] == [0.0, 4.0]
    assert data["fitted_on"]["raan_deg"] == seed000.orbit.raan_deg
    assert sc.inference.gp_kernel == ("deq", "deq", "deq")
    assert len(sc.inference.gp_bands) >= 2
    assert sc.inference.gp_scale_um_s2 == pytest.approx(tuple(data["gp_scale_um_s2"]), rel=1e-3)


def test_ensemble_and_linearized_agree_with_bands(make_scenario):
    """The bands enter the ensemble (sampled paths, step-averaged) and the linearised
    posterior (closed-form step-average covariance) by separate code; on a 4 h brahe arc
    the two thrust sigmas agree to the ensemble's Monte Carlo error, and the bands matter
    (the sigma without them is more than 20 % smaller)."""
    from inference.estimation.methods import infer
    from inference.truth.simulate import simulate_truth

    bands = [{"frequency_cpr": 0, "length_s": 5567.0, "scale_um_s2": [0.66, 0.3, 0.54]},
             {"frequency_cpr": 2, "length_s": 5567.0, "scale_um_s2": [1.5, 1.0, 0.9]}]
    sc = make_scenario("seed000-example", **{"maneuver.duration_h": 4.0, "maneuver.segments_h": [[0.0, 2.0]]},
                       inference={"gp_kernel": ["deq", "deq", "deq"], "gp_scale_um_s2": [7.0, 4.9, 4.9],
                                  "gp_length_s": [56.6, 43.8, 83.8], "gp_bands": bands})
    meas = simulate_truth(sc, seed=2).measurements()
    lin = infer(sc, meas, method="linearized", progress=False, residuals=False)
    ens = infer(sc, meas, method="ensemble", ensemble_size=2000, seed=4, progress=False, residuals=False)
    s_lin, s_ens = lin.estimate("a1")[1], ens.estimate("a1")[1]
    assert s_ens == pytest.approx(s_lin, rel=0.06)
    no_bands = make_scenario(sc, **{"inference.gp_bands": None})
    s_none = infer(no_bands, meas, method="linearized", progress=False, residuals=False).estimate("a1")[1]
    assert s_none < 0.8 * s_lin


def test_slow_drag_band_moves_the_drag_drift_out_of_the_one_orbit_band():
    """The drag error's drift (its one-revolution running mean about the arc mean: here a
    0.02 um/s^2 ramp over the arc, under a 1 cpr line of 1.5 um/s^2 and a constant 0.03 the
    estimated drag absorbs, averaged over two arcs) leaves the 0 cpr band's along-track power
    and becomes an 8 h along-track band; the other axes and bands are untouched."""
    from inference.noise.band_fit import slow_drag_band

    step, P = 5.0, 5560.0
    f_orb = 1.0 / P
    t = np.arange(0.0, 16 * 3600.0, step)
    line = 1.5 * np.sin(2 * np.pi * t / P + 0.3)
    arcs = [0.03 + line, 0.02 * (t / t[-1] - 0.5) + line]
    n = int(round(P / step))
    ramp = 0.02 * t[: t.size - n + 1] / t[-1]  # the running mean of a ramp is a ramp, one revolution shorter
    v = np.mean([0.0, np.var(ramp)])  # NumPy: no drift in arc 1; the ramp's variance in arc 2
    assert v == pytest.approx(0.02**2 / 12 * ((t[-1] - P) / t[-1]) ** 2 / 2, rel=0.02)
    bands = ((0.0, 5560.0, (0.6, 0.05, 0.5)), (1.0, 5560.0, (0.5, 0.7, 1.1)))
    out = slow_drag_band(bands, arcs, step, f_orb, 8 * 3600.0)
    assert out[0][:2] == (0.0, 5560.0) and out[0][2][0] == 0.6 and out[0][2][2] == 0.5
    assert out[0][2][1] == pytest.approx(np.sqrt(0.05**2 - v), rel=1e-3)
    assert out[1] == bands[1]
    assert out[2] == (0.0, 8 * 3600.0, (0.0, pytest.approx(np.sqrt(v), rel=1e-3), 0.0))


def test_slow_drag_band_says_when_the_drift_exceeds_the_band(caplog, monkeypatch):
    """A drift larger than the lowest band's along-track power empties that band (not below
    zero), keeps the drift's whole variance in the new band and warns with both figures."""
    import logging

    from inference.noise.band_fit import slow_drag_band

    step, P = 5.0, 5560.0
    t = np.arange(0.0, 16 * 3600.0, step)
    arcs = [0.2 * (t / t[-1] - 0.5)]
    bands = ((0.0, 5560.0, (0.6, 0.01, 0.5)),)
    monkeypatch.setattr(logging.getLogger("thrust_oed"), "disabled", False)
    with caplog.at_level(logging.WARNING, logger="thrust_oed"):
        out = slow_drag_band(bands, arcs, step, 1.0 / P, 8 * 3600.0)
    assert out[0][2] == (0.6, 0.0, 0.5)
    v = out[1][2][1] ** 2
    assert v > 0.01**2
    msg = " ".join(r.getMessage() for r in caplog.records)
    assert "slow drag band" in msg and f"{v:.3g}" in msg and f"{v - 0.01**2:.3g}" in msg


def test_an_absorbed_along_track_mean_is_not_band_power():
    """A constant along-track error (0.5 um/s^2, what the estimated drag absorbs) leaves the
    along-track 0 cpr band with ``absorbed_mean_axes=(1,)`` and stays in it without; the
    radial axis, whose mean no parameter absorbs, keeps its constant either way.  The
    along-track 0 cpr variance is checked against a NumPy Hann periodogram of the demeaned
    series."""
    from inference.noise.band_fit import band_variances, fit_full_kernels
    from inference.noise.calibration import ErrorSeries

    step, P = 5.0, 5560.0
    t = np.arange(0.0, 12 * 3600.0, step)
    rng = np.random.default_rng(4)
    x = 0.05 * rng.standard_normal((t.size, 3)) + np.outer(np.cos(2 * np.pi * t / P), [1.0, 1.2, 0.8])
    x[:, :2] += 0.5  # a constant radial and along-track error
    series = ErrorSeries(t, x, 30, 70)
    kw = dict(bands_cpr=(0, 1), kinds=("eq", "eq", "eq"))
    _, _, plain = fit_full_kernels(series, step, 1.0 / P, **kw)
    _, _, absorbed = fit_full_kernels(series, step, 1.0 / P, absorbed_mean_axes=(1,), **kw)

    def measured(table, band, axis):
        return next(r for r in table if r["frequency_cpr"] == band and r["axis"] == axis)["measured_um2_s4"]

    y = x[:, 1] - x[:, 1].mean()
    w = np.hanning(y.size + 2)[1:-1]
    p = 2.0 * np.abs(np.fft.rfft(y * w)) ** 2 / (y.size * np.sum(w**2))
    p[0] /= 2.0
    f = np.fft.rfftfreq(y.size, step)
    assert measured(absorbed, 0, "along_track") == pytest.approx(p[f < 0.5 / P].sum(), rel=1e-9)
    assert measured(absorbed, 0, "along_track") < 0.01 < 0.2 < measured(plain, 0, "along_track")
    assert measured(absorbed, 0, "radial") == pytest.approx(measured(plain, 0, "radial"), rel=1e-12)
    assert measured(plain, 0, "radial") > 0.2
    assert band_variances(y, step, 1.0 / P, [0])[0][0] == pytest.approx(measured(absorbed, 0, "along_track"))


def test_band_terms_sit_at_the_power_centroid_of_their_band():
    """Power at 0.35 cpr (inside the lowest band) is centred there, not at 0 cpr, on the
    axis that has it; a line at 1 cpr stays at 1.  Against a NumPy power-weighted mean of
    the Hann periodogram; ``"integer"`` (the default) keeps the bands at 0 and 1 cpr, shared
    by the axes."""
    from inference.noise.band_fit import band_centroids, fit_full_kernels
    from inference.noise.calibration import ErrorSeries

    step, P = 5.0, 5560.0
    t = np.arange(0.0, 16 * 3600.0, step)
    rng = np.random.default_rng(8)
    x = 0.02 * rng.standard_normal((t.size, 3))
    x[:, 1] += 0.3 * np.cos(2 * np.pi * 0.35 * t / P + 0.4) + 1.0 * np.cos(2 * np.pi * t / P)
    x[:, 0] += 0.5 * np.cos(2 * np.pi * t / P + 1.0)
    fc, pw = band_centroids(x[:, 1], step, 1.0 / P, [0, 1])
    w = np.hanning(t.size + 2)[1:-1]
    p = 2.0 * np.abs(np.fft.rfft(x[:, 1] * w)) ** 2 / (t.size * np.sum(w**2))
    p[0] /= 2.0
    f = np.fft.rfftfreq(t.size, step) * P
    m = f < 0.5
    assert fc[0] == pytest.approx(np.sum(f[m] * p[m]) / np.sum(p[m]), rel=1e-12)
    assert fc[0] == pytest.approx(0.35, abs=0.03) and fc[1] == pytest.approx(1.0, abs=0.01)
    assert pw[0] == pytest.approx(np.sum(p[m]), rel=1e-12)
    series = ErrorSeries(t, x, 30, 70)
    kw = dict(bands_cpr=(0, 1), kinds=("eq", "eq", "eq"))
    _, bands, table = fit_full_kernels(series, step, 1.0 / P, band_centres="centroid", band_shapes="line", **kw)
    along = [b for b in bands if b[2][1] > 0]
    assert [round(b[0], 2) for b in along] == [pytest.approx(0.35, abs=0.03), pytest.approx(1.0, abs=0.01)]
    assert all(sum(s > 0 for s in b[2]) == 1 for b in bands)  # one axis per term
    assert next(r for r in table if r["axis"] == "along_track" and r["frequency_cpr"] == 0)["centre_cpr"] == \
        pytest.approx(along[0][0], abs=1e-4)
    _, flat, _ = fit_full_kernels(series, step, 1.0 / P, band_shapes="line", **kw)
    assert [b[0] for b in flat] == [0.0, 1.0]
    with pytest.raises(ValueError, match="band_centres: expected one of centroid, integer"):
        fit_full_kernels(series, step, 1.0 / P, band_centres="peak", **kw)
