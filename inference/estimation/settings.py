"""The settings every estimation method takes (:func:`inference.estimation.methods.estimate`):
ensemble size and seed, ES-MDA updates, forward-model gravity degree and step, threads,
compiled code, progress bar.  ``None`` means the scenario's ``[inference]`` value;
:meth:`EstimationSettings.resolved` fills those in and checks every value.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from oed.scenario import OUTLIER_ACTIONS, Scenario

__all__ = ["EstimationSettings", "GAINS"]

GAINS = ("svd", "cholesky", "auto")
"""Kalman-gain formulations of :func:`inference.estimation.enkf.kalman_gain`."""


def _check_int(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class EstimationSettings:
    """How to run an estimation method (all optional).

    Attributes:
        ensemble_size: members N of the ensemble methods (default ``inference.ensemble_size``,
            2500), >= 2.
        seed: non-negative seed of the prior, noise and perturbation streams (ensemble
            methods) or of the Gaussian sample (Gauss-Newton fits); default ``inference.seed``.
        iterations: ES-MDA updates (``method="es-mda"``), >= 1.
        degree: gravity degree of the forward model (default
            ``inference.dynamics.gravity_degree``).
        step_s: largest integration step of the forward model, s (default ``inference.step_s``).
        chunk_size: members per propagation batch (default ``inference.chunk_size``), >= 1.
        threads: threads of the ensemble propagation (default the forward model's, 2).
        compiled: use compiled CasADi code for the ensemble propagation.
        progress: show a progress bar during the ensemble propagation.
        gain: Kalman-gain formulation, one of :data:`GAINS` (default ``"svd"``: the gain with
            the known measurement-noise covariance ``Sigma_lambda = C_f + sigma^2 I``, which
            removes the sampling error of the perturbations from the gain; on seed000-example
            the posterior sigma of 2500 members is then within 1 % of 10000 members', against
            2-4 % low with the sample covariance).
        residuals: propagate the posterior mean (no process noise) for the fit statistics and
            the residual figure (ensemble methods; the Gauss-Newton fits always have them).
        samples: size of the Gaussian sample of a Gauss-Newton posterior, >= 1.
        max_iter: Gauss-Newton iterations per fit, >= 1.
        outliers: ``"flag"`` the fixes above ``outlier_sigma`` or ``"reject"`` them and refit
            (default ``inference.outliers``; :mod:`inference.estimation.outliers`).
        outlier_sigma: the outlier threshold in equivalent normal sigmas, > 0 (default
            ``inference.outlier_sigma``, 5).
    """

    ensemble_size: int | None = None
    seed: int | None = None
    iterations: int = 4
    degree: int | None = None
    step_s: float | None = None
    chunk_size: int | None = None
    threads: int | None = None
    compiled: bool = True
    progress: bool = True
    gain: str = "svd"
    residuals: bool = True
    samples: int = 2000
    max_iter: int = 30
    outliers: str | None = None
    outlier_sigma: float | None = None

    def resolved(self, scenario: Scenario) -> "EstimationSettings":
        """These settings with ``None`` replaced by the scenario's values, checked.

        Args:
            scenario: supplies ``scenario.inference``.

        Returns:
            :class:`EstimationSettings` with ``ensemble_size``, ``seed``, ``step_s`` and
            ``chunk_size`` set.

        Raises:
            ValueError: naming the setting and what was expected (``degree``, ``step_s`` and
            ``threads`` are checked by the forward model).
        """
        s = scenario.inference
        n = _check_int(s.ensemble_size if self.ensemble_size is None else self.ensemble_size, "ensemble size", 2)
        seed = _check_int(s.seed if self.seed is None else self.seed, "seed", 0)
        chunk = _check_int(s.chunk_size if self.chunk_size is None else self.chunk_size, "chunk size", 1)
        step = s.step_s if self.step_s is None else self.step_s  # checked by the forward model
        _check_int(self.iterations, "iterations", 1)
        _check_int(self.samples, "samples", 1)
        _check_int(self.max_iter, "max_iter", 1)
        if self.gain not in GAINS:
            raise ValueError(f"gain: expected one of {', '.join(GAINS)}, got {self.gain!r}")
        action = s.outliers if self.outliers is None else self.outliers
        if action not in OUTLIER_ACTIONS:
            raise ValueError(f"outliers: expected one of {', '.join(OUTLIER_ACTIONS)}, got {action!r}")
        threshold = s.outlier_sigma if self.outlier_sigma is None else self.outlier_sigma
        if not (isinstance(threshold, (int, float)) and threshold > 0):
            raise ValueError(f"outlier sigma (--outlier-sigma): expected a positive number, got {threshold!r}")
        return dataclasses.replace(self, ensemble_size=n, seed=seed, chunk_size=chunk, step_s=step, outliers=action,
                                   outlier_sigma=float(threshold))
