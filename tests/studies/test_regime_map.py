"""studies/regime_map.py without the heavy part: the point scenarios (counts, spacing, noise,
the copied kernel), the list of points and the "CW design is enough" verdict."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    "regime_map", Path(__file__).resolve().parents[2] / "studies" / "regime_map.py")
rm = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rm)


def test_point_scenarios_and_the_copied_kernel():
    scs = rm.base_scenarios()
    cal, single = scs["seed000-calibrated"], scs["single-segment"]
    assert single.inference == cal.inference and single.orbit.inclination_deg == 52.0
    assert single.maneuver.duration_s == 36000.0 and single.measurement_count == 50
    p = rm.point_scenario(cal, 30.0, 200)
    assert p.measurements.sigma_m == 30.0 and p.measurement_count == 200
    np.testing.assert_allclose(p.uniform_times_s(), np.linspace(0.0, 57600.0, 200))
    # 200 uniform times are 4.82 min apart: the 5 min spacing scales by 96/199 to 2.41 min
    assert p.measurements.min_spacing_min == pytest.approx(5.0 * 96 / 199)
    base = rm.point_scenario(cal, cal.measurements.sigma_m, 97)  # interval 10 min == count 97
    np.testing.assert_allclose(base.uniform_times_s(), cal.uniform_times_s(), atol=1e-9)
    assert rm.point_scenario(single, 3.0, 20).measurements.min_spacing_min == 5.0
    pts = rm.points(scs)
    assert len(pts) == len(set(pts)) == 2 * 6 + 3 + 3  # the base count at 3.33 m is on both sweeps
    assert ("single-segment", rm.COUNT_SIGMA_M, 50) in pts and ("seed000-calibrated", 100.0, 97) in pts


def _point(sigma_m, uniform, cw, cw_pred):
    sched = {k: {"sigma_inferred": v, "predicted": {"cw": cw_pred, "full": 0.5 * v}, "error_over_sigma": [0.5, -1.5]}
             for k, v in (("uniform", uniform), ("cw", cw), ("full", 0.9 * uniform))}
    return {"name": "s", "sigma_m": sigma_m, "count": 97, "schedules": sched}


def test_cw_enough_needs_both_failures():
    rows = rm.regime_rows([
        _point(0.3, 1.0, 1.2, 0.3),    # worse than uniform and 4x optimistic: not enough
        _point(1.0, 1.0, 1.1, 0.5),    # worse, 2.2x optimistic: not enough
        _point(3.0, 1.0, 1.1, 0.6),    # worse but only 1.83x optimistic: enough
        _point(10.0, 1.0, 0.9, 0.1),   # 9x optimistic but better than uniform: enough
    ])
    assert [r["cw_enough"] for r in rows] == [False, False, True, True]
    assert rows[1]["cw_optimism"] == pytest.approx(2.2)
    assert rm.threshold(rows) == 1.0 and rm.threshold(rows[2:]) is None
    md = rm.markdown_table(rows, 2)
    assert "| s | 1 | 97 | 1 | 1.1 | 0.9 | 0.5 |" in md and "| 1.5 / 1.5 / 1.5 |" in md and "stops being enough at sigma_m <= 1 m" in md
    failed = _point(30.0, 1.0, 1.2, 0.3)
    failed["schedules"]["cw"].update(sigma_inferred=None, error_over_sigma=[])  # the inference could not start
    (row,) = rm.regime_rows([failed])
    assert row["cw_enough"] is None and rm.threshold([row]) is None
    md = rm.markdown_table([row], 2)
    assert "| inference failed | 0.9 | 0.3 | 0.45 | inference failed | n/a | 1.5 / - / 1.5 |" in md and "undecided at 30 m" in md
