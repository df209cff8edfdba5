"""The figure of an in-flight update: each thrust's predicted sigma against time if the plan is
flown, the sigma reached so far, the time of the last fix and the target."""

from __future__ import annotations

from pathlib import Path

__all__ = ["plot_sigma_vs_time"]


def plot_sigma_vs_time(record: dict, path) -> Path:
    """Write ``sigma_vs_time.png`` from :meth:`inference.workflows.inflight.InFlightUpdate.to_dict`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curve = record["sigma_vs_time"]
    t = curve["times_h"]
    now_h = record["downlink"]["last_fix_h"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for name in (k for k in curve if k != "times_h"):
        line, = ax.semilogy(t, curve[name], label=f"{name} (plan)")
        ax.plot([now_h], [record["now"][name]["sigma"]], "o", color=line.get_color())
    target = record["target"]["target_sigma_um_s2"]
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=1, label=f"target {target:g}")
    ax.axvline(now_h, color="0.5", lw=1)
    ax.text(now_h, ax.get_ylim()[1], " last fix", va="top", fontsize=8, color="0.4")
    ax.set_xlabel("campaign time, h")
    ax.set_ylabel("thrust 1-sigma, um/s^2")
    ax.set_title(f"{record['scenario']}: {record['target']['answer']}", fontsize=8, wrap=True)
    ax.legend(fontsize=7, ncol=2)
    fig.subplots_adjust(left=0.11, right=0.98, bottom=0.12, top=0.88)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
