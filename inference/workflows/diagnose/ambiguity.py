"""The thrust a diagnosis reports when the data cannot say which of several effects is
missing (``thrust-oed diagnose``, issue 12).

An ambiguity group (:func:`inference.workflows.diagnose.confirmation.select_addition`) holds
effects that explain the data equally well.  When they explain the thrust differently (with
``mass_depletion`` a_k is the initial thrust, with ``thrust_drift`` the segment mean; a radial
pointing error and a late switch-off move the thrust opposite ways), no single model's
thrust can be reported: the base model's is wrong (the effect was confirmed), and the best
member's is right only if that member is the true one.  The diagnosis then reports, per thrust
segment, the **envelope** of the members' 1-sigma intervals:

    lower = min_i (a_i - sigma_i),  upper = max_i (a_i + sigma_i),
    value = (lower + upper) / 2,    sigma = (upper - lower) / 2,

where member i's thrust a_i is the final model's with the group's choice replaced by member
i (``a_final + (a_i - a_ref)``, ``a_ref`` the chosen member's fit when it stays in the final
model, else the fit the group was added to; sigmas scaled alike).  Whichever member is true,
its interval lies inside the reported one.  Members are not averaged: they can mean different
things by a_k, so a weighted mean would be a thrust no model gives.  The envelope applies only
when the members' thrusts differ by more than the smallest sigma among them; otherwise the
final model's thrust stands.
"""

from __future__ import annotations

from oed.parameters import thrust_name

__all__ = ["ambiguity_envelope"]


def ambiguity_envelope(scenario, final, groups, true_thrust=None) -> dict:
    """Per thrust segment, the envelope over every ambiguity group (module docstring), or
    ``{}`` when no group's members disagree on any thrust.

    Args:
        scenario: the diagnosed scenario (its thrust segments).
        final: the final :class:`inference.workflows.diagnose.fit.Fit`.
        groups: one ``(before, chosen, members)`` per ambiguity group: the fit the group was
            added to, the chosen member's name, and ``{name: fit}`` of every member (chosen
            included).
        true_thrust: optional true thrust per segment, um/s^2 (bias/sigma of the envelope).

    Returns:
        ``{segment: {value_um_s2, sigma_um_s2, [true_um_s2, bias_over_sigma], members:
        {name: {value_um_s2, sigma_um_s2}}, final_model: {value_um_s2, sigma_um_s2}}}`` for
        the segments whose members disagree.
    """
    out = {}
    for k in range(scenario.maneuver.n_segments):
        q = thrust_name(k)
        vf, sf = final.value(q), final.sigma(q)
        alternatives = {}
        for before, chosen, members in groups:
            ref = members[chosen] if chosen in final.active else before
            vr, sr = ref.value(q), ref.sigma(q)
            for name, fit in members.items():
                alternatives[name] = {"value_um_s2": vf + fit.value(q) - vr,
                                      "sigma_um_s2": fit.sigma(q) * (sf / sr if sr > 0 else 1.0)}
        if len(alternatives) < 2:
            continue
        vals = [a["value_um_s2"] for a in alternatives.values()]
        sigs = [a["sigma_um_s2"] for a in alternatives.values()]
        if max(vals) - min(vals) <= min(sigs):
            continue
        lo = min(v - s for v, s in zip(vals, sigs))
        hi = max(v + s for v, s in zip(vals, sigs))
        d = {"value_um_s2": 0.5 * (lo + hi), "sigma_um_s2": 0.5 * (hi - lo)}
        if true_thrust is not None:
            d["true_um_s2"] = float(true_thrust[k])
            d["bias_over_sigma"] = (d["value_um_s2"] - d["true_um_s2"]) / d["sigma_um_s2"]
        d.update(members=alternatives, final_model={"value_um_s2": vf, "sigma_um_s2": sf})
        out[q] = d
    return out
