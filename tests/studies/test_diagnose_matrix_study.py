"""studies/diagnose_matrix.py without running arcs: the cells a run asks for and its top-up
passes, including ``--per-cell 0`` (only the 1x checks and the null arcs)."""

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "diagnose_matrix_study", Path(__file__).resolve().parents[2] / "studies" / "diagnose_matrix.py")
dm = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(dm)


def test_per_cell_zero_runs_only_the_checks_and_the_null_arcs():
    want = dm.targets(0, 30, 60)
    assert want == {**{(e, 1.0): 30 for e in dm.CHECKED}, (None, 1.0): 60}
    chunks = dm.top_up(want, [], {}, dm.MAX_FACTOR)
    assert sorted(c[4] for c in chunks) == sorted(want.values())
    samples = dm.ordered(chunks)
    assert len(samples) == 30 * len(dm.CHECKED) + 60
    # finished, none skipped: no further pass
    results = {s["id"]: {"id": s["id"]} for s in samples}
    assert dm.top_up(want, chunks, results, dm.MAX_FACTOR) == chunks


def test_a_cell_with_skipped_arcs_is_topped_up_in_proportion():
    want = {("srp", 1.5): 4}
    chunks = dm.top_up(want, [], {}, dm.MAX_FACTOR)
    ids = [s["id"] for s in dm.ordered(chunks)]
    results = {i: ({"id": i, "skipped": "bounds"} if k < 2 else {"id": i}) for k, i in enumerate(ids)}
    new = dm.top_up(want, chunks, results, dm.MAX_FACTOR)
    assert new[-1] == (1, "srp", 1.5, 4, 4)  # 2 of 4 valid: 2 missing at a skip rate of 1/2
