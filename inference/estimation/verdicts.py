"""Graded verdicts on the consistency of an estimate with its own noise model: is the
error bar to be trusted, and if not, which way is it wrong?

A statistic that is chi-square with ``d`` degrees of freedom when the model and its noise
describe the data (the NIS of an ensemble prior predictive,
:func:`inference.estimation.enkf.nis`; the ``e^T R^-1 e`` of a fit,
:func:`inference.estimation.fit.fit_statistics`) is graded against the one band
:func:`inference.estimation.enkf.chi2_interval`:

=================  =====================================================================
``consistent``     inside the central 95 % band
``conservative``   below it: the predicted spread is wider than the data's (sigma too large)
``over-confident`` above it: the data scatter more than predicted (sigma too small)
``FAILED``         one-sided tail probability below :data:`FAIL_P_VALUE` (1e-6) on either
                   side: the model does not describe the data, its sigma means nothing
=================  =====================================================================

:func:`posterior_verdict` joins the statistics of one estimate with the checks that need
no statistic (a Gauss-Newton fit that did not converge, a drag or thrust estimate far
outside its prior) into the one verdict every method reports (``posterior.json["verdict"]``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.special

from inference.estimation.enkf import chi2_interval
from oed.parameters import parameter_group, parameter_unit

__all__ = ["VERDICTS", "FAIL_P_VALUE", "PRIOR_SIGMAS_FAIL", "Verdict", "chi2_verdict", "posterior_verdict"]

VERDICTS = ("consistent", "conservative", "over-confident", "FAILED")
"""The graded verdicts of a chi-square consistency statistic (:func:`chi2_verdict`), from
best to worst."""

FAIL_P_VALUE = 1e-6
"""A statistic whose one-sided chi-square tail probability is below this is FAILED: the
model does not describe the data (for d = 291, NIS above 410 or below 190)."""


@dataclass(frozen=True)
class Verdict:
    """The graded verdict of one chi-square statistic.

    Attributes:
        level: one of :data:`VERDICTS`.
        direction: ``"conservative"`` (below the band: the predicted spread is wider than
            the data's, the error bar too large), ``"over-confident"`` (above: the data
            scatter more than predicted, the error bar too small) or ``None`` (inside).
        statistic: what was tested (``"NIS"``, ``"fit chi^2"``).
        value: the statistic; dof: its degrees of freedom.
        lower, upper: its central ``1 - alpha`` band (:func:`chi2_interval`).
        p_value: the chi-square tail probability on the side the value lies
            (``P(X <= value)`` below the median, ``P(X >= value)`` above).
        message: one sentence in plain numbers.
    """

    level: str
    direction: str | None
    statistic: str
    value: float
    dof: int
    lower: float
    upper: float
    p_value: float
    message: str

    @property
    def failed(self) -> bool:
        return self.level == "FAILED"

    def to_dict(self) -> dict:
        return {"level": self.level, "direction": self.direction, "statistic": self.statistic, "value": self.value,
                "dof": self.dof, "band_95": [self.lower, self.upper], "p_value": self.p_value,
                "fail_p_value": FAIL_P_VALUE, "message": self.message}


def _p_text(p: float) -> str:
    return "p < 1e-300" if p < 1e-300 else f"p = {p:.2g}"


def chi2_verdict(value: float, dof: int, *, statistic: str = "chi^2", alpha: float = 0.05,
                 fail_p: float = FAIL_P_VALUE) -> Verdict:
    """Graded verdict of a statistic that is chi-square with ``dof`` degrees of freedom
    when the model and its noise describe the data (the NIS of an ensemble, a fit's
    ``e^T R^-1 e``).

    * ``consistent``: inside the central ``1 - alpha`` band (:func:`chi2_interval`);
    * ``conservative``: below the band (the predicted spread is wider than the data's:
      the error bar is larger than it needs to be);
    * ``over-confident``: above the band (the data scatter more than the model predicts:
      the error bar is too small);
    * ``FAILED``: the one-sided tail probability is below ``fail_p`` (:data:`FAIL_P_VALUE`)
      on either side: the model does not describe the data and its error bar means nothing.

    Args:
        value: the statistic (dimensionless, >= 0).
        dof: its degrees of freedom, >= 1.
        statistic: its name in the message.
        alpha: probability outside the band, in (0, 1).
        fail_p: tail probability below which the verdict is FAILED, in (0, alpha / 2).

    Returns:
        :class:`Verdict`.

    Example:
        >>> chi2_verdict(235.0, 291, statistic="NIS").level
        'conservative'
        >>> chi2_verdict(81832.0, 291, statistic="NIS").level
        'FAILED'
    """
    lo, hi = chi2_interval(dof, alpha)
    if not 0.0 < fail_p < alpha / 2.0:
        raise ValueError(f"fail_p: expected a probability in (0, alpha / 2 = {alpha / 2:g}), got {fail_p:g}")
    x = float(value)
    if not (np.isfinite(x) and x >= 0.0):
        raise ValueError(f"value: expected a finite non-negative chi-square statistic, got {x:g}")
    # scipy.stats.chi2's median, cdf and sf, as scipy computes them (scipy.stats takes ~1 s to import)
    below = x < 2.0 * scipy.special.gammaincinv(dof / 2.0, 0.5)
    p = float(scipy.special.chdtr(dof, x) if below else scipy.special.chdtrc(dof, x))
    band = "95 % band" if abs(alpha - 0.05) < 1e-12 else f"{100 * (1 - alpha):g} % band"
    band = f"{band} [{lo:.4g}, {hi:.4g}] (d = {dof}"
    if lo <= x <= hi:
        return Verdict("consistent", None, statistic, x, int(dof), lo, hi, p,
                       f"{statistic} {x:.6g} inside its {band})")
    direction = "conservative" if below else "over-confident"
    why = ("the predicted spread is wider than the data's, the error bar larger than it needs to be" if below
           else "the data scatter more than the model predicts, the error bar too small")
    side = "below" if below else "above"
    if p < fail_p:
        return Verdict("FAILED", direction, statistic, x, int(dof), lo, hi, p,
                       f"{statistic} {x:.6g} far {side} its {band}, {_p_text(p)}; the FAILED level is p < "
                       f"{fail_p:g}): {direction} beyond doubt, the model does not describe these data")
    return Verdict(direction, direction, statistic, x, int(dof), lo, hi, p,
                   f"{statistic} {x:.6g} {side} its {band}, {_p_text(p)}): {why}")


PRIOR_SIGMAS_FAIL = 5.0
"""A drag or thrust estimate more than this many prior sigmas from its prior's centre is
FAILED (for seed 000's thrust prior U[0, 40] um/s^2: outside [-37.7, 77.7] um/s^2): the
data pulled it where the prior says it cannot be."""

_RANK = {"unchecked": 0, "consistent": 1, "conservative": 2, "over-confident": 3, "FAILED": 4}

_CAUSES = {
    "over-confident": [
        "the scenario's orbit.epoch is not the data's epoch (an offset moves the Earth's field and atmosphere "
        "under the orbit without moving the orbit: the data gate cannot see it)",
        "a force the model lacks or mis-sizes (run `thrust-oed diagnose`)",
        "GPS noise larger than measurements.sigma_m, or a modelling-error kernel too small for this orbit "
        "(`thrust-oed calibrate --error full`)",
    ],
    "conservative": [
        "measurements.sigma_m larger than the data's noise (a 3-sigma value given as 1-sigma?)",
        "a modelling-error kernel far larger than this orbit's (`thrust-oed calibrate --error full`)",
    ],
}


def posterior_verdict(method: str, *, nis=None, fit_chi2: tuple[float, int] | None = None, prior: dict | None = None,
                      mean=None, converged: bool | None = None, note: str | None = None,
                      fit_status: str | None = None) -> dict:
    """The one verdict of an estimate (``posterior.json["verdict"]``): the worst of its
    chi-square verdicts and of the checks that need no statistic.

    Args:
        method: the estimation method (names the batch fit's known cause).
        nis: :class:`inference.estimation.enkf.NISResult` of the prior predictive, or ``None``.
        fit_chi2: ``(chi2, dof)`` of the estimate's residuals when that chi^2 is taken in the
            method's own noise model (the Gauss-Newton fits; an ensemble without process
            noise), else ``None``.
        prior: the prior's description (``parameters``, ``mean``, ``sigma``; see
            :meth:`inference.estimation.priors.PriorSpec.to_dict`).
        mean: ``(p,)`` the estimate in the prior's parameter order.
        converged: whether an iterative fit converged (``None``: not iterative).
        note: why no statistic applies (e.g. the NIS needs more members), for the message.
        fit_status: how an iterative fit that did not converge ended (``"stalled"``,
            ``"iteration limit"``), for the message.

    Returns:
        dict: ``level`` (``unchecked`` when no statistic applies, else one of :data:`VERDICTS`),
        ``direction``, ``message``, ``tests`` (each :meth:`Verdict.to_dict`), ``failures``
        (plain sentences) and ``likely_causes`` (when FAILED).
    """
    tests = []
    if nis is not None:
        tests.append(chi2_verdict(nis.value, nis.dof, statistic="NIS", alpha=1.0 - nis.confidence))
    if fit_chi2 is not None:
        tests.append(chi2_verdict(fit_chi2[0], fit_chi2[1], statistic="fit chi^2"))
    failures = []
    if converged is False:
        failures.append("the Gauss-Newton fit did not converge" + (f" ({fit_status})" if fit_status else ""))
    if prior is not None and mean is not None:
        for i, n in enumerate(prior["parameters"]):
            if parameter_group(n) not in ("drag", "thrust") or not prior["sigma"][i] > 0:
                continue
            k = abs(float(mean[i]) - float(prior["mean"][i])) / float(prior["sigma"][i])
            if k > PRIOR_SIGMAS_FAIL:
                u = parameter_unit(n)
                failures.append(f"{n} = {float(mean[i]):.6g} {u} lies {k:.3g} prior sigmas from the prior's centre "
                                f"{float(prior['mean'][i]):.6g} {u} (limit {PRIOR_SIGMAS_FAIL:g})")
    # whatever its chi^2 says, the batch fit's sigma leaves the modelling error out
    caveat = ["batch least squares leaves the modelling error out of its noise model (seed 000): its sigma is not "
              "the thrust's error bar (seed000-example: 0.005 against 0.30 um/s^2 with it)"] if method == "batch" else []
    worst = max(tests, key=lambda v: _RANK[v.level], default=None)
    level = "FAILED" if failures else (worst.level if worst is not None else "unchecked")
    direction = worst.direction if worst is not None else None
    parts = failures + [v.message for v in tests] + caveat
    message = "; ".join(parts) if parts else ("no consistency statistic applies to this estimate"
                                              + (f" ({note})" if note else ""))
    causes = []
    if level == "FAILED":
        if method == "batch" and direction == "over-confident":  # the known cause
            causes.append("the modelling error the batch fit leaves out: use --method linearized or ensemble")
        elif worst is not None and worst.failed:
            causes += _CAUSES.get(direction or "", [])
        if any("prior sigmas" in f for f in failures):
            causes.append("data that do not belong to this scenario's maneuver (segments_h, thrust direction)")
    return {"level": level, "direction": direction, "message": message, "tests": [v.to_dict() for v in tests],
            "failures": failures, "likely_causes": causes}
