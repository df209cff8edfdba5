"""The estimation methods of the seed 000 parameters (Eq. 4) behind one signature.

    estimate(scenario, measurements, method, settings) -> Posterior

* ``"ensemble"``: the single ensemble Kalman update of seed 000 (Algorithm 1, Eqs. 7-8;
  :func:`inference.estimation.ensemble.ensemble_kalman`);
* ``"es-mda"``: the ensemble smoother with multiple data assimilation, ``settings.iterations``
  updates with inflated noise (:func:`inference.estimation.es_mda.es_mda`);
* ``"ies"``: the iterative ensemble smoother, each member's Gauss-Newton iteration with the
  ensemble's average sensitivity until its steps fall below a tenth of a sigma, at most
  ``settings.iterations`` propagations (:func:`inference.estimation.ies.ies`);
* ``"linearized"``: damped Gauss-Newton on the full dynamics with the Gaussian-process
  modelling error of Section 5 in the measurement covariance
  (:func:`inference.estimation.linearized.linearized`);
* ``"batch"``: the same fit without the modelling error, the classical batch least squares
  (:func:`inference.estimation.linearized.batch`).

Every method returns a :class:`inference.estimation.posterior.Posterior`, written as
``posterior.json`` with the same keys whatever the method, with the fit's outlier screen
(:mod:`inference.estimation.outliers`).  With ``settings.outliers = "reject"`` the flagged
fixes are removed and the method run again, until a fit flags none (at most
:data:`MAX_REFITS` refits); the removed fixes are listed in ``outliers["rejected"]``.  This
module only dispatches: the method modules never import it.
"""

from __future__ import annotations

from inference.estimation.common_thrust import common_thrust_of
from inference.estimation.ensemble import ensemble_kalman
from inference.estimation.es_mda import es_mda
from inference.estimation.ies import ies
from inference.estimation.linearized import batch, linearized
from inference.estimation.observations import observations
from inference.estimation.posterior import Posterior
from inference.estimation.settings import EstimationSettings
from oed.scenario import Scenario, load_scenario

__all__ = ["ENSEMBLE_METHODS", "MAX_REFITS", "METHODS", "METHOD_ALIASES", "default_method", "method_name", "resolve_method", "estimate",
           "infer"]

MAX_REFITS = 5
"""Most refits after removing outliers (each removes every fix its predecessor flagged)."""

_METHODS = {"ensemble": ensemble_kalman, "es-mda": es_mda, "ies": ies, "linearized": linearized, "batch": batch}
METHODS = tuple(_METHODS)
ENSEMBLE_METHODS = ("ensemble", "es-mda", "ies")
"""The methods that propagate an ensemble (their size floor applies, :func:`inference.estimation.settings.ensemble_floor`)."""
"""Names of the estimation methods: ``ensemble``, ``es-mda``, ``ies``, ``linearized``, ``batch``."""
METHOD_ALIASES = {"linearised": "linearized", "es_mda": "es-mda", "esmda": "es-mda", "enkf": "ensemble",
                  "sies": "ies", "iterative": "ies"}
"""Other spellings accepted for :data:`METHODS` (British ``linearised``, ...)."""


def method_name(name: str) -> str:
    """The method of :data:`METHODS` that ``name`` (a name or an alias of
    :data:`METHOD_ALIASES`, any case) stands for.

    Raises:
        ValueError: naming the methods and aliases allowed.

    Example:
        >>> method_name("linearised")
        'linearized'
    """
    key = str(name).strip().lower()
    key = METHOD_ALIASES.get(key, key)
    if key not in _METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)} (or {', '.join(METHOD_ALIASES)}), "
                         f"got {name!r}")
    return key


def default_method(scenario: Scenario, ensemble_options=()) -> tuple[str, str]:
    """The method a scenario is inferred with when none is named, and why (a sentence).

    ``"ensemble"`` when ``ensemble_options`` (the names of given ensemble settings, e.g.
    ``("--ensemble",)``) is not empty: an ensemble setting names the method.

    ``"linearized"`` when the modelling error is the empirical covariance of the orbit's
    calibration arcs (``inference.kernel = "empirical"`` or an ``error_series``; the default
    of new scenarios): there the thrust posterior is ~500x narrower than its prior, and seed
    000's single ensemble update, one linear step across that range, came out biased (mean z
    +0.50) and over-confident (z std 1.33) on the first draw of the 64 campaign orbits, with
    1000 or 2500 members alike, where the linearised fit of the same data held (+0.04, 0.998)
    and ES-MDA nearly did (+0.14, 1.15; README, "Calibration across orbits").  Otherwise
    ``"ensemble"``, seed 000's method, with which the seeds' kernels are reproduced.
    """
    if ensemble_options:
        return "ensemble", f"{' and '.join(ensemble_options)} given; --method to choose another"
    inf = scenario.inference
    if inf.kernel == "empirical" or inf.error_series:
        return "linearized", ("the default with the empirical modelling-error covariance: seed 000's single "
                              "ensemble update is biased at its precision (--method ensemble to use it)")
    return "ensemble", "seed 000's single ensemble Kalman update, the default with a kernel"


def resolve_method(scenario: Scenario, method: str | None = None, ensemble_options=()) -> str:
    """``method`` checked (:func:`method_name`), or :func:`default_method` when it is ``None``."""
    return default_method(scenario, ensemble_options)[0] if method is None else method_name(method)


def estimate(scenario: Scenario | str, measurements, method: str | None = None,
             settings: EstimationSettings | None = None, *, model=None) -> Posterior:
    """Estimate the parameters of seed 000 Eq. 4 from position measurements.

    Args:
        scenario: :class:`oed.scenario.Scenario` or a name/path for ``load_scenario``.
        measurements: object with ``times_s`` (m,) s since the epoch and ``positions_m``
            (m, 3) GCRF m (:func:`oed.measurements.read_measurements`, or a
            ``TruthResult.measurements()``).
        method: one of :data:`METHODS` (``None``: :func:`default_method` of the scenario).
        settings: :class:`EstimationSettings` (default: all defaults, i.e. the scenario's).
        model: a ready model for these times to reuse across runs: a
            :class:`inference.dynamics.propagator.ForwardModel` for the ensemble methods, a
            :class:`inference.dynamics.linearization.Linearization` for the Gauss-Newton fits.

    Returns:
        :class:`inference.estimation.posterior.Posterior`.

    Raises:
        ValueError: an unknown method (:func:`method_name`), a bad setting, an ensemble
            below the size floor without ``settings.force``
            (:func:`inference.estimation.settings.check_ensemble_size`), or measurements that
            do not belong to the scenario (:func:`inference.estimation.observations.check_measurements`).
    """
    sc = load_scenario(scenario)
    method = resolve_method(sc, method)
    resolved = (settings or EstimationSettings()).resolved(sc)
    obs = observations(sc, measurements)
    post = _METHODS[method](sc, obs, resolved, model)
    rejected, refits, original = [], 0, list(range(obs.count))
    while resolved.outliers == "reject" and post.outliers and post.outliers["flagged"] and refits < MAX_REFITS:
        bad = {f["index"] for f in post.outliers["flagged"]}
        rejected += [{**f, "index": original[f["index"]]} for f in post.outliers["flagged"]]
        keep = [i for i in range(obs.count) if i not in bad]
        obs, original = obs.subset(keep), [original[i] for i in keep]
        post = _METHODS[method](sc, obs, resolved, None)  # the model was built for the old times
        refits += 1
    if post.outliers is not None:  # indices into the measurements as given
        for key in ("flagged", "worst"):
            post.outliers[key] = [{**f, "index": original[f["index"]]} for f in post.outliers[key]]
        post.outliers.update(action=resolved.outliers, rejected=rejected, refits=refits)
    common = common_thrust_of(post, sc.maneuver)  # thrust_model = "common": one thruster over the firings
    if common is not None:
        post.extra["common_thrust"] = common
    return post


def infer(scenario, measurements, ensemble_size: int | None = None, seed: int | None = None,
          method: str | None = None, progress: bool = True, *, degree: int | None = None,
          step_s: float | None = None, chunk_size: int | None = None, compiled: bool = True,
          gain: str = "svd", forward=None, residuals: bool = True, iterations: int = 4,
          threads: int | None = None, outliers: str | None = None, outlier_sigma: float | None = None,
          force: bool = False) -> Posterior:
    """Infer the thrust (and the initial state and drag) of seed 000 Eq. 4 from GPS
    positions: :func:`estimate` with the settings as keywords.

    Args:
        scenario: :class:`oed.scenario.Scenario` or a name/path for ``load_scenario``.
        measurements: ``times_s`` (m,) s since the epoch and ``positions_m`` (m, 3) GCRF m.
        ensemble_size: members N (default ``scenario.inference.ensemble_size``, 2500).
        seed: non-negative seed (default ``scenario.inference.seed``).
        method: one of :data:`METHODS` (``"ensemble"``, ``"es-mda"``, ``"ies"``, ``"linearized"``, ``"batch"``;
            ``None``: ``"ensemble"`` when ``ensemble_size`` or ``chunk_size`` is given, else
            :func:`default_method` of the scenario).
        progress: show a progress bar during the ensemble propagation.
        degree, step_s: gravity degree and largest integration step (s) of the model.
        chunk_size: members per propagation batch (default ``inference.chunk_size``).
        compiled: use compiled CasADi code.
        gain: Kalman-gain formulation (``"svd"``, ``"cholesky"``, ``"auto"``).
        forward: a ready model for these times (see ``model`` of :func:`estimate`).
        residuals: compute the fit statistics of the posterior mean (ensemble methods).
        iterations: ES-MDA updates, or the iteration limit of ``"ies"``, >= 1.
        threads: threads of the ensemble propagation (default 2).
        outliers, outlier_sigma: ``"flag"`` or ``"reject"`` glitched fixes above the threshold
            (equivalent normal sigmas; defaults ``inference.outliers`` / ``outlier_sigma``).
        force: run an ensemble below the size floor
            (:func:`inference.estimation.settings.ensemble_floor`).

    Returns:
        :class:`inference.estimation.posterior.Posterior`; ``posterior.write(out_dir)`` writes
        ``posterior.json`` and ``posterior_ensemble.csv``.

    Example:
        >>> from inference import infer, simulate
        >>> from oed import load_scenario
        >>> sc = load_scenario("seed000-example")
        >>> post = infer(sc, simulate(sc).measurements(), method="linearized")             # doctest: +SKIP
        >>> mean, sigma = post.estimate("a1")                                               # doctest: +SKIP
        >>> print(f"thrust {mean:.1f} +/- {sigma:.1f} um/s^2")                              # doctest: +SKIP
        thrust 25.0 +/- 0.3 um/s^2
    """
    scenario = load_scenario(scenario)
    given = [n for n, v in (("ensemble_size", ensemble_size), ("chunk_size", chunk_size)) if v is not None]
    method = resolve_method(scenario, method, given)  # an ensemble setting names the method, as in the CLI
    settings = EstimationSettings(ensemble_size=ensemble_size, seed=seed, iterations=iterations, degree=degree,
                                  step_s=step_s, chunk_size=chunk_size, threads=threads, compiled=compiled,
                                  progress=progress, gain=gain, residuals=residuals, outliers=outliers,
                                  outlier_sigma=outlier_sigma, force=force)
    return estimate(scenario, measurements, method, settings, model=forward)
