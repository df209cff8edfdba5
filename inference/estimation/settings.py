"""The settings every estimation method takes (:func:`inference.estimation.methods.estimate`):
ensemble size and seed, ES-MDA updates, forward-model gravity degree and step, threads,
compiled code, progress bar.  ``None`` means the scenario's ``[inference]`` value;
:meth:`EstimationSettings.resolved` fills those in and checks every value.

**Ensemble-size floor** (:func:`ensemble_floor`): an ensemble update with fewer members than
``max(d + 3, 10 p)`` (``d`` measurement components, ``p`` estimated parameters) is refused
unless ``force``.  Below ``d + 3`` the NIS, the ensemble's one consistency test, does not
exist (its inverse sample covariance needs ``N > d + 2``) and the gain is built from a rank
``N - 1 < d`` sample: on seed000-example (d = 291) 5, 20 and 50 members gave sigma(a1) 0.001,
0.026 and 0.105 um/s^2 against 0.30 at 2500, with means off by up to 10 sigma.  ``10 p``
members keep the sampling error of the parameter covariance near 1/sqrt(2 * 10 p) (16 % at
p = 2, the floor on short arcs).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from oed.results import plain
from oed.scenario import OUTLIER_ACTIONS, Scenario

__all__ = ["EstimationSettings", "GAINS", "ensemble_floor", "check_ensemble_size"]

GAINS = ("svd", "cholesky", "auto")
"""Kalman-gain formulations of :func:`inference.estimation.enkf.kalman_gain`."""


def _check_int(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {plain(value)}")
    return int(value)


def ensemble_floor(measurement_components: int, parameters: int) -> int:
    """The fewest ensemble members accepted without ``force``: ``max(d + 3, 10 p)``
    (module docstring).

    Args:
        measurement_components: ``d``, the length of the measurement vector (3 per fix).
        parameters: ``p``, the number of estimated parameters.

    Returns:
        The floor (members).
    """
    return int(max(int(measurement_components) + 3, 10 * int(parameters)))


def check_ensemble_size(members: int, measurement_components: int, parameters: int, *, force: bool = False,
                        option: str = "ensemble size") -> str | None:
    """Refuse an ensemble below :func:`ensemble_floor` unless ``force``.

    Args:
        members: the ensemble size N.
        measurement_components: ``d`` (3 per fix, 2 per fix for radial/along-track data).
        parameters: ``p``, estimated parameters.
        force: accept it anyway (the returned warning says what is lost).
        option: the name of the setting in messages (``--ensemble`` on the command line).

    Returns:
        ``None`` at or above the floor, else (with ``force``) the warning to print.

    Raises:
        ValueError: below the floor without ``force``.
    """
    floor = ensemble_floor(measurement_components, parameters)
    if members >= floor:
        return None
    text = (f"{option}: {members} members are below the floor of {floor} for {measurement_components} measurement "
            f"components and {parameters} parameters (max(d + 3, 10 p)): the NIS consistency test needs more than "
            f"d + 2 = {measurement_components + 2} members, and a smaller ensemble under-states sigma (seed 000 "
            f"example: 20 members gave sigma(a1) 0.026 against 0.30 um/s^2)")
    if not force:
        raise ValueError(f"{text}; use at least {floor} members, or force it (--force) to accept that")
    return text + "; forced: the error bar is not checked and likely too small"


@dataclass(frozen=True)
class EstimationSettings:
    """How to run an estimation method (all optional).

    Attributes:
        ensemble_size: members N of the ensemble methods (default ``inference.ensemble_size``,
            2500), >= 2.
        seed: non-negative seed of the prior, noise and perturbation streams (ensemble
            methods) or of the Gaussian sample (Gauss-Newton fits); default ``inference.seed``.
        iterations: ES-MDA updates (``method="es-mda"``), or the iteration limit of ``method="ies"``, >= 1.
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
        force: run an ensemble below :func:`ensemble_floor` (its posterior says so in
            ``extra["forced"]`` and its verdict is ``unchecked`` without the NIS).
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
    force: bool = False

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
