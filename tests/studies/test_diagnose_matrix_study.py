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


def test_the_thrust_check_draws_biasing_arcs_until_a_cell_holds_enough():
    cells = {("thrust_timing_offset", 1.5): 20}
    main = dm.top_up(cells, [], {}, dm.MAX_FACTOR)
    ids = [s["id"] for s in dm.ordered(main)]
    # 4 of the 20 space-filling arcs bias the thrust by > 2 sigma and were named
    big = {"named_or_ambiguous": True, "status": "gap closed",
           "predicted_thrust_bias": [{"segment": "a1", "bias_over_sigma": 2.5}]}
    results = {i: ({"id": i, **big} if k < 4 else {"id": i, "named_or_ambiguous": True}) for k, i in enumerate(ids)}
    first = dm.biasing_top_up(cells, 15, main, results)
    assert first[-1] == (1, "thrust_timing_offset", 1.5, 0, 33, True)  # 11 missing at the prior yield of 1/3
    tops = dm.ordered([first[-1]])
    assert all(s["id"].startswith("thrust_timing_offset@1.5+biasing#") and s["min_bias_sigma"] == 2.0 for s in tops)
    assert not {s["id"] for s in tops} & set(ids)  # its own sequence
    # a fifth of the draws biased: the 11 - 6 = 5 missing take 5 / (6 / 33) = 28 more draws
    for k, s in enumerate(tops):
        results[s["id"]] = {"id": s["id"], **big} if k < 6 else {"id": s["id"], "skipped": "below"}
    second = dm.biasing_top_up(cells, 15, first, results)
    assert second[-1] == (2, "thrust_timing_offset", 1.5, 33, 28, True)
    for s in dm.ordered([second[-1]]):
        results[s["id"]] = {"id": s["id"], **big}
    assert dm.biasing_top_up(cells, 15, second, results) == second  # 38 >= 15: done


def test_a_cell_no_draw_of_whose_pass_biases_the_thrust_stops():
    cells = {("srp", 1.5): 20}
    chunks = [(0, "srp", 1.5, 0, 45, True)]
    results = {s["id"]: {"id": s["id"], "skipped": "below"} for s in dm.ordered(chunks)}
    assert dm.biasing_top_up(cells, 15, chunks, results) == chunks


def test_biasing_arcs_count_in_the_thrust_check_only():
    from inference.workflows.diagnose.matrix import KERNELS, summarize

    def run(i, top, b, a, named=True):
        r = {"id": f"thrust_drift@3{'+biasing' * top}#{i:03d}", "cell": "thrust_drift@3", "effect": "thrust_drift",
             "multiple": 3.0, "kernel": KERNELS[i % 2], "named": named, "screened": named,
             "named_or_ambiguous": named, "gap_closed": True, "status": "gap closed", "runtime_s": 1.0,
             "predicted_thrust_bias": [{"segment": "a1", "bias_over_sigma": b}],
             "thrust_before": {"bias_over_sigma": b}, "thrust_after": {"bias_over_sigma": a}}
        return {**r, "min_bias_sigma": 2.0} if top else r

    runs = [run(0, False, 3.0, 0.5), run(1, False, 1.0, 0.2, named=False), run(0, True, 2.5, -1.5),
            {"id": "thrust_drift@3+biasing#001", "cell": "thrust_drift@3", "effect": "thrust_drift", "multiple": 3.0,
             "kernel": KERNELS[1], "min_bias_sigma": 2.0, "skipped": "below", "runtime_s": 0.5}]
    c = summarize(runs)["cells"]["thrust_drift@3"]
    assert (c["named"]["k"], c["named"]["n"], c["skipped"]) == (1, 2, 0)  # the space-filling draws only
    assert (c["bias_removed"]["k"], c["bias_removed"]["n"]) == (1, 2)  # 0.5 and -1.5 sigma after
    assert abs(c["bias_after_rms_sigma"] - ((0.25 + 2.25) / 2) ** 0.5) < 1e-12
    assert c["biasing_topup"] == {"diagnosed": 1, "skipped": 1}
    row = next(line for line in dm.markdown(summarize(runs)).splitlines() if line.startswith("| thrust_drift@3"))
    assert "+ 1 biasing (1 drawn below 2 sigma)" in row
