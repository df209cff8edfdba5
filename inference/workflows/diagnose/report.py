"""Outputs of ``thrust-oed diagnose``: diagnosis.json, report.md, the detectability table
(also of ``--plan``) and the figures (residuals before/after on the radial / along-track /
cross-track axes, their periodogram with the orbital harmonics marked, the gap chi^2/dof falling step by step with the thrust
estimate)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inference.workflows.figures import pyplot, save_figure
from oed.frames import RSW_AXES
from oed.results import write_json

__all__ = [
    "ambiguity_thrust_lines",
    "detectability_rows",
    "format_detectability",
    "periodogram",
    "plot_gap",
    "plot_periodogram",
    "plot_residuals",
    "status_line",
    "write_outputs",
    "write_plan",
]


def detectability_rows(entries) -> list[list[str]]:
    """One row per candidate parameter: effect, parameter, minimum detectable strength
    with its unit, df, the largest thrust bias it causes if missed (um/s^2 and sigma), and the
    strength at which it is told apart from its alias (the most correlated other candidate)."""
    rows = []
    for e in entries:
        for p in e["parameters"]:
            short = p["name"].split(".", 1)[1]
            if p["mds"] is None:
                rows.append([e["name"], short, "not observable", str(e["df"]), "-", "-"])
                continue
            tb = max(p["thrust_bias"], key=lambda t: abs(t["bias_over_sigma"]))
            unit = "" if p["unit"] == "1" else " " + p["unit"]
            sep = p.get("separable_mds")
            apart = "-" if not e.get("alias") else (
                f"{e['alias']}: never" if sep is None else f"{e['alias']}: {sep:.3g}{unit} ({sep / p['mds']:.3g}x)")
            rows.append([e["name"], short, f"{p['mds']:.3g}{unit}", str(e["df"]),
                         f"{tb['bias_um_s2']:+.3g} um/s^2 ({tb['bias_over_sigma']:+.2f} sigma, {tb['segment']})", apart])
    return rows


_DETECT_HEAD = ["effect", "parameter", "min. detectable", "df", "thrust bias if missed",
                "told apart from its alias at"]


def format_detectability(entries, alpha: float, power: float) -> str:
    """The detectability table as aligned text (the CLI's)."""
    rows = [_DETECT_HEAD] + detectability_rows(entries)
    w = [max(len(r[j]) for r in rows) for j in range(len(_DETECT_HEAD))]
    lines = [f"minimum detectable strength ({power:.0%} power, {alpha:.0%} family-wise false alarm):"]
    lines += ["  " + "  ".join(c.ljust(w[j]) for j, c in enumerate(r)).rstrip() for r in rows]
    return "\n".join(lines)


def _detectability_md(entries, alpha: float, power: float) -> list[str]:
    L = [f"## What the data could have seen ({power:.0%} power, {alpha:.0%} family-wise false alarm)", "",
         ("Minimum detectable strength of each candidate, one parameter at a time, for these measurement times "
          "and this kernel, the thrust bias that strength causes if the effect is missed, and the strength at "
          "which it is told apart from its alias (the most correlated other candidate; below it the two are "
          "reported ambiguous)."), "",
         "| " + " | ".join(_DETECT_HEAD) + " |", "|" + "---|" * len(_DETECT_HEAD)]
    L += ["| " + " | ".join(r) + " |" for r in detectability_rows(entries)]
    return L


def status_line(result) -> str:
    """``gap closed`` or ``gap NOT closed (...); left: ...`` in one line."""
    if result["gap_closed"]:
        return "gap closed"
    return "gap NOT closed: " + "; ".join(result["left"])


def ambiguity_thrust_lines(result) -> list[str]:
    """One line per thrust segment whose reported thrust is the envelope of an ambiguity
    group's explanations (:mod:`inference.workflows.diagnose.ambiguity`)."""
    out = []
    for q, a in result["thrust_after"].items():
        if "members" in a:
            each = "; ".join(f"{n} {m['value_um_s2']:.4f} +/- {m['sigma_um_s2']:.4f}" for n, m in a["members"].items())
            f = a["final_model"]
            out.append(f"thrust {q}: {a['value_um_s2']:.4f} +/- {a['sigma_um_s2']:.4f} um/s^2, the envelope of the "
                       f"explanations the data cannot tell apart ({each}); the final model alone gives "
                       f"{f['value_um_s2']:.4f} +/- {f['sigma_um_s2']:.4f}")
    return out


def periodogram(times_s, series, period_s: float, max_cpr: float = 6.0, n: int = 600):
    """Lomb-Scargle power of each column of ``series`` (m, k) against frequency in cycles
    per revolution (0.1 .. ``max_cpr``); returns ``(cpr (n,), power (n, k))``."""
    from scipy.signal import lombscargle

    t = np.asarray(times_s, float)
    y = np.asarray(series, float)
    cpr = np.linspace(0.1, max_cpr, n)
    w = 2 * np.pi * cpr / period_s
    P = np.stack([lombscargle(t, y[:, j] - y[:, j].mean(), w, normalize=True) for j in range(y.shape[1])], axis=1)
    return cpr, P


_STYLE = {".": {"ms": 3}, "-": {"lw": 1}}  # markers for residuals, lines for spectra


def _rsw_panels(x, before, after, path, *, labels, style, ylabel, xlabel, title, mark):
    """Three panels (R, S, W) of ``before`` and ``after`` (n, 3) against ``x``; ``mark(ax)``
    draws the reference lines of a panel."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(x, before[:, j], style, color="C3", label=labels[0], **_STYLE[style])
        ax.plot(x, after[:, j], style, color="C0", label=labels[1], **_STYLE[style])
        mark(ax)
        ax.set_ylabel(f"{RSW_AXES[j]} {ylabel}")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel(xlabel)
    axes[0].set_title(title)
    return save_figure(fig, path, dpi=110)


def plot_residuals(t_s, before, after, path, labels=("before", "after")):
    """Residuals (measured - model, m) in R, S, W before and after, against time."""
    return _rsw_panels(t_s / 3600, before, after, path, labels=labels, style=".", ylabel="residual [m]",
                       xlabel="time since epoch [h]", title="measured - model, radial / along-track / cross-track",
                       mark=lambda ax: ax.axhline(0, color="k", lw=0.5))


def plot_periodogram(cpr, P_before, P_after, path):
    """Lomb-Scargle power of the residuals of the base and the final model, with the
    orbital harmonics marked."""
    def harmonics(ax):
        for h in range(1, int(cpr.max()) + 1):
            ax.axvline(h, color="0.6", ls=":", lw=0.8)

    return _rsw_panels(cpr, P_before, P_after, path, labels=("base model", "final model"), style="-",
                       ylabel="power", xlabel="frequency [cycles per revolution] (dotted: orbital harmonics)",
                       title="Lomb-Scargle periodogram of the residuals", mark=harmonics)


def plot_gap(result, path):
    """chi^2/dof step by step within its acceptance band, and the thrust estimate of the
    base and the final model (with the truth when known)."""
    plt = pyplot()
    gaps = result["gap"]
    labels = ["base"] + ["+ " + s["added"] for s in result["candidates"] if s.get("added")]
    lo, hi = result["gap_bounds"]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(len(gaps))
    ax.plot(x, gaps, "o-", color="C0")
    ax.axhspan(lo, hi, color="C2", alpha=0.15, label="acceptance bounds")
    ax.set_xticks(x, labels[: len(gaps)], rotation=20, fontsize=8)
    ax.set_ylabel("chi^2 / dof")
    ax.set_title("the gap, step by step")
    ax.legend(fontsize=8)
    th = [result["thrust_before"]["a1"], result["thrust_after"]["a1"]]
    ax2.errorbar([0, 1], [t["value_um_s2"] for t in th], yerr=[t["sigma_um_s2"] for t in th], fmt="o", capsize=4)
    if "true_um_s2" in th[0]:
        ax2.axhline(th[0]["true_um_s2"], color="k", ls="--", lw=0.8, label="true")
        ax2.legend(fontsize=8)
    ax2.set_xticks([0, 1], ["base model", "final model"])
    ax2.set_ylabel("a1 [um/s^2] (1 sigma)")
    ax2.set_title("thrust estimate")
    return save_figure(fig, path, dpi=110)


def _not_kept(cost) -> str:
    if cost["moves_thrust"]:
        return ("no: closes no gap, and ambiguous: the members of its group move the thrust different ways "
                "(see the thrust under each)")
    return "no: closes no gap, moves no thrust beyond its sigma"


def _report_md(result) -> str:
    L = [f"# Diagnosis: {result['scenario']}", ""]
    L.append(f"Measurements: {result['measurements']}; model: degree-{result['model']['gravity_degree']} gravity, "
             f"drag density {result['model'].get('drag_density', 'constant')}, GP process noise = {result['model']['process_noise']}.")
    L.append("")
    L.append(f"**Named effects (in order added):** {', '.join(result['named_effects']) or 'none'}  ")
    L.append(f"**Unexplained (empirical once-per-rev):** {', '.join(result['unexplained']) or 'none'}  ")
    if result["ambiguous"]:
        for a in result["ambiguity_details"]:
            alt = "; ".join(f"with {n}: " + ", ".join(f"{q} {v['value_um_s2']:.3f} +- {v['sigma_um_s2']:.3f}"
                                                      for q, v in th.items()) for n, th in a["thrust"].items())
            L.append(f"**Ambiguous at step {a['step']}:** {' / '.join(a['names'])} (thrust {alt} um/s^2) -- would be "
                     f"separated by: {a['separated_by']}  ")
    L.append(f"**Final model:** base{''.join(' + ' + n for n in result['final_model'])}  ")
    if result["gap_closed"]:
        L.append("**Status: gap closed** (chi^2/dof within its bounds, residuals white)")
    else:
        L.append(f"**Status: gap NOT closed** (exit status {result['exit_status']}). What is left:")
        L.append("")
        L += [f"- {x}" for x in result["left"]]
    L.append("")
    lo, hi = result["gap_bounds"]
    L.append(f"## The gap (chi^2/dof, acceptance bounds {lo:.3f} .. {hi:.3f})")
    L.append("")
    L.append("| model | chi^2/dof | dof | Ljung-Box p |")
    L.append("|---|---|---|---|")
    labels = ["base"] + ["+ " + s["added"] for s in result["candidates"] if s.get("added")]
    gaps = list(result["gap_details"])
    if result["not_kept"]:
        labels.append("final: base" + "".join(" + " + n for n in result["final_model"]))
        gaps.append(result["final_gap"])
    for lab, g in zip(labels, gaps):
        L.append(f"| {lab} | {g['chi2_dof']:.3f} | {g['dof']} | {g['ljung_box_p']:.3g} |")
    L.append("")
    if result["costs"]:
        L.append("## Cost of each named effect (when it was added)")
        L.append("")
        L.append("| effect | gap open before | thrust change | thrust sigma before -> after | in the final model |")
        L.append("|---|---|---|---|---|")
        for n, c in result["costs"].items():
            for q, v in c["thrust"].items():
                L.append(f"| {n} ({q}) | {'yes' if c['closes_gap'] else 'no'} | {v['change_um_s2']:+.3f} um/s^2 "
                         f"({v['change_over_sigma']:+.2f} sigma) | {v['sigma_before_um_s2']:.3f} -> "
                         f"{v['sigma_after_um_s2']:.3f} (x{v['sigma_ratio']:.2f}) | "
                         f"{'yes' if c['kept'] else _not_kept(c)} |")
        L.append("")
    L.append("## Thrust estimate before and after")
    L.append("")
    L.append("| segment | base model | final model | bias/sigma before | bias/sigma after |")
    L.append("|---|---|---|---|---|")
    for k, b in result["thrust_before"].items():
        a = result["thrust_after"][k]
        bb = f"{b['bias_over_sigma']:+.2f}" if "bias_over_sigma" in b else "-"
        ab = f"{a['bias_over_sigma']:+.2f}" if "bias_over_sigma" in a else "-"
        L.append(f"| {k} | {b['value_um_s2']:.3f} +- {b['sigma_um_s2']:.3f} | {a['value_um_s2']:.3f} +- "
                 f"{a['sigma_um_s2']:.3f} | {bb} | {ab} |")
    L.append("")
    envelopes = ambiguity_thrust_lines(result)
    if envelopes:
        L += [f"- {x}" for x in envelopes] + [""]
    L.append("## Screening and confirmation, per step")
    for st in result["candidates"]:
        L.append("")
        L.append(f"### Step {st['step']} (model: base{''.join(' + ' + n for n in st['model'])}, "
                 f"chi^2/dof {st['chi2_dof']:.3f})" + (f": added **{st['added']}**" if st.get("added") else
                                                       f": stop ({st.get('stop', '')})"))
        L.append("")
        L.append("| candidate | score statistic | df | p | p (Holm) | verdict |")
        L.append("|---|---|---|---|---|---|")
        for c in sorted(st["candidates"], key=lambda c: c["p_value"]):
            L.append(f"| {c['name']} | {c['statistic']:.2f} | {c['df']} | {c['p_value']:.3g} | {c['p_holm']:.3g} | "
                     f"{c['verdict']} |")
    L.append("")
    L += _detectability_md(result["detectability"], result["alpha"], result["power"])
    L.append("")
    L.append("Figures: `residuals.png` (before/after, radial / along-track / cross-track), `periodogram.png`, `gap.png`.")
    return "\n".join(L) + "\n"


def write_plan(result, out_dir) -> dict:
    """Write plan.json and plan.md (the detectability table of ``diagnose --plan``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = [f"# Diagnosis plan: {result['scenario']}", "",
          f"{result['measurements']} measurements over {result['duration_h']:.3g} h; thrust sigma "
          + ", ".join(f"{q} {v:.3g} um/s^2" for q, v in result["thrust_sigma_um_s2"].items()) + ".", ""]
    md += _detectability_md(result["detectability"], result["alpha"], result["power"])
    (out / "plan.md").write_text("\n".join(md) + "\n")
    return {"plan": write_json(out / "plan.json", result), "report": out / "plan.md"}


def write_outputs(diag, result, out_dir, *, figures: bool = True) -> dict:
    """Write diagnosis.json, report.md and (optionally) the figures into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"diagnosis": write_json(out / "diagnosis.json", result)}
    (out / "report.md").write_text(_report_md(result))
    paths["report"] = out / "report.md"
    if figures and diag.fits:
        before = diag.problem.residuals_rsw(diag.fits[0])
        after = diag.problem.residuals_rsw(diag.fits[-1])
        t = diag.times_s
        paths["residuals"] = plot_residuals(t, before, after, out / "residuals.png")
        period = diag.scenario.orbit.period_s
        cpr, Pb = periodogram(t, before, period)
        _, Pa = periodogram(t, after, period)
        paths["periodogram"] = plot_periodogram(cpr, Pb, Pa, out / "periodogram.png")
        paths["gap"] = plot_gap(result, out / "gap.png")
    return paths
