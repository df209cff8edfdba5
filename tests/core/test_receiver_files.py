"""Receiver-style measurement files: frames and time systems converted with brahe (ITRF / TEME /
EME2000 and GPS / TAI / TT against GCRF and UTC), per-fix sigmas and OEM covariance blocks
rotated into the GCRF, SP3-c/d, and every bad file of the new kinds named by file and line."""

from __future__ import annotations

import brahe as bh
import numpy as np
import pytest

from oed.frames import brahe_epoch
from oed.measurements import (
    MeasurementFileError,
    read_measurements,
    write_measurements_csv,
)

GPS_MINUS_UTC_S = 18.0  # 2017-2025
TT_MINUS_UTC_S = 69.184


def _arc(n=6, dt_s=600.0):
    """Seed 000-like GCRF positions (m) at n times, s since 2022-01-01 UTC."""
    t = np.arange(n) * dt_s
    w = 2 * np.pi / 5560.0
    r = 6.878e6
    return t, np.c_[r * np.cos(w * t), r * np.sin(w * t) * 0.6, r * np.sin(w * t) * 0.8 + 0.123]


def _iso(epoch, time_system) -> str:
    """brahe's own ISO rendering of ``epoch`` in ``time_system`` (ms resolution suffices here)."""
    y, mo, d, h, mi, s, ns = epoch.to_datetime_as_time_system(time_system)
    return f"{y:04d}-{mo:02d}-{d:02d}T{h:02d}:{mi:02d}:{int(s):02d}.{int(round(ns)):09d}"


@pytest.mark.parametrize("frame,name", [("ITRF", "GPS"), ("TEME", "TAI"), ("EME2000", "TT"), ("MOD", "UT1"),
                                        ("TOD", "TDB")])
def test_csv_in_other_frames_and_time_scales_lands_on_gcrf(tmp_path, seed000, frame, name):
    t, p = _arc()
    ref = brahe_epoch(seed000.orbit.epoch)
    epochs = [ref + float(x) for x in t]
    to_frame = {"ITRF": bh.position_gcrf_to_itrf, "TEME": bh.position_gcrf_to_teme, "MOD": bh.position_gcrf_to_mod,
                "TOD": bh.position_gcrf_to_tod, "EME2000": lambda e, r: bh.position_gcrf_to_eme2000(r)}[frame]
    q = np.array([to_frame(e, r) for e, r in zip(epochs, p)])
    time_system = getattr(bh, name)
    path = write_measurements_csv(tmp_path / "rx.csv", t, q, epochs=[_iso(e, time_system) for e in epochs],
                                  frame=frame, time_system=name)
    m = read_measurements(path, seed000)
    np.testing.assert_allclose(m.times_s, t, atol=1e-9)
    np.testing.assert_allclose(m.positions_m, p, atol=1e-6)
    assert (m.frame, m.time_system) == (frame, name) and m.labels[0] == "line 4"


def test_gps_time_stamps_are_18_s_ahead_of_utc(tmp_path, seed000):
    t, p = _arc(3)
    rows = [f"2022-01-01T00:{10 * k:02d}:18.000,{x!r},{y!r},{z!r}" for k, (x, y, z) in enumerate(p.tolist())]
    path = tmp_path / "g.csv"
    path.write_text("# frame = GCRF\n# time_system = GPS\nepoch,x_m,y_m,z_m\n" + "\n".join(rows) + "\n")
    np.testing.assert_allclose(read_measurements(path, seed000).times_s, t, atol=1e-9)
    # the same instants in TT: 69.184 s ahead of UTC
    rows = [f"2022-01-01T00:{10 * k + 1:02d}:09.184,{x!r},{y!r},{z!r}" for k, (x, y, z) in enumerate(p.tolist())]
    path.write_text("epoch,x_m,y_m,z_m\n" + "\n".join(rows) + "\n")
    m = read_measurements(path, seed000, frame="GCRF", time_system="TT")
    np.testing.assert_allclose(m.times_s, t, atol=1e-6)


def test_per_fix_sigmas_rotate_into_gcrf(tmp_path, seed000):
    t, p = _arc(4)
    ref = brahe_epoch(seed000.orbit.epoch)
    q = np.array([bh.position_gcrf_to_itrf(ref + float(x), r) for x, r in zip(t, p)])
    sig = np.array([[1.0, 2.0, 3.0], [np.nan] * 3, [4.0, 4.0, 4.0], [0.5, 7.0, 2.0]])
    path = write_measurements_csv(tmp_path / "s.csv", t, q, sigma_m=sig, frame="ITRF")
    assert ",,," in path.read_text()  # the fix without sigmas is written empty
    m = read_measurements(path, seed000)
    for i in (0, 2, 3):
        M = np.asarray(bh.rotation_itrf_to_gcrf(ref + float(t[i])))
        np.testing.assert_allclose(m.covariance_m2[i], M @ np.diag(sig[i] ** 2) @ M.T, atol=1e-12)
    assert np.all(np.isnan(m.covariance_m2[1]))


def _oem_with_covariance(tmp_path, seed000, C_km2, frame="ITRF2000", time_system="GPS", n=3):
    from brahe.ccsds import OEM

    t, p = _arc(n)
    ref = brahe_epoch(seed000.orbit.epoch)
    epochs = [ref + float(x) for x in t]
    oem = OEM(originator="test")
    oem.add_segment(object_name="SAT", object_id="X", center_name="EARTH", ref_frame="GCRF", time_system=time_system,
                    start_time=epochs[0], stop_time=epochs[-1])
    seg = oem.segments[0]
    for e, r in zip(epochs, p):
        x = bh.state_gcrf_to_itrf(e, np.r_[r, 1.0, 2.0, 3.0]) if frame.startswith("ITRF") else np.r_[r, 1.0, 2.0, 3.0]
        seg.add_state(epoch=e, position=list(x[:3]), velocity=list(x[3:]))
    text = oem.to_string("KVN").replace("REF_FRAME = GCRF", f"REF_FRAME = {frame}")
    cov = "\n".join(f"EPOCH = {ln.split()[0]}\n" + "\n".join(" ".join(f"{C_km2[i, j]:.10e}" for j in range(i + 1))
                                                         for i in range(6))
                    for ln in text.splitlines() if ln.startswith("2022-"))
    path = tmp_path / "c.oem"
    path.write_text(text + f"\nCOVARIANCE_START\n{cov}\nCOVARIANCE_STOP\n")
    return path, t, p, epochs


def test_oem_in_itrf_gps_with_covariance_blocks(tmp_path, seed000):
    C = np.diag([1e-6, 4e-6, 9e-6, 1e-8, 1e-8, 1e-8])
    C[0, 1] = C[1, 0] = 1e-6
    path, t, p, epochs = _oem_with_covariance(tmp_path, seed000, C)
    m = read_measurements(path, seed000)
    np.testing.assert_allclose(m.times_s, t, atol=1e-6)
    np.testing.assert_allclose(m.positions_m, p, atol=2e-3)  # KVN: 1 mm in ITRF
    M = np.asarray(bh.rotation_itrf_to_gcrf(epochs[1]))
    np.testing.assert_allclose(m.covariance_m2[1], M @ (C[:3, :3] * 1e6) @ M.T, rtol=1e-9)
    assert (m.frame, m.time_system) == ("ITRF", "GPS")


def _sp3(p_km, satellite="L51", others=(), system="GPS", sdev=None, eof=True):
    ids = [satellite, *others]
    lines = [f"#dP2022  1  1  0  0  0.00000000 {len(p_km):7d} ORBIT IGS14 FIT  TST",
             "## 2190 518400.00000000   600.00000000 59580 0.0000000000000",
             f"+  {len(ids):3d}   " + "".join(f"{s:>3s}" for s in ids),
             "++         0",
             f"%c L  cc {system} ccc cccc cccc cccc cccc ccccc ccccc ccccc ccccc",
             "%f  1.2500000  1.025000000  0.00000000000  0.000000000000000",
             "/* test file"]
    for k, (x, y, z) in enumerate(p_km):
        lines.append(f"*  2022  1  1  0 {10 * k:2d}  0.00000000")
        rec = f"P{satellite}{x:14.6f}{y:14.6f}{z:14.6f}{999999.999999:14.6f}"
        lines.append(rec + ("" if sdev is None else f" {sdev:2d} {sdev:2d} {sdev:2d}"))
        for o in others:
            lines.append(f"P{o}{x + 100:14.6f}{y:14.6f}{z:14.6f}{999999.999999:14.6f}")
    return "\n".join(lines + (["EOF"] if eof else [])) + "\n"


def test_sp3_one_satellite_in_itrf_gps(tmp_path, seed000):
    t, p = _arc(4)
    ref = brahe_epoch(seed000.orbit.epoch)
    # SP3 epochs are GPS time: the fixes are at GPS 00:00, 00:10, ... = UTC - 18 s
    epochs = [ref + float(x) - GPS_MINUS_UTC_S for x in t]
    q_km = np.round(np.array([bh.position_gcrf_to_itrf(e, r) for e, r in zip(epochs, p)]) / 1e3, 6)
    path = tmp_path / "o.sp3"
    path.write_text(_sp3(q_km, others=("L52",), sdev=10))
    with pytest.raises(MeasurementFileError, match=r"line 3: 2 satellites \(L51, L52\); choose one"):
        read_measurements(path)
    m = read_measurements(path, satellite="L51")
    np.testing.assert_allclose(m.times_s, t, atol=1e-9)  # without a scenario: from the first fix
    back = np.array([bh.position_itrf_to_gcrf(e, r * 1e3) for e, r in zip(epochs, q_km)])
    np.testing.assert_allclose(m.positions_m, back, atol=1e-6)
    assert m.labels[1] == "line 12"
    np.testing.assert_allclose(np.trace(m.covariance_m2[0]), 3 * (1.25**10 / 1e3) ** 2, rtol=1e-12)


@pytest.mark.parametrize("case,fragment", [
    ("unknown_frame", "line 1: unknown frame 'MOON_FIXED'"),
    ("no_time_system", "line 3: epoch '2022-01-01T00:00:00.000' has no time system"),
    ("conflict", "line 1: the file declares frame ITRF but GCRF was given"),
    ("z_vs_gps", "line 4: epoch '2022-01-01T00:00:00Z' ends in Z (UTC) but the time system is GPS"),
    ("bad_sigma", "line 2: sigmas must be positive finite metres, got 1, -2, 1"),
    ("bad_epoch", "line 4: expected an ISO 8601 epoch"),
])
def test_bad_receiver_csv_names_file_and_line(tmp_path, seed000, case, fragment):
    row = "2022-01-01T00:00:00.000,6878000.0,0.0,1.0"
    row2 = "2022-01-01T00:10:00.000,0.0,6878000.0,1.0"
    text = {
        "unknown_frame": f"# frame = MOON_FIXED\nepoch,x_m,y_m,z_m\n{row}\n{row2}\n",
        "no_time_system": f"# frame = ITRF\nepoch,x_m,y_m,z_m\n{row}\n{row2}\n",
        "conflict": f"# frame = ITRF\n# time_system = UTC\nepoch,x_m,y_m,z_m\n{row}\n{row2}\n",
        "z_vs_gps": "# frame = GCRF\n# time_system = GPS\nepoch,x_m,y_m,z_m\n2022-01-01T00:00:00Z,6878000.0,0.0,1.0\n",
        "bad_sigma": "time_s,x_m,y_m,z_m,sigma_x_m,sigma_y_m,sigma_z_m\n0.0,6878000.0,0.0,1.0,1,-2,1\n",
        "bad_epoch": "# frame = GCRF\n# time_system = UTC\nepoch,x_m,y_m,z_m\n2022-01-01 noon,6878000.0,0.0,1.0\n",
    }[case]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MeasurementFileError) as info:
        read_measurements(path, seed000, frame="GCRF" if case == "conflict" else None)
    assert str(path) in str(info.value) and fragment in str(info.value), str(info.value)


def test_sp3_without_the_satellite_and_truncated(tmp_path):
    p_km = np.array([[6878.0, 0.0, 1.0], [0.0, 6878.0, 1.0]])
    path = tmp_path / "o.sp3"
    path.write_text(_sp3(p_km))
    with pytest.raises(MeasurementFileError, match=r"o.sp3: line 3: satellite G07 is not in the file \(it lists L51\)"):
        read_measurements(path, satellite="G07")
    path.write_text(_sp3(p_km, eof=False))
    with pytest.raises(MeasurementFileError, match="o.sp3: line 11: no 'EOF' line"):
        read_measurements(path)
    path.write_text(_sp3(p_km).replace("   0.000000   ", "   abc        ", 1).replace("6878.000000", "   x.000000", 1))
    with pytest.raises(MeasurementFileError, match=r"o.sp3: line 9: expected x in km in columns 5-18"):
        read_measurements(path)


def test_oem_covariance_not_positive_definite_names_its_line(tmp_path, seed000):
    C = np.diag([1e-6, -4e-6, 9e-6, 1e-8, 1e-8, 1e-8])
    path, *_ = _oem_with_covariance(tmp_path, seed000, C, frame="GCRF")
    lines = path.read_text().splitlines()
    first_cov = next(i for i, ln in enumerate(lines, start=1) if ln.startswith("EPOCH ="))
    with pytest.raises(MeasurementFileError, match=rf"c.oem: line {first_cov}: covariance is not positive definite "
                                                   r"\(smallest eigenvalue -4 m\^2\)"):
        read_measurements(path, seed000)


def test_oem_unknown_frame_and_conflicting_option(tmp_path, seed000):
    path, *_ = _oem_with_covariance(tmp_path, seed000, np.eye(6) * 1e-6, frame="GCRF")
    with pytest.raises(MeasurementFileError, match="segment 1: the file declares frame GCRF but ITRF was given"):
        read_measurements(path, seed000, frame="ITRF")
    path.write_text(path.read_text().replace("REF_FRAME = GCRF", "REF_FRAME = MCMF"))
    with pytest.raises(MeasurementFileError, match="c.oem"):
        read_measurements(path, seed000)
