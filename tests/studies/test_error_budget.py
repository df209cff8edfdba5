"""studies/error_budget.py on a short arc: the matched truth (the model's own forces) gives the
fit's own tiny error, the drag-only truth a larger one (independent reference: brahe)."""

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "error_budget", Path(__file__).resolve().parents[2] / "studies" / "error_budget.py")
error_budget = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(error_budget)


@pytest.fixture(scope="module")
def short(make_scenario):
    return make_scenario("seed000-calibrated", **{"maneuver.duration_h": 3.0, "maneuver.segments_h": [[0.0, 1.5]],
                                                  "inference.drag_density": "exponential"})


def test_rows_and_summary(short, tmp_path):
    rows = [error_budget.run_row(short, c, r) for c in ("matched", "drag") for r in (0.0, 120.0)]
    matched = [r["z1"] for r in rows if r["config"] == "matched"]
    drag = [r["z1"] for r in rows if r["config"] == "drag"]
    # same forces as the model: the RAAN does not matter, and what is left is the prior's pull
    # on a 3 h arc (measured 0.21) and the integrators' difference
    assert matched[0] == pytest.approx(matched[1], abs=0.02)
    assert max(abs(z) for z in matched) < 0.3
    # NRLMSISE-00 drag depends on the Sun geometry, so on the RAAN
    assert abs(drag[0] - drag[1]) > 0.01
    s = error_budget.summarize(rows)
    assert s["matched"]["count"] == 2 and s["drag"]["mean_z"] == pytest.approx(sum(drag) / 2)
