"""The result of ``thrust-oed infer``: the posterior ensemble of seed 000's Algorithm 1 and
its summaries, written as ``posterior.json`` and ``posterior_ensemble.csv``.

``posterior.json`` has the same keys for every method (units follow seed 000 Eq. 4: m,
m/s, um/s^2):

* ``scenario``, ``method`` (``ensemble``, ``es-mda``, ``ies``, ``linearized``, ``batch``), ``seed``,
  ``ensemble_size`` (members of the ensemble methods; ``null`` for the Gauss-Newton fits,
  whose ``posterior_ensemble.csv`` is a seeded Gaussian sample of the exact posterior),
  ``measurement_count``, ``wall_time_s`` and ``timings_s`` (per stage);
* ``parameters`` (names), ``units``, ``mean``, ``sigma``, ``covariance``, ``correlation``,
  ``quantiles`` (levels 2.5/16/50/84/97.5 % and per level one value per parameter),
  ``estimates`` (per parameter: mean, sigma and the quantiles, for reading by eye);
* ``nis``: normalised innovation squared of the prior-predictive ensemble mean with its
  chi-square acceptance interval (:func:`inference.estimation.enkf.nis`), ``null`` where it
  does not apply (Gauss-Newton fits, ensembles of at most d + 2 members);
* ``prior``: kind, mean, sigma, bounds per parameter, the ``treatment`` of the priors,
  the prior ensemble's mean and sigma (``null`` without an ensemble), and which prior it
  is beside the designer's (``source``, ``summary``, ``design_prior``, ``same_as_design``,
  ``differences``: :func:`inference.estimation.priors.prior_provenance`);
* ``verdict``: is the error bar to be trusted: ``level`` (``consistent``,
  ``conservative``, ``over-confident``, ``FAILED`` or ``unchecked``), ``direction``,
  ``message``, the chi-square ``tests`` and ``failures``
  (:func:`inference.estimation.verdicts.posterior_verdict`);
* ``thrust_mN``: per thrust segment the force ``F = m a`` with its 1-sigma (mN) and the
  mass used (``spacecraft.mass_kg`` and ``mass_sigma_kg``; ``null`` without a spacecraft);
* ``fit``: chi-square per degree of freedom of the estimate's residuals with its 95 % band
  and the RMS residuals per RSW axis (:mod:`inference.estimation.fit`; ``null`` values when
  the residuals were not computed);
* ``outliers``: the per-fix outlier screen of the fit (:mod:`inference.estimation.outliers`):
  threshold, metric, the ``flagged`` fixes (file line, time, score in sigma, residual), the
  ``worst`` fixes, the fixes ``rejected`` before the final fit and the number of ``refits``;
  ``null`` when the residuals were not computed;
* ``history``: one entry per iteration (ES-MDA updates, IES iterations, Gauss-Newton passes), ``null`` for
  the single ensemble Kalman update;
* ``extra``: method details (gain, gravity degree, convergence, ...) and anything a caller adds.

``posterior_ensemble.csv`` has one column per parameter (header = names) and one row per
posterior member.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import special

from inference.estimation.enkf import QUANTILE_LEVELS, EnsembleSummary, NISResult
from oed.parameters import is_thrust, parameter_unit
from oed.results import read_json, write_json
from oed.scenario import Spacecraft

__all__ = ["Posterior", "gaussian_summary", "read_posterior", "read_ensemble_csv", "write_ensemble_csv",
           "POSTERIOR_JSON", "ENSEMBLE_CSV", "POSTERIOR_KEYS"]

POSTERIOR_JSON = "posterior.json"
ENSEMBLE_CSV = "posterior_ensemble.csv"
POSTERIOR_KEYS = ("scenario", "method", "seed", "ensemble_size", "measurement_count", "wall_time_s", "timings_s",
                  "parameters", "units", "mean", "sigma", "covariance", "correlation", "quantiles", "estimates",
                  "nis", "prior", "fit", "outliers", "history", "verdict", "thrust_mN", "extra")
"""The keys of ``posterior.json``, the same for every method."""


@dataclass(kw_only=True)
class Posterior:
    """Posterior of the seed 000 parameters from any estimation method.

    Attributes:
        scenario_name: the scenario's name.
        parameters: parameter names (seed 000 Eq. 4 order).
        ensemble: ``(N, p)`` posterior members or Gaussian samples (m, m/s, um/s^2).
        summary: mean, sigma, covariance, correlation, quantiles of the posterior.
        method: the estimation method (:data:`inference.estimation.methods.METHODS`).
        seed: the seed that reproduces the run.
        ensemble_size: members of an ensemble method, ``None`` for the Gauss-Newton fits.
        measurement_count: number of measurement times m (d = 3m).
        wall_time_s: total wall time of the inference, s.
        nis: prior-predictive consistency diagnostic, ``None`` where it does not apply.
        prior: the prior's description (:meth:`inference.estimation.priors.PriorSpec.to_dict`).
        timings_s: wall time of the stages, s.
        fit: :func:`inference.estimation.fit.fit_statistics` of the estimate.
        outliers: :func:`inference.estimation.outliers.outlier_summary` of the fit, or ``None``.
        history: per-iteration records, ``None`` for a method without iterations.
        residuals: arrays for plotting (``times_s``, ``residual_rsw_m`` (m, 3) and the
            predicted 1-sigma ``band_rsw_m`` (m, 3)), not in JSON.
        trajectory: the fitted trajectory at the measurement times for the OEM output
            (``times_s`` (m,), ``states`` (m, 6) GCRF m and m/s, ``covariance`` (m, 6, 6)), not in JSON.
        verdict: :func:`inference.estimation.verdicts.posterior_verdict` of the estimate.
        spacecraft: the spacecraft whose mass turns accelerations into thrust
            (:meth:`oed.scenario.Spacecraft.thrust_mN`), ``None`` for none.
        extra: anything else to record (method details, truth values).
    """

    scenario_name: str
    parameters: list[str]
    ensemble: np.ndarray
    summary: EnsembleSummary
    method: str
    seed: int
    ensemble_size: int | None
    measurement_count: int
    wall_time_s: float
    nis: NISResult | None = None
    prior: dict = field(default_factory=dict)
    timings_s: dict = field(default_factory=dict)
    fit: dict = field(default_factory=dict)
    outliers: dict | None = None
    history: list | None = None
    residuals: dict = field(default_factory=dict, repr=False)
    trajectory: dict = field(default_factory=dict, repr=False)
    verdict: dict = field(default_factory=lambda: {"level": "unchecked", "message": "no verdict"})
    spacecraft: Spacecraft | None = None
    extra: dict = field(default_factory=dict)

    @property
    def mean(self) -> np.ndarray:
        return self.summary.mean

    @property
    def sigma(self) -> np.ndarray:
        return self.summary.sigma

    def index(self, name: str) -> int:
        try:
            return self.parameters.index(name)
        except ValueError:
            raise KeyError(f"parameter {name!r}: not in this posterior ({', '.join(self.parameters)})") from None

    def estimate(self, name: str) -> tuple[float, float]:
        """``(mean, sigma)`` of one parameter."""
        i = self.index(name)
        return float(self.summary.mean[i]), float(self.summary.sigma[i])

    def thrust_mN(self) -> dict[str, dict] | None:
        """Per thrust segment the force ``F = m a`` and its 1-sigma, mN, with the mass used
        (:meth:`oed.scenario.Spacecraft.thrust_mN`); ``None`` without a spacecraft."""
        if self.spacecraft is None:
            return None
        out = {}
        for n in self.parameters:
            if is_thrust(n):
                f, sf = self.spacecraft.thrust_mN(*self.estimate(n))
                out[n] = {"value": f, "sigma": sf, "mass_kg": self.spacecraft.mass_kg,
                          "mass_sigma_kg": self.spacecraft.mass_sigma_kg}
        return out

    def to_dict(self) -> dict[str, Any]:
        s = self.summary
        estimates = {}
        for i, n in enumerate(self.parameters):
            estimates[n] = {
                "mean": s.mean[i],
                "sigma": s.sigma[i],
                "unit": parameter_unit(n),
                **{f"q{100 * lv:g}": s.quantiles[k, i] for k, lv in enumerate(s.quantile_levels)},
            }
        return {
            "scenario": self.scenario_name,
            "method": self.method,
            "seed": self.seed,
            "ensemble_size": self.ensemble_size,
            "measurement_count": self.measurement_count,
            "wall_time_s": self.wall_time_s,
            "timings_s": self.timings_s,
            "parameters": self.parameters,
            "units": [parameter_unit(n) for n in self.parameters],
            "mean": s.mean,
            "sigma": s.sigma,
            "covariance": s.covariance,
            "correlation": s.correlation,
            "quantiles": {"levels": list(s.quantile_levels), "values": s.quantiles},
            "estimates": estimates,
            "nis": None if self.nis is None else self.nis.to_dict(),
            "prior": self.prior,
            "fit": self.fit,
            "outliers": self.outliers,
            "history": self.history,
            "verdict": self.verdict,
            "thrust_mN": self.thrust_mN(),
            "extra": self.extra,
        }

    def write(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``posterior.json`` and ``posterior_ensemble.csv`` into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        return {
            "posterior": write_json(out / POSTERIOR_JSON, self.to_dict()),
            "ensemble": write_ensemble_csv(out / ENSEMBLE_CSV, self.parameters, self.ensemble),
        }


def gaussian_summary(mean, cov) -> EnsembleSummary:
    """The summaries of the Gaussian posterior ``N(mean, cov)`` (the Gauss-Newton fits' exact
    posterior): its mean, 1-sigma, covariance, correlation and the normal quantiles at
    :data:`~inference.estimation.enkf.QUANTILE_LEVELS`, ``mean + z_level * sigma``.

    Args:
        mean: ``(p,)`` posterior mean.
        cov: ``(p, p)`` posterior covariance.

    Returns:
        :class:`~inference.estimation.enkf.EnsembleSummary`, as
        :func:`~inference.estimation.enkf.summarize` gives for an ensemble.

    Example:
        >>> s = gaussian_summary(np.array([1.0, 2.0]), np.diag([4.0, 0.25]))
        >>> s.sigma.tolist(), s.quantiles[1].round(3).tolist()
        ([2.0, 0.5], [-0.989, 1.503])
    """
    sigma = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = cov / np.outer(sigma, sigma)
    q = np.array([mean + special.ndtri(lv) * sigma for lv in QUANTILE_LEVELS])  # scipy.stats.norm.ppf
    return EnsembleSummary(mean=mean, sigma=sigma, covariance=cov, correlation=corr,
                           quantile_levels=tuple(QUANTILE_LEVELS), quantiles=q)


def write_ensemble_csv(path: str | Path, names: list[str], ensemble) -> Path:
    """One column per parameter, one row per member, 17 significant digits."""
    E = np.asarray(ensemble, dtype=float)
    if E.ndim != 2 or E.shape[1] != len(names):
        raise ValueError(f"ensemble: expected shape (N, {len(names)}), got {E.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    np.savetxt(tmp, E, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    tmp.replace(path)
    return path


def read_ensemble_csv(path: str | Path) -> tuple[list[str], np.ndarray]:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"ensemble file {path}: no such file")
    with path.open() as fh:
        names = fh.readline().strip().split(",")
    E = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if E.shape[1] != len(names):
        raise ValueError(f"{path}: {E.shape[1]} columns but {len(names)} names in the header")
    return names, E


def read_posterior(out_dir: str | Path) -> Posterior:
    """Load a :class:`Posterior` written by :meth:`Posterior.write` (the summaries, NIS,
    prior, fit, history and timings come from the JSON, the members from the CSV)."""
    out = Path(out_dir)
    d = read_json(out / POSTERIOR_JSON)
    missing = [k for k in POSTERIOR_KEYS if k not in d]
    if missing:
        raise ValueError(f"{out / POSTERIOR_JSON}: missing keys {', '.join(missing)} (expected the keys "
                         "Posterior.write writes; was it written by an older version?)")
    names, E = read_ensemble_csv(out / ENSEMBLE_CSV)
    if names != d["parameters"]:
        raise ValueError(f"{out}: ensemble columns {names} differ from posterior.json parameters {d['parameters']}")
    n = d["nis"]
    nis = None if n is None else NISResult(n["value"], n["dof"], n["lower"], n["upper"], n["confidence"],
                                           n["raw"], n["members"])
    q = d["quantiles"]
    summary = EnsembleSummary(np.asarray(d["mean"], dtype=float), np.asarray(d["sigma"], dtype=float),
                              np.asarray(d["covariance"], dtype=float), np.asarray(d["correlation"], dtype=float),
                              tuple(q["levels"]), np.asarray(q["values"], dtype=float))
    force = next(iter((d["thrust_mN"] or {}).values()), None)
    craft = None if force is None else Spacecraft(mass_kg=force["mass_kg"], mass_sigma_kg=force["mass_sigma_kg"])
    return Posterior(scenario_name=d["scenario"], parameters=names, ensemble=E, summary=summary,
                     method=d["method"], seed=d["seed"], ensemble_size=d["ensemble_size"],
                     measurement_count=d["measurement_count"], wall_time_s=d["wall_time_s"], nis=nis,
                     prior=d["prior"], timings_s=d["timings_s"], fit=d["fit"], outliers=d["outliers"],
                     history=d["history"], verdict=d["verdict"], spacecraft=craft, extra=d["extra"])
