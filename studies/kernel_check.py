"""The modelling-error kernel checked on the thrust error it predicts (issue 14, "the width").

For a scenario (its kernel, or ``kernel = "auto"`` resolved on its orbit), the thrust functional
of the linearised fit maps the whole truth-minus-model error of ``--arcs`` arcs of the orbit (brahe,
RAAN between the calibration's) to thrust errors, per axis, and compares their mean square with the
kernel's prediction (:mod:`inference.workflows.kernel_check`).  On noise-free data this is the
fit's own thrust error (``tests/workflows/test_kernel_check.py``), without running the fits.

    python studies/kernel_check.py SCENARIO [--arcs 24] [--out studies/out/kernel_check]

Writes ``kernel_check.json`` and ``kernel_check.png`` (realised against predicted per axis, the
cross terms, and the normalised errors of the arcs).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from inference.workflows.auto_kernel import describe_kernel, resolve_kernel
from inference.workflows.figures import pyplot, save_figure
from inference.workflows.kernel_check import AXES, kernel_check
from oed.results import write_json
from oed.scenario import load_scenario


def plot(path: Path, check) -> None:
    plt = pyplot()
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 4))
    p = 0
    x = np.arange(3)
    a0.bar(x - 0.2, check.predicted_um2_s4[p], 0.4, label="kernel's prediction")
    a0.bar(x + 0.2, check.realised_um2_s4[p], 0.4, label=f"realised ({len(check.raan_deg)} arcs)")
    a0.set_xticks(x, AXES)
    cross = check.cross_um2_s4[p]
    a0.axhline(0.0, color="k", lw=0.5)
    a0.bar([3.0], [check.to_dict()["parameters"][check.names[p]]["predicted_cross_um2_s4"]["radial_along"]], 0.4,
           color="C0")
    a0.bar([3.4], [cross[0]], 0.4, color="C2", label="realised radial x along-track term")
    a0.set_xticks(list(x) + [3.2], list(AXES) + ["2 E[e_r e_t]"])
    a0.set_ylabel(f"{check.names[p]} error variance, (um/s^2)^2")
    a0.set_title(f"ratio realised / predicted = {check.ratio[p]:.2f}")
    a0.legend(fontsize=8)
    z = check.errors_um_s2[p].sum(axis=1) / math.sqrt(check.predicted_total_um2_s4[p])
    a1.plot(check.raan_deg, z, "o")
    for k in (-1, 1):
        a1.axhline(k, color="k", ls=":", lw=0.8)
    a1.set_xlabel("RAAN, deg")
    a1.set_ylabel("normalised thrust error (noise-free)")
    fig.tight_layout()
    save_figure(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="seed000-example", help="built-in name or TOML file")
    ap.add_argument("--arcs", type=int, default=24, help="arcs of the orbit at other RAAN (default 24)")
    ap.add_argument("--out", default="studies/out/kernel_check", help="output folder")
    args = ap.parse_args(argv)
    sc, record = resolve_kernel(load_scenario(args.scenario), progress=True)
    print(describe_kernel(record))
    check = kernel_check(sc, arcs=args.arcs, progress=False)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = check.to_dict()
    doc["kernel"] = record
    write_json(out / "kernel_check.json", doc)
    plot(out / "kernel_check.png", check)
    for name, d in doc["parameters"].items():
        print(f"{name}: sigma {d['sigma_um_s2']:.4f} um/s^2; realised / predicted = {d['ratio']:.2f} "
              f"[{d['ratio_95'][0]:.2f}, {d['ratio_95'][1]:.2f}] over {len(check.raan_deg)} arcs")
        for ax in AXES:
            print(f"  {ax:12s} predicted {d['predicted_um2_s4'][ax]:.3g}  realised {d['realised_um2_s4'][ax]:.3g}  "
                  f"ratio {d['axis_ratio'][ax]:.2f}")
        print("  cross terms (realised): " + ", ".join(f"{k} {v:+.3g}" for k, v in d["cross_um2_s4"].items()))
        print("  cross terms (predicted): " + ", ".join(f"{k} {v:+.3g}" for k, v in d["predicted_cross_um2_s4"].items()))
        print("  realised by force: " + ", ".join(f"{k} {v:.3g}" for k, v in d["realised_by_force_um2_s4"].items()))
    print(f"wrote {out / 'kernel_check.json'} and {out / 'kernel_check.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
