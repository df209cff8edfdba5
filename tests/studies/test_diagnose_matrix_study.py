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


def test_markdown_reports_the_bias_left_after_the_addition():
    from inference.workflows.diagnose.matrix import KERNELS, summarize

    runs = [{"id": f"thrust_drift@3#{i:03d}", "cell": "thrust_drift@3", "effect": "thrust_drift", "multiple": 3.0,
             "kernel": KERNELS[i % 2], "named": True, "screened": True, "named_or_ambiguous": True,
             "gap_closed": True, "status": "gap closed", "runtime_s": 1.0,
             "predicted_thrust_bias": [{"segment": "a1", "bias_over_sigma": b}],
             "thrust_before": {"bias_over_sigma": b}, "thrust_after": {"bias_over_sigma": a}}
            for i, (b, a) in enumerate([(3.0, 0.5), (-4.0, 1.5), (1.0, 0.2)])]
    row = next(line for line in dm.markdown(summarize(runs)).splitlines() if line.startswith("| thrust_drift@3"))
    # two arcs biased > 2 sigma before: after, 0.5 and 1.5 sigma (rms sqrt((0.25 + 2.25) / 2) = 1.12)
    assert "| 1/2 / 2/2 (1.12) |" in row and "| 3/3 (100%) |" in row
