"""The full-dynamics model as the designer's information model: which kernel it uses, the
criterion's parameters mapped onto it, and a lower bound on what any schedule can reach.

**Kernel.**  The modelling error of a scenario's ``[inference]`` table (any kernel
``thrust-oed calibrate`` writes, bands included).  A scenario that sets none of the GP keys
gets seed 000's Table 3 kernel; :func:`kernel_note` says so, for ``result.json`` and the
terminal.

**Bound (a certificate, not the grid relaxation).**  Correlated noise makes the information
of a set of times non-additive, so seed 001's grid relaxation does not carry over.  What does
hold is monotonicity: adding a measurement never removes information (the Schur complement
of the extra rows is positive semi-definite), so the criterion with a measurement at *every*
design node outside the blackouts is a lower bound on the criterion of any schedule of m
times on those nodes, for the same thrust layout.  :func:`superset_bound` evaluates it at the
node spacing and at half of it.  With white GPS noise in R the finer superset always has more
information, so the bound keeps falling as the spacing shrinks: it is valid for schedules on
the grid, not for continuous times, and the report says so (a continuous-time bound would
need the virtual-noise relaxation of Pazman, Hainy and Muller 2021, not implemented).  When
the uniform schedule is within a few percent of it, no grid schedule can do much better
("uniform is near-optimal", as Dette, Pepelyshev and Zhigljavsky 2013 prove for
trigonometric regression with correlated errors).
"""

from __future__ import annotations

import numpy as np

from inference.information.model import FullInformationModel
from oed.scenario import GP_KEYS, InferenceSettings, ScenarioError

__all__ = ["FullDesignModel", "full_model", "kernel_note", "superset_bound"]

SEPARABLE = 0.5
"""A parameter whose posterior sigma exceeds half its prior sigma is not separated by the data."""


def kernel_note(scenario) -> dict:
    """Which modelling-error kernel the full model uses, with a message for defaults."""
    s, d = scenario.inference, InferenceSettings()
    default = all(getattr(s, k) == getattr(d, k) for k in GP_KEYS)
    source = "seed 000 Table 3 (default)" if default else "scenario [inference]"
    if s.error_series:
        source = f"empirical covariance of {s.error_series}"
    out = {"source": source,
           "gp_kernel": list(s.gp_kernel), "gp_scale_um_s2": list(s.gp_scale_um_s2),
           "gp_length_s": list(s.gp_length_s), "bands": len(s.gp_bands), "process_noise": bool(s.process_noise)}
    if not s.process_noise:
        out["message"] = "inference.process_noise is off: the full model has no modelling error (white GPS noise only)"
    elif default:
        out["message"] = ("no calibrated kernel in the scenario: using seed 000's Table 3 kernel; "
                          "set [inference] kernel = \"empirical\" (or leave out kernel and every gp_* key) to "
                          "use the modelling error of the scenario's own orbit")
    return out


class FullDesignModel(FullInformationModel):
    """The full information model with what the designer asks of it
    (:mod:`oed.design.exact_schedule`): the criterion's indices, the bound, the kernel note."""

    def __init__(self, scenario, **options):
        super().__init__(scenario, **options)
        self.kernel = kernel_note(scenario)

    def criterion_index(self, parameters: list[str]) -> list[int]:
        """Indices in :attr:`names` of the criterion's parameters (thrusts and drag)."""
        missing = [p for p in parameters if p not in self.names]
        if missing:
            raise ScenarioError(
                f"design.parameters: {', '.join(missing)} not estimated by the full model "
                f"(it estimates {', '.join(self.names)}); use thrust or drag parameters with --model full"
            )
        return [self.names.index(p) for p in parameters]

    def check(self, problem, mode: str) -> None:
        """Refuse segment timings this model cannot resolve (shorter than its step)."""
        if mode != "measurements" and problem.min_segment_s < self.dense.step_s:
            raise ScenarioError(
                f"design.min_segment_h: {problem.min_segment_s / 3600:g} h is shorter than the full model's "
                f"integration step {self.dense.step_s:g} s; segments that short cannot be resolved"
            )

    def check_separable(self, tau_s, segments_s, angles_deg, idx, what: str) -> None:
        """Refuse a design that leaves drag or a criterion parameter at more than
        :data:`SEPARABLE` of its prior sigma (``what`` names the design in the message)."""
        sig = self.sigma(tau_s, segments_s, angles_deg)
        watch = sorted(set(idx) | ({self.names.index("drag")} if "drag" in self.names else set()))
        weak = [(self.names[i], sig[self.names[i]] / self.prior_sigma[i]) for i in watch
                if sig[self.names[i]] > SEPARABLE * self.prior_sigma[i]]
        if weak:
            names = ", ".join(f"{n} (posterior sigma {100 * r:.0f} % of its prior)" for n, r in weak)
            raise ScenarioError(
                f"{what} cannot separate {names}: too few measurements, or no thrust-free coast to tell drag "
                "from along-track thrust; add measurements or a coast (or design the thrust direction: --direction)"
            )

    def bound(self, problem, segments_s, angles_deg, idx, criterion: str) -> dict:
        """:func:`superset_bound` with its ``kind`` for ``result.json``."""
        b = superset_bound(self, problem, segments_s, angles_deg, idx, criterion)
        b["kind"] = (f"superset: all {b['times']} feasible times every {2 * b['spacing_s']:g} s measured, same "
                     f"thrust layout (valid for schedules on that grid; every {b['spacing_s']:g} s it is "
                     f"{b['value_fine']:.6g}, so it is not a continuous-time bound: see the multistart spread)")
        return b


def full_model(scenario, **options) -> FullDesignModel:
    """The :class:`FullDesignModel` of a scenario (options: :class:`FullInformationModel`'s)."""
    return FullDesignModel(scenario, **options)


def superset_bound(model: FullInformationModel, problem, segments_s, angles_deg, idx, criterion: str) -> dict:
    """The criterion with every feasible design node measured (module docstring).

    Args:
        model: the full information model.
        problem: :class:`oed.design.problem.DesignProblem` (period, blackouts).
        segments_s, angles_deg: the thrust layout the bound is for (s; pitch and yaw, deg).
        idx, criterion: the design criterion.

    Returns:
        ``{"value", "value_fine", "times", "spacing_s"}``: the bound at the node spacing
        (``value``, valid for schedules on the nodes) and at half of it.
    """
    out = {}
    for key, factor in (("value", 1), ("value_fine", 2)):
        n = factor * (model.dense.nodes_s.size - 1)
        t = np.linspace(0.0, problem.T_s, n + 1)
        for a, b in problem.blackout_s:
            t = t[(t <= a) | (t >= b)]
        out[key] = float(model.evaluate(t, segments_s, angles_deg, idx=idx, criterion=criterion).value)
        if factor == 1:
            out["times"] = int(t.size)
    out["spacing_s"] = model.dense.spacing_s / 2
    return out
