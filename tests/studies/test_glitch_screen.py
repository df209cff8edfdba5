"""studies/glitch_screen.py without the 100 arcs: the glitched arcs it draws, its summary, and
the linearised screen on a few arcs of the short brahe arc (the full run is in docs/validation/truths.md)."""

import importlib.util
from pathlib import Path

import numpy as np

_spec = importlib.util.spec_from_file_location(
    "glitch_screen", Path(__file__).resolve().parents[2] / "studies" / "glitch_screen.py")
gs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gs)


class _Truth:
    times_s = np.arange(97) * 600.0
    states = np.c_[np.full((97, 3), 7.0e6), np.zeros((97, 3))]


def test_arcs_have_ten_distinct_one_km_glitches():
    a, rows = gs.arc_measurements(_Truth, 0.0, seed=3)
    b, _ = gs.arc_measurements(_Truth, 0.0, seed=3)
    np.testing.assert_array_equal(a.positions_m, b.positions_m)  # seeded
    assert len(set(rows.tolist())) == 10
    off = np.linalg.norm(a.positions_m - _Truth.states[:, :3], axis=1)
    np.testing.assert_allclose(off[rows], 1000.0, rtol=1e-12)
    assert np.all(off[np.setdiff1d(np.arange(97), rows)] == 0.0)


def test_summary_counts():
    recs = [{"missed": [], "clean_rejected": [], "min_glitch_sigma": 200.0, "final_worst_sigma": 3.0, "wall_s": 1.0},
            {"missed": [4], "clean_rejected": [7], "min_glitch_sigma": 150.0, "final_worst_sigma": 4.0, "wall_s": 3.0}]
    s = gs.summarize(recs)
    assert (s["arcs"], s["arcs_all_glitches_flagged"], s["arcs_no_clean_fix_rejected"]) == (2, 1, 1)
    assert s["smallest_glitch_sigma"] == 150.0 and s["largest_final_sigma"] == 4.0 and s["mean_wall_s"] == 2.0


def test_linear_screen_on_the_short_arc(simulated_arc):
    """Three arcs of the 19-fix short arc, each with three 1 km glitches: all found, no clean fix."""
    from inference.dynamics.linearization import Linearization

    sc, truth = simulated_arc
    screen = gs.LinearScreen(sc, truth, Linearization(sc, truth.times_s, effects=()))
    recs = [screen.run(truth, seed, glitches=3) for seed in range(3)]
    for r in recs:
        assert len(r["glitched"]) == 3
        assert r["missed"] == [] and r["clean_rejected"] == [], r
        assert r["min_glitch_sigma"] > 20 and r["final_worst_sigma"] < 5
