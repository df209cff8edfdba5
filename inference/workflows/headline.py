"""The terminal headline of every command that infers: each thrust segment in um/s^2 and
in mN (``F = m a`` with the scenario's ``spacecraft.mass_kg`` and ``mass_sigma_kg``,
:meth:`oed.scenario.Spacecraft.thrust_mN`) with its 1-sigma, the verdict on that sigma
(:mod:`inference.estimation.verdicts`) and the prior that produced it.

A FAILED verdict is printed first, and the numbers after it carry their sigma only inside
the warning ("do not quote"), so a failed error bar cannot be copied as a result.
"""

from __future__ import annotations

import math

from oed.parameters import is_thrust, parameter_group, parameter_unit

__all__ = ["accelerations", "pm", "thrust_headline", "verify_headline", "verdict_exit_status"]


def pm(value: float, sigma: float, digits: int = 3) -> str:
    """``value +/- sigma`` with ``digits`` significant digits of sigma and the value to the
    same decimal.

    Example:
        >>> pm(25.0113, 0.29917), pm(0.1000452, 0.0011967)
        ('25.011 +/- 0.299', '0.10005 +/- 0.00120')
    """
    if not (math.isfinite(sigma) and sigma > 0):
        return f"{value:.6g} +/- {sigma:g}"
    dec = max(0, digits - 1 - math.floor(math.log10(sigma)))
    return f"{value:.{dec}f} +/- {sigma:.{dec}f}"


def thrust_headline(scenario, estimates: dict, verdict: dict, prior: str | None = None,
                    indent: str = "  ", worst: str = "") -> list[str]:
    """The headline lines.

    Args:
        scenario: supplies the spacecraft (mass, its sigma) and whether the mass was given.
        estimates: ``{name: (mean, sigma)}`` of drag and thrust parameters (um/s^2), in order.
        verdict: a verdict dict (``level``, ``message``, optional ``likely_causes``;
            :func:`inference.estimation.verdicts.posterior_verdict`).
        prior: the one-line description of the prior used, or ``None``.
        indent: prefix of every line.
        worst: the worst fixes of the fit's outlier screen
            (:func:`inference.estimation.outliers.worst_fixes`), named on the verdict line when
            a chi-square test of the verdict lies outside its band (``""``: none).

    Returns:
        The lines to print (no trailing newline).
    """
    craft = scenario.spacecraft
    given = "mass_kg" in (scenario.raw.get("spacecraft") or {})
    mass = (f"m = {craft.mass_kg:g}" + (f" +/- {craft.mass_sigma_kg:g}" if craft.mass_sigma_kg else "") + " kg"
            + ("" if given else ", the default: the scenario gives no spacecraft.mass_kg"))
    failed = verdict.get("level") == "FAILED"
    outside = any(t.get("direction") for t in verdict.get("tests") or [])
    tail = f"; worst fixes: {worst}" if worst and outside else ""
    lines = []
    if failed:
        lines.append(f"{indent}FAILED: {verdict['message']}{tail}")
        causes = verdict.get("likely_causes") or []
        if causes:
            lines.append(f"{indent}likely causes: " + "; ".join(causes))
    for n, (mu, sd) in estimates.items():
        u = parameter_unit(n)
        label = f"thrust {n}" if is_thrust(n) else n
        if failed:
            f, sf = craft.thrust_mN(mu, sd)
            force, force_sigma = (f" ({f:.6g} mN)", f" ({sf:.3g} mN)") if is_thrust(n) else ("", "")
            lines.append(f"{indent}{label:>9s} = {mu:.6g} {u}{force}: do not quote; its sigma {sd:.3g} {u}{force_sigma} "
                         "fails the check above")
            continue
        text = f"{pm(mu, sd)} {u}"
        if is_thrust(n):
            text += f" = {pm(*craft.thrust_mN(mu, sd))} mN ({mass})"
        lines.append(f"{indent}{label:>9s} = {text}")
    if not failed:
        level = verdict.get("level", "unchecked")
        lines.append(f"{indent}verdict: {level}" + (f": {verdict['message']}" if verdict.get("message") else "") + tail)
    if prior:
        lines.append(f"{indent}prior: {prior}")
    return lines


def accelerations(names, estimate) -> dict:
    """``{name: estimate(name)}`` for the drag and thrust parameters of ``names``."""
    return {n: estimate(n) for n in names if parameter_group(n) in ("drag", "thrust")}


def verify_headline(scenario, result: dict) -> list[str]:
    """:func:`thrust_headline` of each schedule of a ``verify`` result
    (:func:`inference.workflows.verify.verify`: the inferred means and sigmas of ``rows``
    and the per-schedule ``verdict``)."""
    lines = []
    for kind, label in (("uniform", "uniform"), ("optimized", "optimised")):
        est = {p: (r[f"mean_numerical_{kind}"], r[f"sigma_numerical_{kind}"]) for p, r in result["rows"].items()}
        lines.append(f"inferred, {label} schedule:")
        lines += thrust_headline(scenario, est, result["verdict"][kind], result.get("prior"))
    return lines


def verdict_exit_status(*verdicts: dict) -> int:
    """The exit status of a command whose results carry these verdicts: 1 when any is
    FAILED, else 0 (see ``thrust-oed --help``)."""
    return 1 if any(v.get("level") == "FAILED" for v in verdicts) else 0
