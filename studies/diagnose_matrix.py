"""The test matrix of ``thrust-oed diagnose`` (issue 12), resumable.

Arcs of seed 000's orbit drawn space-filling over arc length 6-16 h, measurement spacing
5-20 min and firing fraction 1/4-1/2 (thrust 25 um/s^2 from t = 0), with the two kernels
(seed 000's Table 3, and ``kernel = "empirical"`` on seed 000's 16 h arc against the model); see :mod:`inference.workflows.diagnose.matrix` for
one arc.  Cells:

* every effect with a truth knob at 1.5x and 3x its minimum detectable strength
  (``--per-cell`` arcs each, default 20);
* the yaw, the timing offset, SRP and the measurement bias at 1x (``--per-check``, default
  30): the minimum detectable strength itself is checked (80 +/- 15 % found by the first
  screening, which is what it predicts; the named rate beside it adds the confirmation);
* null arcs with natural Sun and Moon (``--null``, default 60);
* the thrust check: each effect cell topped up with its own biasing draws until it holds
  ``--biasing`` arcs (default 15) whose hidden effect would bias the thrust by more than 2
  sigma if missed and that the diagnosis named (or reported ambiguous); a draw below that bias
  is skipped before its truth is simulated, and these arcs count in the thrust check only.

An arc whose strength would leave the effect's plausible bounds is skipped; a cell short
of valid arcs is topped up with its next space-filling points (``--rounds`` passes).
Finished arcs are kept in OUT/samples (:func:`inference.workflows.campaign.run_campaign`):
re-run the same command to resume.

    nice -n 10 python studies/diagnose_matrix.py [--out studies/out/diagnose_matrix] [--workers 2]
        [--executor local|serial|dask|dask=ADDRESS] [--per-cell 20] [--per-check 30] [--null 60]
        [--biasing 15]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from oed.results import write_json

MULTIPLES = (1.5, 3.0)
MAX_FACTOR = 5.0
"""A cell short of valid arcs is topped up to at most this multiple of its target (3 until
session 14 left the 3x mass depletion at 16 of 20 arcs: 44 of its 60 draws exceed the
plausible depletion rate on short arcs)."""
CHECKED = ("thrust_misalignment_crosstrack", "thrust_timing_offset", "srp", "measurement_bias")


def targets(per_cell: int, per_check: int, null: int) -> dict:
    """``(effect, multiple) -> valid arcs wanted``; ``(None, 1.0)`` the null arcs."""
    from inference.workflows.diagnose.matrix import MATRIX_EFFECTS

    out = {(e, m): per_cell for e in MATRIX_EFFECTS for m in MULTIPLES}
    out.update({(e, 1.0): per_check for e in CHECKED})
    out[(None, 1.0)] = null
    return {cell: n for cell, n in out.items() if n > 0}  # --per-cell 0: only the 1x checks and the null arcs


def top_up(want: dict, chunks: list, results: dict, max_factor: float) -> list:
    """The chunks ``(pass, effect, multiple, start, count)`` of the sample list after one
    more pass: a finished cell short of valid arcs gets as many next points as it misses,
    scaled by its skip rate so far (at most ``max_factor`` x its target in all); a cell
    none of whose arcs was plausible is left as it is."""
    from inference.workflows.diagnose.matrix import draw_cell

    if not chunks:
        return [(0, e, m, 0, n) for (e, m), n in want.items()]
    out = list(chunks)
    round_ = max(c[0] for c in chunks) + 1
    for (e, m), n_want in want.items():
        n = sum(c[4] for c in chunks if (c[1], c[2]) == (e, m) and len(c) == 5)
        rs = [results.get(s["id"]) for s in draw_cell(e, m, 0, n)]
        if any(r is None for r in rs):
            continue  # failed arcs: a re-run retries them first
        valid = sum("skipped" not in r for r in rs)
        if 0 < valid < n_want:  # a cell with no plausible arc at all is reported as such, not topped up
            extra = min(int(max_factor * n_want) - n, math.ceil((n_want - valid) * n / max(valid, 1)))
            if extra > 0:
                out.append((round_, e, m, n, extra))
    return out


THRUST_EFFECTS = ("drag_variation", "mass_depletion", "thrust_drift", "thrust_misalignment_crosstrack",
                  "thrust_misalignment_radial", "thrust_timing_offset")
"""The effects whose cells hold arcs that bias the thrust (the measurement bias, SRP, the Sun and
the Moon at their cells' strengths move it by less than 2 sigma): the cells of the thrust check."""
BIASING_PASSES = 6
"""Passes of the thrust check's top-up (each estimates the cell's biasing yield afresh)."""
MAX_BIASING_DRAWS = 240
"""The most biasing draws of one cell (most are skipped at the plan, which costs ~1 s)."""


def _big(r) -> bool:
    from inference.workflows.diagnose.matrix import BIASING_SIGMA, _predicted_bias

    return bool(r and "skipped" not in r and r.get("named_or_ambiguous") and _predicted_bias(r) > BIASING_SIGMA)


def biasing_top_up(cells, n_want: int, chunks: list, results: dict) -> list:
    """The chunks after one more pass of the thrust check: an effect cell with fewer than
    ``n_want`` biasing arcs (space-filling and biasing draws together; ``cells``: the
    ``(effect, multiple)`` cells) gets its next biasing
    draws ``(pass, effect, multiple, start, count, True)``, as many as it misses over the
    biasing yield so far (a third before any), at most :data:`MAX_BIASING_DRAWS`."""
    from inference.workflows.diagnose.matrix import draw_cell

    out = list(chunks)
    round_ = max((c[0] for c in chunks), default=-1) + 1
    for e, m in sorted({k for k in cells if k[0] is not None}):
        mine = [c for c in chunks if (c[1], c[2]) == (e, m)]
        rs = [results.get(smp["id"]) for c in mine for smp in draw_cell(*c[1:])]
        if any(r is None for r in rs):
            continue  # not run yet (or failed): a re-run completes them first
        drawn = sum(c[4] for c in mine if len(c) > 5)
        top = [r for c in mine if len(c) > 5 for r in (results.get(x["id"]) for x in draw_cell(*c[1:]))]
        have = sum(_big(r) for r in rs)
        if have >= n_want or drawn >= MAX_BIASING_DRAWS:
            continue
        rate = sum(_big(r) for r in top) / drawn if drawn else 1 / 3
        if drawn and rate == 0:
            continue  # no draw of a whole pass biases the thrust: the cell's check is empty, as reported
        extra = min(MAX_BIASING_DRAWS - drawn, math.ceil((n_want - have) / max(rate, 0.05)))
        out.append((round_, e, m, drawn, extra, True))
    return out


def ordered(chunks: list) -> list[dict]:
    """The samples of the chunks, pass by pass and, within a pass, the cells interleaved
    (every cell's first point, then every cell's second, ...), so that an interrupted run
    has covered every cell alike and a new pass extends the pinned list."""
    from inference.workflows.diagnose.matrix import draw_cell

    keyed = [((c[0], int(smp["id"].split("#")[1]), k), smp) for k, c in enumerate(chunks)
             for smp in draw_cell(*c[1:])]
    return [smp for _, smp in sorted(keyed, key=lambda x: x[0])]


def _pct(r: dict) -> str:
    return "-" if not r["n"] else f"{r['k']}/{r['n']} ({r['rate']:.0%})"


def markdown(summary: dict) -> str:
    """The summary as the manual's table."""
    from inference.workflows.diagnose.matrix import BIASING_SIGMA

    head = ("| cell | arcs (seed / calibrated) | skipped | found by the first screening | named | "
            "named, or with the alias the plan cannot separate | named or ambiguous | "
            "thrust bias > 2 sigma if missed: after < 1 sigma / < 2 sigma (rms after) | gap NOT closed |\n"
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for name, c in summary["cells"].items():
        k = c["by_kernel"]
        arcs = f"{sum(k.values())} ({' / '.join(str(v) for v in k.values())})"
        top = c.get("biasing_topup") or {}
        if top.get("diagnosed") or top.get("skipped"):
            arcs += f" + {top['diagnosed']} biasing ({top['skipped']} drawn below {BIASING_SIGMA:g} sigma)"
        if c["effect"] is None:
            real = ", ".join(f"{n} {v}" for n, v in c["real_detections"].items())
            nat = c.get("natural_check")
            found = "-" if not nat else "; ".join(
                f"{n.split('_')[-1]} {_pct(v['screened'])} (predicted {v['predicted_power']:.0%})" for n, v in nat.items())
            rows.append(f"| null (natural Sun, Moon) | {arcs} | - | {found} | false alarms {_pct(c['false_alarm'])} | - | "
                        f"real: {real} | - | {_pct(c['gap_not_closed'])} |")
            continue
        b = c["bias_removed"]
        bias = ("-" if not b["n"] else
                f"{b['k']}/{b['n']} / {c['bias_after_within_2_sigma']['k']}/{b['n']} ({c['bias_after_rms_sigma']:.2f})")
        screened = _pct(c["screened"]) if "screened" in c else "-"
        alias = _pct(c["named_or_inseparable"]) if "named_or_inseparable" in c else "-"
        rows.append(f"| {name} | {arcs} | {c['skipped']} | {screened} | {_pct(c['named'])} | {alias} | "
                    f"{_pct(c['named_or_ambiguous'])} | "
                    f"{bias} | {_pct(c['gap_not_closed'])} |")
    return head + "\n" + "\n".join(rows) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(Path(__file__).parent / "out" / "diagnose_matrix"))
    ap.add_argument("--executor", default="local")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--per-cell", type=int, default=20)
    ap.add_argument("--per-check", type=int, default=30)
    ap.add_argument("--null", type=int, default=60)
    ap.add_argument("--rounds", type=int, default=3, help="top-up passes for cells with skipped arcs")
    ap.add_argument("--biasing", type=int, default=15, help="biasing arcs each effect cell's thrust check wants")
    args = ap.parse_args(argv)
    from inference.workflows.campaign import run_campaign
    from inference.workflows.diagnose.matrix import run_arc, summarize

    t0 = time.perf_counter()
    want = targets(args.per_cell, args.per_check, args.null)
    camp_dir = Path(args.out) / "campaign"
    results = {f.stem: json.loads(f.read_text()) for f in sorted((camp_dir / "samples").glob("*.json"))}
    chunks = top_up(want, [], results, MAX_FACTOR)
    for _ in range(args.rounds):  # the passes a previous run made: the pinned list, rebuilt from its results
        new = top_up(want, chunks, results, MAX_FACTOR)
        if new == chunks:
            break
        chunks = new
    def run(desc):
        camp = run_campaign(run_arc, ordered(chunks), camp_dir, executor=args.executor, workers=args.workers,
                            desc=desc)
        if camp.failed:
            print(f"{len(camp.failed)} arcs failed (see {camp_dir}/failed); re-run to retry")
        return camp.results, bool(camp.failed)

    for _ in range(args.rounds + 1 if chunks else 0):
        results, failed = run("arcs")
        if failed:
            break
        new = top_up(want, chunks, results, MAX_FACTOR)
        if new == chunks or max(c[0] for c in new) > args.rounds:
            break
        chunks = new
    # every cell of the thrust effects, whatever --per-cell / --per-check ask
    cells = [k for k in targets(1, 1, 0) if k[0] in THRUST_EFFECTS]
    for _ in range(BIASING_PASSES if args.biasing > 0 else 0):  # the passes a previous run made, then new ones
        new = biasing_top_up(cells, args.biasing, chunks, results)
        if new == chunks:
            break
        chunks = new
        if all(smp["id"] in results for smp in ordered(chunks)):
            continue
        results, failed = run("biasing arcs")
        if failed:
            break
    summary = summarize(list(results.values()))
    summary["wall_s"] = time.perf_counter() - t0
    write_json(Path(args.out) / "summary.json", summary)
    (Path(args.out) / "summary.md").write_text(markdown(summary))
    for name, c in summary["cells"].items():
        if c["effect"] is None:
            fa = c["false_alarm"]
            print(f"{name:40s} n={fa['n']:3d} false alarms {fa['k']} ({(fa['rate'] or 0):.1%}); Sun/Moon named "
                  f"{c['real_detections']}; gap open {c['gap_not_closed']['k']}")
        else:
            nm = c["named"]
            if not nm["n"]:  # only the thrust check's biasing draws (--per-cell 0 --per-check 0)
                print(f"{name:40s} biasing arcs {c['bias_removed']['n']:3d}: after <1 sigma {c['bias_removed']['k']}, "
                      f"rms {c['bias_after_rms_sigma']}")
                continue
            print(f"{name:40s} n={nm['n']:3d} named {nm['k']:3d} ({(nm['rate'] or 0):.0%}); skipped {c['skipped']}; "
                  f"thrust bias >2 sigma: after <1 sigma {c['bias_removed']['k']}/{c['bias_removed']['n']}, "
                  f"rms {c['bias_after_rms_sigma']}; "
                  f"gap open {c['gap_not_closed']['k']}")
    print(f"{summary['arcs_diagnosed']} arcs diagnosed, {summary['arcs_skipped']} skipped; "
          f"wrote {args.out}/summary.json and summary.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
