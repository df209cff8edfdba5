"""Real measurement data in the estimators: the same arc in four formats gives the same
posterior, per-fix noise enters R as the closed form says (linear toy and brahe data), and
glitched fixes are flagged by line, rejected and refitted, and warned about."""

from __future__ import annotations

import brahe as bh
import numpy as np
import pytest
import tomli_w

from inference.estimation import enkf
from inference.estimation.methods import estimate
from inference.estimation.observations import Observations
from inference.estimation.outliers import fix_sigmas
from inference.estimation.settings import EstimationSettings
from inference.truth.simulate import simulate_truth
from oed.frames import brahe_epoch
from oed.measurements import (
    MeasuredPositions,
    measurement_covariance,
    measurement_vector,
    read_measurements,
    write_measurements_csv,
)

GPS_MINUS_UTC_S = 18.0


# ----------------------------------------------------------------------------- four formats
def _gps_iso(epoch) -> str:
    y, mo, d, h, mi, s, ns = epoch.to_datetime_as_time_system(bh.GPS)
    return f"{y:04d}-{mo:02d}-{d:02d}T{h:02d}:{mi:02d}:{int(s):02d}.{int(round(ns)) // 1000000:03d}"


def _write_oem_itrf(path, epochs, r_itrf, v_itrf):
    from brahe.ccsds import OEM

    oem = OEM(originator="test")
    oem.add_segment(object_name="SAT", object_id="X", center_name="EARTH", ref_frame="GCRF", time_system="GPS",
                    start_time=epochs[0], stop_time=epochs[-1])
    for e, r, v in zip(epochs, r_itrf, v_itrf):
        oem.segments[0].add_state(epoch=e, position=list(r), velocity=list(v))
    path.write_text(oem.to_string("KVN").replace("REF_FRAME = GCRF", "REF_FRAME = ITRF2000"))
    return path


def _write_sp3(path, epochs, r_itrf):
    lines = [f"#dP2022  1  1  0  0  0.00000000 {len(epochs):7d} ORBIT IGS14 FIT  TST",
             "## 2190 518400.00000000   600.00000000 59580 0.0000000000000",
             "+    1   L51", "%c L  cc GPS ccc cccc cccc cccc cccc ccccc ccccc ccccc ccccc",
             "%f  1.2500000  1.025000000  0.00000000000  0.000000000000000"]
    for e, (x, y, z) in zip(epochs, np.asarray(r_itrf) / 1e3):
        yy, mo, d, h, mi, s, _ = e.to_datetime_as_time_system(bh.GPS)
        lines += [f"*  {yy:4d} {mo:2d} {d:2d} {h:2d} {mi:2d} {s:11.8f}",
                  f"PL51{x:14.6f}{y:14.6f}{z:14.6f}{999999.999999:14.6f}"]
    path.write_text("\n".join(lines + ["EOF"]) + "\n")
    return path


@pytest.fixture(scope="module")
def four_files(simulated_arc, tmp_path_factory):
    """The short arc as GCRF/seconds CSV, ITRF/GPS-time CSV, OEM in ITRF and SP3: the measured
    GCRF positions go to ITRF with brahe, are rounded to the 1 mm of OEM and SP3, and the GCRF
    file holds brahe's conversion back."""
    sc, truth = simulated_arc
    d = tmp_path_factory.mktemp("four")
    ref = brahe_epoch(sc.orbit.epoch)
    epochs = [ref + float(t) for t in truth.times_s]
    x_itrf = np.array([bh.state_gcrf_to_itrf(e, np.r_[r, v]) for e, r, v in
                       zip(epochs, truth.measured_positions_m, truth.states[:, 3:])])
    r_itrf = np.round(x_itrf[:, :3], 3)
    r_gcrf = np.array([bh.position_itrf_to_gcrf(e, r) for e, r in zip(epochs, r_itrf)])
    files = {
        "gcrf_csv": write_measurements_csv(d / "gcrf.csv", truth.times_s, r_gcrf),
        "itrf_gps_csv": write_measurements_csv(d / "itrf.csv", truth.times_s, r_itrf, frame="ITRF", time_system="GPS",
                                               epochs=[_gps_iso(e) for e in epochs]),
        "oem_itrf": _write_oem_itrf(d / "itrf.oem", epochs, r_itrf, np.round(x_itrf[:, 3:], 6)),
        "sp3": _write_sp3(d / "arc.sp3", epochs, r_itrf),
    }
    return sc, files


def test_same_arc_in_four_formats_gives_the_same_posterior(four_files):
    from inference.dynamics.linearization import Linearization

    sc, files = four_files
    meas = {k: read_measurements(p, sc) for k, p in files.items()}
    ref = meas["gcrf_csv"]
    for k, m in meas.items():
        np.testing.assert_allclose(m.times_s, ref.times_s, atol=1e-9, err_msg=k)
        np.testing.assert_allclose(m.positions_m, ref.positions_m, atol=1e-7, err_msg=k)
    lin = Linearization(sc, ref.times_s, effects=())
    posts = {k: estimate(sc, m, "linearized", EstimationSettings(progress=False), model=lin) for k, m in meas.items()}
    base = posts["gcrf_csv"]
    for k, post in posts.items():
        dev = np.abs(post.mean - base.mean) / base.sigma
        assert np.max(dev) < 1e-6, (k, dev)
        np.testing.assert_allclose(post.sigma, base.sigma, rtol=1e-6)
    assert base.outliers["flagged"] == [] and posts["sp3"].extra["measurement_source"].endswith("arc.sp3")


# ----------------------------------------------------------------------------- per-fix noise
def _observations(times, positions, cov, sigma=3.0):
    lab = tuple(f"fix {i + 1}" for i in range(len(times)))
    return Observations(np.asarray(times, float), positions, measurement_vector(positions), sigma, "toy", cov, lab,
                        np.ones(len(times), bool))


def test_heteroscedastic_ensemble_kalman_matches_the_closed_form():
    """The ensemble methods' path (whiten, perturb with N(0, I), update with sigma 1) on a linear
    toy with a different full 3x3 noise covariance per fix: the Kalman posterior."""
    rng = np.random.default_rng(7)
    m, p, N = 6, 3, 60000
    A = rng.standard_normal((m, 3, 3))
    cov = A @ np.swapaxes(A, 1, 2) * rng.uniform(0.2, 9.0, (m, 1, 1)) + 0.1 * np.eye(3)
    obs_pos = rng.standard_normal((m, 3))
    obs = _observations(np.arange(m) * 60.0, obs_pos, cov)
    R = obs.noise_covariance()
    # the block layout of Eq. 3: fix i, axes a and b at rows a*m + i, b*m + i
    assert R[1 * m + 4, 2 * m + 4] == cov[4, 1, 2] and R[0, 1] == 0.0
    H = rng.standard_normal((3 * m, p))
    mu0, P0 = rng.standard_normal(p), np.diag([4.0, 1.0, 9.0])
    y = obs.vector_m
    Psi = rng.multivariate_normal(mu0, P0, size=N)
    Fw = obs.whiten(Psi @ H.T)
    post = enkf.enkf_update(Psi, enkf.perturb(Fw, 1.0, rng), obs.whiten(y), noise_sigma_m=1.0, predicted=Fw,
                            method="svd")
    K = P0 @ H.T @ np.linalg.inv(H @ P0 @ H.T + R)
    mean_k, cov_k = mu0 + K @ (y - H @ mu0), (np.eye(p) - K @ H) @ P0
    sd = np.sqrt(np.diag(cov_k))
    assert np.all(np.abs(post.mean(axis=0) - mean_k) < 0.03 * sd)  # Monte Carlo: ~0.4 % of sd
    np.testing.assert_allclose(np.cov(post, rowvar=False), cov_k, rtol=0.03, atol=0.03 * np.outer(sd, sd).max())


@pytest.fixture(scope="module")
def arc37(make_scenario, short_arc):
    """The 3 h short arc measured every 5 min (37 fixes), simulated once with brahe."""
    sc = make_scenario(short_arc, prior=None, **{"measurements.interval_min": 5.0,
                                                 "measurements.min_spacing_min": None})
    truth = simulate_truth(sc, seed=5)
    from inference.dynamics.linearization import Linearization

    return sc, truth, Linearization(sc, truth.times_s, effects=())


@pytest.mark.parametrize("process_noise", [True, False])
def test_half_the_fixes_at_three_times_the_noise(arc37, make_scenario, tmp_path, process_noise):
    """Brahe data with every other fix at 3x the noise, their sigmas in the CSV: the linearised
    sigma of the thrust moves to what the closed-form weighting J^T (R + C_n)^-1 J gives (with
    the modelling error, which dominates on this arc, and without it, where the information
    of the noisy half drops ninefold: sigma x sqrt(2 / (1 + 1/9)) = 1.34 for even halves)."""
    from inference.dynamics.linearization import Linearization

    sc, truth, lin = arc37
    if not process_noise:
        sc = make_scenario(sc, **{"inference.process_noise": False})
        lin = Linearization(sc, truth.times_s, effects=())
    s = sc.measurements.sigma_m
    sig = np.where((np.arange(truth.times_s.size) % 2)[:, None] == 1, 3.0 * s, s) * np.ones((1, 3))
    pos = truth.states[:, :3] + np.random.default_rng(11).normal(size=sig.shape) * sig
    path = write_measurements_csv(tmp_path / "het.csv", truth.times_s, pos, sigma_m=sig)
    meas = read_measurements(path, sc)
    het = estimate(sc, meas, "linearized", EstimationSettings(progress=False), model=lin)
    hom = estimate(sc, MeasuredPositions(meas.times_s, meas.positions_m), "linearized",
                   EstimationSettings(progress=False), model=lin)
    psi = het.mean
    free = np.array([k != "fixed" for k in het.prior["kind"]])
    J = lin.evaluate(psi)[1][:, free]
    Cn = lin.noise_covariance(psi, include_measurement=False)
    prior_prec = np.diag(1.0 / np.asarray(het.prior["sigma"])[free] ** 2)

    def closed_form(cov_m2):
        info = J.T @ np.linalg.solve(measurement_covariance(cov_m2, s) + Cn, J) + prior_prec
        return np.sqrt(np.diag(np.linalg.inv(info)))

    diag = np.zeros((sig.shape[0], 3, 3))
    diag[:, range(3), range(3)] = sig**2
    ia = list(het.parameters).index("a1")
    k = list(np.nonzero(free)[0]).index(ia)
    pred_het, pred_hom = closed_form(diag)[k], closed_form(np.full_like(diag, np.nan))[k]
    assert het.estimate("a1")[1] == pytest.approx(pred_het, rel=2e-3)
    assert hom.estimate("a1")[1] == pytest.approx(pred_hom, rel=2e-3)
    ratio = het.estimate("a1")[1] / hom.estimate("a1")[1]
    assert ratio == pytest.approx(pred_het / pred_hom, rel=2e-3)
    assert ratio > (1.2 if not process_noise else 1.005)  # the sigma moved (little where C_n dominates)
    assert het.fit["metric"].startswith("per-fix R (37 of 37")


def test_fix_scores_are_the_leave_one_out_residuals():
    """fix_sigmas against a brute-force refit without the fix on a linear model with a flat
    and a Gaussian prior direction: d_i^2 = e_i^T Cov(e_i)^-1 e_i of the left-out prediction."""
    from scipy import stats

    rng = np.random.default_rng(3)
    k, p = 9, 2
    A = rng.standard_normal((3 * k, 3 * k))
    Sigma = A @ A.T / (3 * k) + np.eye(3 * k)
    J = rng.standard_normal((3 * k, p))
    prec = np.array([0.0, 0.5])
    r = rng.multivariate_normal(np.zeros(3 * k), Sigma)
    got = fix_sigmas(r, Sigma, J, prec)
    for i in (0, 4):
        rows = np.arange(3) * k + i
        rest = np.setdiff1d(np.arange(3 * k), rows)
        S_rr = Sigma[np.ix_(rest, rest)]
        H = J[rest].T @ np.linalg.solve(S_rr, J[rest]) + np.diag(prec)
        delta = np.linalg.solve(H, J[rest].T @ np.linalg.solve(S_rr, r[rest]))
        G = Sigma[np.ix_(rows, rest)] @ np.linalg.inv(S_rr)  # conditional mean of the noise
        pred = J[rows] @ delta + G @ (r[rest] - J[rest] @ delta)
        D = J[rows] - G @ J[rest]
        cov = Sigma[np.ix_(rows, rows)] - G @ Sigma[np.ix_(rest, rows)] + D @ np.linalg.solve(H, D.T)
        e = r[rows] - pred
        d2 = e @ np.linalg.solve(cov, e)
        assert got[i] == pytest.approx(stats.norm.isf(stats.chi2.sf(d2, 3) / 2), rel=1e-8)


# ----------------------------------------------------------------------------- glitches
@pytest.fixture(scope="module")
def glitched(arc37, tmp_path_factory):
    """The 37-fix arc as CSV, clean and with fix 18 (file line 19) 1 km off in x."""
    sc, truth, lin = arc37
    d = tmp_path_factory.mktemp("glitch")
    clean = write_measurements_csv(d / "clean.csv", truth.times_s, truth.measured_positions_m)
    pos = truth.measured_positions_m.copy()
    pos[17, 0] += 1000.0
    bad = write_measurements_csv(d / "glitch.csv", truth.times_s, pos)
    fit = lambda path, **kw: estimate(sc, read_measurements(path, sc), "linearized",  # noqa: E731
                                      EstimationSettings(progress=False, **kw), model=lin)
    return sc, d, bad, fit(clean), fit(bad), fit(bad, outliers="reject")


def test_one_glitch_is_flagged_by_line_and_rejection_restores_the_fit(glitched):
    _, _, _, clean, flag, rej = glitched
    assert [f["line"] for f in flag.outliers["flagged"]] == ["line 19"]
    assert flag.outliers["flagged"][0]["sigma"] > 50 and flag.outliers["rejected"] == []
    assert flag.fit["chi2_per_dof"] > flag.fit["chi2_per_dof_bounds_95"][1]
    m0, s0 = clean.estimate("a1")
    assert abs(flag.estimate("a1")[0] - m0) > 0.5 * s0  # the glitch moves the thrust
    assert abs(rej.estimate("a1")[0] - m0) < 0.2 * s0
    assert [f["line"] for f in rej.outliers["rejected"]] == ["line 19"] and rej.outliers["refits"] == 1
    assert rej.measurement_count == 36 and rej.outliers["flagged"] == [] and clean.outliers["flagged"] == []


def test_cli_warns_and_lists_the_rejected_line(glitched, capsys, tmp_path):
    from oed.cli import main

    sc, _, bad, *_ = glitched
    toml = tmp_path / "arc.toml"
    toml.write_text(tomli_w.dumps(sc.raw))
    assert main(["infer", str(toml), str(bad), "--method", "batch", "--out", str(tmp_path / "o")]) == 1  # FAILED
    out = capsys.readouterr().out
    assert "warning: 1 fix(es) above 5 sigma" in out and "line 19 (" in out
    (verdict,) = [line for line in out.splitlines() if "fit chi^2" in line]  # one line, not a second warning
    assert verdict.startswith("  FAILED: fit chi^2 ") and "over-confident" in verdict
    assert "worst fixes: line 19" in verdict
    from brahe.ccsds import OEM

    oem = OEM.from_file(str(tmp_path / "o" / "fitted_trajectory.oem"))
    assert oem.segments[0].num_states == 37 and oem.segments[0].num_covariances == 37
    assert main(["infer", str(toml), str(bad), "--method", "batch", "--reject-outliers", "--out",
                 str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "rejected 1 fix(es) above 5 sigma and refitted (1 refit(s)): line 19" in out and "warning" not in out
    import json

    post = json.loads((tmp_path / "r" / "posterior.json").read_text())
    assert [f["line"] for f in post["outliers"]["rejected"]] == ["line 19"] and post["outliers"]["action"] == "reject"


def test_glitches_at_the_first_fixes_are_found_too(arc37):
    """The fast subset of studies/glitch_screen.py: three 1 km glitches, one of them the first
    fix (on which the seed 000 position prior is centred), all rejected, no clean fix."""
    sc, truth, lin = arc37
    rng = np.random.default_rng(2)
    pos = truth.measured_positions_m.copy()
    rows = [0, 17, 30]
    u = rng.standard_normal((3, 3))
    pos[rows] += 1000.0 * u / np.linalg.norm(u, axis=1, keepdims=True)
    post = estimate(sc, MeasuredPositions(truth.times_s, pos), "linearized",
                    EstimationSettings(progress=False, outliers="reject"), model=lin)
    assert sorted(f["index"] for f in post.outliers["rejected"]) == rows
    assert post.outliers["flagged"] == [] and post.outliers["worst"][0]["sigma"] < 5.0


def test_ensemble_flags_the_glitch(glitched, arc37):
    sc, _, bad, *_ = glitched
    post = estimate(sc, read_measurements(bad, sc), "ensemble",
                    EstimationSettings(progress=False, ensemble_size=600, seed=1))
    assert [f["line"] for f in post.outliers["flagged"]] == ["line 19"]
    assert post.outliers["worst"][1]["sigma"] < 5.0


@pytest.mark.slow
def test_issue_13_glitch_on_the_calibrated_example(builtin):
    """Issue 13 as reported: seed000-calibrated, fix 41 of 97 1 km off in x, --method
    linearized: flagged by line, the warning's figures, and rejection returns the clean fit."""
    from inference.dynamics.linearization import Linearization
    from inference.estimation.outliers import worst_fixes
    from inference.workflows.headline import thrust_headline

    sc = builtin("seed000-calibrated")
    truth = simulate_truth(sc)
    lin = Linearization(sc, truth.times_s, effects=())
    labels = tuple(f"line {i + 2}" for i in range(truth.times_s.size))
    pos = truth.measured_positions_m.copy()
    pos[39, 0] += 1000.0
    fit = lambda p, **kw: estimate(sc, MeasuredPositions(truth.times_s, p, labels=labels), "linearized",  # noqa: E731
                                   EstimationSettings(progress=False, **kw), model=lin)
    clean, flag, rej = fit(truth.measured_positions_m), fit(pos), fit(pos, outliers="reject")
    assert [f["line"] for f in flag.outliers["flagged"]] == ["line 41"]
    lines = thrust_headline(sc, {"a1": flag.estimate("a1")}, flag.verdict, worst=worst_fixes(flag.outliers))
    assert flag.verdict["direction"] == "over-confident"
    assert lines[0].startswith("  FAILED: fit chi^2 ") and "worst fixes: line 41" in lines[0]
    m0, s0 = clean.estimate("a1")
    assert abs(flag.estimate("a1")[0] - m0) > 3 * s0
    assert abs(rej.estimate("a1")[0] - m0) < 0.2 * s0 and clean.outliers["flagged"] == []
