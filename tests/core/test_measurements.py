"""Measurement files: native CSV and CCSDS OEM round trips, and every bad-input error
naming the file and line."""

from __future__ import annotations

import numpy as np
import pytest

from oed.measurements import (
    MeasurementFileError,
    check_times,
    read_measurements,
    write_measurements_csv,
    write_measurements_oem,
)


def _orbit_like(n=10, dt_s=600.0):
    t = np.arange(n) * dt_s
    w = 2 * np.pi / 5560.0
    r = 6.789e6
    p = np.c_[r * np.cos(w * t), r * np.sin(w * t) * 0.6, r * np.sin(w * t) * 0.8 + 0.123]
    return t, p


def _write(tmp_path, text, name="m.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD_ROWS = ["0.0,6789000.0,0.0,0.0", "600.0,6000000.0,3000000.0,1000000.0", "1200.0,0.0,6789000.0,5.0"]
HEADER = "time_s,x_m,y_m,z_m"


def test_csv_round_trip_exact(tmp_path, seed000):
    t, p = _orbit_like()
    path = write_measurements_csv(tmp_path / "m.csv", t, p)
    assert path.read_text().splitlines()[0] == HEADER
    m = read_measurements(path, seed000)
    np.testing.assert_array_equal(m.times_s, t)
    np.testing.assert_array_equal(m.positions_m, p)
    assert m.positions_m.shape == (10, 3)
    assert m.source == str(path)
    v = m.measurement_vector()
    np.testing.assert_array_equal(v[:10], p[:, 0])
    np.testing.assert_array_equal(v[10:20], p[:, 1])


def test_csv_comments_and_blank_lines_skipped(tmp_path):
    path = _write(tmp_path, "# produced by hand\n" + HEADER + "\n\n" + "\n".join(GOOD_ROWS) + "\n# end\n")
    assert read_measurements(path).count == 3


@pytest.mark.parametrize("fmt", ["KVN", "XML", "JSON"])
def test_oem_round_trip(tmp_path, seed000, fmt):
    t, p = _orbit_like()
    path = write_measurements_oem(tmp_path / f"m.{fmt.lower()}", t, p, seed000.orbit.epoch, fmt=fmt)
    m = read_measurements(path, seed000)
    np.testing.assert_allclose(m.times_s, t, atol=1e-6)
    # KVN stores km with 6 decimals (1 mm); XML/JSON at full precision
    np.testing.assert_allclose(m.positions_m, p, atol=1e-3)
    assert m.epoch == seed000.orbit.epoch


def test_oem_without_scenario_counts_from_first_state(tmp_path, seed000):
    t, p = _orbit_like()
    path = write_measurements_oem(tmp_path / "m.oem", t + 30.0, p, seed000.orbit.epoch)
    m = read_measurements(path)
    np.testing.assert_allclose(m.times_s, t, atol=1e-6)


def _expect(tmp_path, text, *fragments, scenario=None, name="m.csv"):
    path = _write(tmp_path, text, name)
    with pytest.raises(MeasurementFileError) as info:
        read_measurements(path, scenario)
    msg = str(info.value)
    assert str(path) in msg
    for frag in fragments:
        assert frag in msg, msg
    return msg


def test_wrong_header(tmp_path):
    _expect(tmp_path, "t,x,y,z\n" + "\n".join(GOOD_ROWS), "line 1", "header")


def test_missing_header_numbers_first(tmp_path):
    _expect(tmp_path, "\n".join(GOOD_ROWS), "line 1", "header")


def test_empty_file(tmp_path):
    _expect(tmp_path, "", "empty")


def test_non_numeric(tmp_path):
    rows = GOOD_ROWS.copy()
    rows[1] = "600.0,abc,3000000.0,1000000.0"
    _expect(tmp_path, HEADER + "\n" + "\n".join(rows), "line 3", "non-numeric")


def test_nan(tmp_path):
    rows = GOOD_ROWS.copy()
    rows[2] = "1200.0,nan,6789000.0,5.0"
    _expect(tmp_path, HEADER + "\n" + "\n".join(rows), "line 4", "NaN")


def test_wrong_field_count(tmp_path):
    rows = GOOD_ROWS.copy()
    rows[0] = "0.0,6789000.0,0.0"
    _expect(tmp_path, HEADER + "\n" + "\n".join(rows), "line 2", "4 comma-separated")


def test_unsorted_times(tmp_path):
    rows = [GOOD_ROWS[0], GOOD_ROWS[2], GOOD_ROWS[1]]
    _expect(tmp_path, HEADER + "\n" + "\n".join(rows), "line 4", "backwards")


def test_duplicate_times(tmp_path):
    rows = GOOD_ROWS + ["1200.0,0.0,6789000.0,7.0"]
    _expect(tmp_path, HEADER + "\n" + "\n".join(rows), "line 5", "duplicate")


def test_positions_in_km(tmp_path):
    rows = GOOD_ROWS.copy()
    rows[1] = "600.0,6000.0,3000.0,1000.0"
    _expect(tmp_path, HEADER + "\n" + "\n".join(rows), "line 3", "kilometres")


def test_position_inside_earth(tmp_path):
    rows = GOOD_ROWS.copy()
    rows[1] = "600.0,600000.0,300000.0,100000.0"
    _expect(tmp_path, HEADER + "\n" + "\n".join(rows), "line 3", "inside the Earth")


def test_time_outside_maneuver(tmp_path, seed000):
    rows = GOOD_ROWS + [f"{seed000.maneuver.duration_s + 1.0},0.0,6789000.0,5.0"]
    _expect(tmp_path, HEADER + "\n" + "\n".join(rows), "line 5", "outside the maneuver", scenario=seed000)
    rows = ["-5.0,6789000.0,0.0,0.0"] + GOOD_ROWS[1:]
    _expect(tmp_path, HEADER + "\n" + "\n".join(rows), "line 2", "outside", scenario=seed000)


def test_time_outside_ok_without_scenario(tmp_path):
    rows = ["-5.0,6789000.0,0.0,0.0"] + GOOD_ROWS[1:]
    assert read_measurements(_write(tmp_path, HEADER + "\n" + "\n".join(rows))).count == 3


def test_too_few_rows(tmp_path):
    _expect(tmp_path, HEADER + "\n" + GOOD_ROWS[0] + "\n", "only 1", "at least 2")


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_measurements(tmp_path / "nothing.csv")


def test_oem_km_positions_flagged_with_line(tmp_path, seed000):
    t, p = _orbit_like(5)
    p[3] /= 1000.0  # a row in km: 6789 "m"
    path = write_measurements_oem(tmp_path / "m.oem", t, p, seed000.orbit.epoch)
    lines = path.read_text().splitlines()
    data = [i for i, ln in enumerate(lines, start=1) if ln.startswith("2022-")]
    with pytest.raises(MeasurementFileError, match=f"line {data[3]}: .*kilometres"):
        read_measurements(path, seed000)


def test_oem_unsorted_flagged(tmp_path, seed000):
    t, p = _orbit_like(5)
    path = write_measurements_oem(tmp_path / "m.oem", t, p, seed000.orbit.epoch)
    lines = path.read_text().splitlines()
    data = [i for i, ln in enumerate(lines) if ln.startswith("2022-")]
    lines[data[2]], lines[data[3]] = lines[data[3]], lines[data[2]]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MeasurementFileError, match=f"line {data[3] + 1}: time goes backwards"):
        read_measurements(path, seed000)


def test_oem_garbage(tmp_path):
    _expect(tmp_path, "CCSDS_OEM_VERS = 3.0\nthis is not an OEM\n", "not a readable CCSDS OEM", name="bad.oem")


def test_writer_shape_check(tmp_path):
    with pytest.raises(ValueError, match="positions_m"):
        write_measurements_csv(tmp_path / "x.csv", [0.0, 1.0], np.zeros((3, 3)))


def test_check_times_messages():
    """The one time validator: entries labelled NAME[i] (0-based) or by the caller's labels,
    plain numbers, the first offending entry reported."""
    np.testing.assert_array_equal(check_times([0, 600, 1200.5]), [0.0, 600.0, 1200.5])
    cases = [
        (([0.0, 600.0, 600.0],), {}, r"^times_s\[2\]: duplicate time: 600 s after 600 s"),
        (([0.0, 600.0, 300.0],), {"name": "k"}, r"^k\[2\]: time goes backwards: 300 s after 600 s"),
        (([0.0, float("nan")],), {}, r"^times_s\[1\]: NaN or infinite time$"),
        (([-1.0, 5.0],), {}, r"^times_s\[0\]: time -1 s is before the scenario epoch"),
        (([0.0, 7200.5],), {"duration_s": 7200.0}, r"^times_s\[1\]: time 7200.5 s lies outside the maneuver \[0, 7200\] s$"),
        (([0.0],), {"min_count": 2}, r"^times_s: only 1 time\(s\); at least 2 are needed$"),
        (([0.0, 5.0, 1.0],), {"name": "f.csv", "where": ["line 2", "line 3", "line 4"]},
         r"^f.csv: line 4: time goes backwards"),
    ]
    for args, kw, msg in cases:
        with pytest.raises(ValueError, match=msg):
            check_times(*args, **kw)
    assert check_times([-1.0, 5.0], nonnegative=False).tolist() == [-1.0, 5.0]
    with pytest.raises(MeasurementFileError):
        check_times([1.0, 1.0], error=MeasurementFileError)
