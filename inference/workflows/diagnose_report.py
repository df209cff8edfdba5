"""Outputs of ``thrust-oed diagnose``: diagnosis.json, report.md and the figures
(residuals before/after on the radial / along-track / cross-track axes, their periodogram
with the orbital harmonics marked, the gap chi^2/dof falling step by step with the thrust
estimate)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inference.workflows.figures import pyplot, save_figure
from oed.frames import RSW_AXES
from oed.results import write_json

__all__ = ["periodogram", "write_outputs", "plot_residuals", "plot_periodogram", "plot_gap"]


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


def _report_md(result) -> str:
    L = [f"# Diagnosis: {result['scenario']}", ""]
    L.append(f"Measurements: {result['measurements']}; model: degree-{result['model']['gravity_degree']} gravity, "
             f"constant drag, GP process noise = {result['model']['process_noise']}.")
    L.append("")
    L.append(f"**Named effects (in order added):** {', '.join(result['named_effects']) or 'none'}  ")
    L.append(f"**Unexplained (empirical once-per-rev):** {', '.join(result['unexplained']) or 'none'}  ")
    if result["ambiguous"]:
        for a in result["ambiguity_details"]:
            L.append(f"**Ambiguous at step {a['step']}:** {' / '.join(a['names'])} -- would be separated by: "
                     f"{a['separated_by']}  ")
    L.append("")
    lo, hi = result["gap_bounds"]
    L.append(f"## The gap (chi^2/dof, acceptance bounds {lo:.3f} .. {hi:.3f})")
    L.append("")
    L.append("| model | chi^2/dof | dof | Ljung-Box p |")
    L.append("|---|---|---|---|")
    labels = ["base"] + ["+ " + s["added"] for s in result["candidates"] if s.get("added")]
    for lab, g in zip(labels, result["gap_details"]):
        L.append(f"| {lab} | {g['chi2_dof']:.3f} | {g['dof']} | {g['ljung_box_p']:.3g} |")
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
    L.append("Figures: `residuals.png` (before/after, radial / along-track / cross-track), `periodogram.png`, "
             "`gap.png`.")
    return "\n".join(L) + "\n"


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
