"""Orchestration of the seed 000 inference: prior ensemble, process-noise realisations,
ensemble propagation, perturbed observations, ensemble Kalman update, summaries.

    Psi   ~ P(psi)                                    (Algorithm 1, line 5; Section 6)
    n_i   ~ GP(0, eta) per member, RSW axes           (Section 5, Eq. 10, Table 3)
    Lam_i = f(Psi_i; n_i) + nu_i                      (line 6; Eqs. 3, 5, 9)
    Psi+  = Psi - K (Lam - lambda*)                   (lines 7-10; Eqs. 7-8)

The measurement vector is ordered as seed 000 Eq. 3: all x, then all y, then all z.
Members are propagated in chunks of ``scenario.inference.chunk_size`` (progress bar,
bounded memory: the process noise of one chunk is ``chunk x K x 3`` doubles).

Random streams: ``numpy.random.SeedSequence(seed).spawn(3)`` gives independent streams
for the prior, the process noise (one stream per member, :class:`StepNoise`) and the
measurement perturbations, so one seed reproduces a run whatever the chunk size.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from inference.estimation import enkf as enku
from inference.estimation.posterior import Posterior
from inference.estimation.priors import prior_spec, propagate_two_body_j2
from oed.measurements import measurement_vector
from oed.scenario import Scenario, load_scenario

__all__ = ["infer", "measurement_vector", "check_measurements", "StepNoise", "METHODS"]

METHODS = ("ensemble", "es-mda", "linearized", "batch")
ORBIT_MATCH_TOLERANCE_M = 200e3
"""Largest distance between the first measurement and the scenario's orbit (propagated
to the first measurement time under two-body + J2) before the data is rejected as
belonging to another scenario."""


def _check_int(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def check_measurements(scenario: Scenario, times_s, positions_m, source: str = "measurements") -> None:
    """Reject measurements that cannot belong to ``scenario``: times outside the maneuver
    ``[0, T]``, fewer than 2 rows, or a first position more than
    :data:`ORBIT_MATCH_TOLERANCE_M` from the scenario's orbit."""
    t = np.asarray(times_s, dtype=float).reshape(-1)
    r = np.asarray(positions_m, dtype=float)
    if t.size < 2 or r.shape != (t.size, 3):
        raise ValueError(f"{source}: expected at least 2 times and (m, 3) positions, got {t.size} times and "
                         f"positions of shape {r.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
        raise ValueError(f"{source}: NaN or infinite values")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{source}: times must be strictly increasing")
    T = scenario.maneuver.duration_s
    if t[0] < -1e-6 or t[-1] > T + 1e-6:
        raise ValueError(f"{source}: times span [{t[0]:g}, {t[-1]:g}] s, outside the maneuver [0, {T:g}] s of "
                         f"scenario '{scenario.name}'")
    from oed.frames import initial_state_eci

    x0 = initial_state_eci(scenario.orbit)
    x1 = propagate_two_body_j2(x0[None], float(t[0]), rtol=1e-9)[0] if t[0] > 0 else x0
    miss = float(np.linalg.norm(r[0] - x1[:3]))
    if miss > ORBIT_MATCH_TOLERANCE_M:
        raise ValueError(
            f"{source}: the first position is {miss / 1e3:.1f} km from the orbit of scenario '{scenario.name}' "
            f"(tolerance {ORBIT_MATCH_TOLERANCE_M / 1e3:.0f} km); are these measurements for another scenario?"
        )


def _progress(total: int, enabled: bool, desc: str):
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    if tqdm is None or not enabled:
        class _Null:
            def update(self, n):
                pass

            def close(self):
                pass

        return _Null()
    return tqdm(total=total, desc=desc, unit="member", file=sys.stderr, dynamic_ncols=True)


class StepNoise:
    """Process noise of seed 000 Section 5 on the forward model's integration steps.

    The forward model holds the noise constant over each step, so each value is the
    average of the Gaussian process (Eq. 10; scales and lengths
    ``inference.gp_scale_um_s2`` / ``gp_length_s``, radial / along-track / cross-track)
    over its step.  Averaging keeps the low-frequency intensity ``tau^2 L sqrt(2 pi)`` of
    the kernel, which is what moves the trajectory; point samples held over a step longer
    than ``L`` would give ``tau^2 h`` instead (too little noise for h < 2.5 L, too much
    above).

    The process is sampled exactly (circulant embedding) on a uniform grid of spacing at
    most a third of the shortest kernel length covering the arc, whatever the steps are
    (measurement times and thrust switches make them uneven), and each step's average is
    the difference of the path's cumulative trapezoid integral at the step's ends.

    Member ``i`` of draw ``stream`` comes from its own generator
    (:meth:`inference.noise.sampling.ProcessNoise.members`), so a run is reproducible
    whatever the chunk size.

    Args:
        fm: the forward model (``noise_times_s()``, ``step_lengths_s``).
        scenario: supplies the kernel.
        seed: base seed of the noise streams.
        substeps: fine-grid points per shortest kernel length / 3 (default 1).
    """

    def __init__(self, fm, scenario: Scenario, seed: int, substeps: int | None = None):
        from inference.noise.kernels import scenario_kernels
        from inference.noise.sampling import ProcessNoise

        s = scenario.inference
        t0 = np.asarray(fm.noise_times_s(), dtype=float)
        h = np.asarray(getattr(fm, "step_lengths_s", np.diff(np.append(t0, t0[-1]))), dtype=float)
        self.substeps = 1 if substeps is None else _check_int(substeps, "substeps", 1)
        t_end = float(t0[-1] + h[-1]) if t0.size else 0.0
        dt = min(s.gp_length_s) / 3.0 / self.substeps
        n = max(2, int(math.ceil(t_end / dt - 1e-9)) + 1)
        self.grid_s = np.linspace(0.0, max(t_end, dt), n)
        self.dt_s = float(self.grid_s[1] - self.grid_s[0])
        self.n_steps = t0.size
        self.seed = int(seed)
        self._gp = ProcessNoise(self.grid_s, scenario_kernels(scenario), dtype=np.float64)
        self._h = h

        def locate(t):
            x = np.clip(t / self.dt_s, 0.0, n - 1.0)
            i = np.minimum(np.floor(x).astype(int), n - 2)
            return i, x - i

        self._a = locate(t0)
        self._b = locate(t0 + h)

    def members(self, indices, stream: int = 0, scale: float = 1.0) -> np.ndarray:
        """``(len(indices), K, 3)`` RSW um/s^2 for the given members of draw ``stream``."""
        seed = int(np.random.SeedSequence([self.seed, int(stream)]).generate_state(1)[0])
        z = self._gp.members(seed, indices)                     # (N, n, 3) on the fine grid
        C = np.zeros_like(z)
        C[:, 1:] = np.cumsum(0.5 * (z[:, 1:] + z[:, :-1]), axis=1) * self.dt_s

        def at(loc):
            i, w = loc
            return C[:, i] * (1.0 - w)[None, :, None] + C[:, i + 1] * w[None, :, None]

        avg = (at(self._b) - at(self._a)) / self._h[None, :, None]
        return avg * scale if scale != 1.0 else avg


def _propagate_ensemble(fm, Psi, chunk, noise: "StepNoise | None", progress, desc, stream: int = 0,
                        noise_scale: float = 1.0):
    """Predictions ``f(Psi_i; n_i)`` in Eq. 3 order, ``(N, 3m)``, propagated in chunks
    (each member with its own process-noise path of draw ``stream``)."""
    N = Psi.shape[0]
    m = np.asarray(fm.measurement_times_s).size
    F = np.empty((N, 3 * m))
    bar = _progress(N, progress, desc)
    try:
        for a in range(0, N, chunk):
            b = min(N, a + chunk)
            nz = None if noise is None else noise.members(range(a, b), stream, noise_scale)
            P = np.asarray(fm.propagate(Psi[a:b], nz), dtype=float)
            if P.shape != (b - a, m, 3):
                raise RuntimeError(f"forward model returned shape {P.shape}, expected {(b - a, m, 3)}")
            F[a:b] = measurement_vector(P)
            bar.update(b - a)
    finally:
        bar.close()
    if not np.all(np.isfinite(F)):
        bad = int(np.nonzero(~np.all(np.isfinite(F), axis=1))[0][0])
        raise RuntimeError(f"forward model produced non-finite positions for member {bad}: {Psi[bad]}")
    return F


def _make_forward(scenario: Scenario, times_s, degree, step_s, compiled, threads: int | None = None):
    from inference.dynamics.propagator import ForwardModel

    kw = {} if threads is None else {"threads": threads}
    return ForwardModel(scenario, times_s, degree=degree, step_s=step_s, compiled=compiled, **kw)


def infer(scenario, measurements, ensemble_size: int | None = None, seed: int | None = None,
          method: str = "ensemble", progress: bool = True, *, degree: int | None = None,
          step_s: float | None = None, chunk_size: int | None = None, compiled: bool = True,
          gain: str = "svd", forward=None, residuals: bool = True, iterations: int = 4,
          threads: int | None = None) -> Posterior:
    """Infer the parameters of seed 000 Eq. 4 from position measurements with the
    ensemble Kalman update (Algorithm 1 of seed 000).

    Args:
        scenario: :class:`oed.scenario.Scenario` or a name/path for ``load_scenario``.
        measurements: object with ``times_s`` (m,) s since the epoch and ``positions_m``
            (m, 3) GCRF m (:func:`oed.measurements.read_measurements`, or a
            ``TruthResult.measurements()``).
        ensemble_size: members N (default ``scenario.inference.ensemble_size``, 2500).
        seed: non-negative seed (default ``scenario.inference.seed``).
        method: ``"linearized"``/``"batch"``: :func:`inference.estimation.linearized.linearized`
            (Gauss-Newton with the GP modelling error in the measurement covariance, or
            the classical batch least squares without it); ``"ensemble"``: the single
            ensemble Kalman update of seed 000
            (Algorithm 1); ``"es-mda"``: the ensemble smoother with multiple data
            assimilation (Emerick & Reynolds 2013), ``iterations`` updates of the same
            form with measurement and process noise inflated by ``alpha = iterations``
            and a re-propagation before each, which copes better with the
            nonlinearity of long arcs (costs ``iterations`` propagations).
        progress: show a tqdm bar during the propagation.
        degree, step_s: gravity degree and largest RK4 step (s) of the forward model
            (default the scenario's ``inference.dynamics.gravity_degree`` / ``inference.step_s``).
        chunk_size: members per propagation batch (default ``inference.chunk_size``).
        compiled: passed to :class:`inference.dynamics.propagator.ForwardModel`.
        gain: ``"svd"`` (default: the gain with the known measurement-noise covariance,
            ``Sigma_lambda = C_f + sigma^2 I``, which removes the sampling error of the
            perturbations from the gain; measured on seed000-example: the posterior sigma of
            a 2500-member ensemble is then within 1 % of a 10000-member one, against 2-4 %
            low with the sample covariance), ``"cholesky"`` (Algorithm 1 as written) or
            ``"auto"`` (:func:`inference.estimation.enkf.kalman_gain`).
        forward: a ready :class:`ForwardModel` for these times (reuse across runs).
        residuals: also propagate the posterior-mean parameters (no process noise) and
            report measured-minus-model residuals in RSW.
        iterations: ES-MDA updates (``method="es-mda"`` only), >= 1.
        threads: threads of the ensemble propagation (default the forward model's, 2);
            parallel studies give each worker its share of the cores.

    Returns:
        :class:`inference.estimation.posterior.Posterior`.
    """
    t_start = time.perf_counter()
    scenario = load_scenario(scenario)
    s = scenario.inference
    N = _check_int(s.ensemble_size if ensemble_size is None else ensemble_size, "ensemble size", 2)
    seed = _check_int(s.seed if seed is None else seed, "seed", 0)
    chunk = _check_int(s.chunk_size if chunk_size is None else chunk_size, "chunk size", 1)
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if method in ("linearized", "batch"):
        from inference.estimation.linearized import linearized

        return linearized(scenario, measurements, modelling_error=(method == "linearized"), degree=degree,
                          step_s=step_s, seed=seed)
    iterations = _check_int(iterations, "iterations", 1)
    times = np.asarray(measurements.times_s, dtype=float).reshape(-1)
    pos = np.asarray(measurements.positions_m, dtype=float)
    check_measurements(scenario, times, pos, getattr(measurements, "source", "measurements"))
    sigma = float(scenario.measurements.sigma_m)
    m = times.size
    d = 3 * m
    observed = measurement_vector(pos)

    timings = {}
    t0 = time.perf_counter()
    step_s = s.step_s if step_s is None else step_s
    fm = forward if forward is not None else _make_forward(scenario, times, degree, step_s, compiled, threads)
    if not np.allclose(np.asarray(getattr(fm, "measurement_times_s", times)), times):
        raise ValueError("forward: the forward model was built for other measurement times")
    timings["forward_model_s"] = time.perf_counter() - t0

    ss = np.random.SeedSequence(seed)
    ss_prior, ss_noise, ss_meas = ss.spawn(3)
    rng_prior, rng_meas = np.random.default_rng(ss_prior), np.random.default_rng(ss_meas)
    noise = StepNoise(fm, scenario, int(ss_noise.generate_state(1)[0])) if s.process_noise else None
    t0 = time.perf_counter()
    spec = prior_spec(scenario, times, pos, names=list(fm.parameter_names))
    Psi = spec.sample(N, rng_prior)
    timings["prior_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    F = _propagate_ensemble(fm, Psi, chunk, noise, progress, f"propagating {scenario.name}")
    timings["propagation_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    Lam = enku.perturb(F, sigma, rng_meas)
    # the consistency diagnostic is of the prior predictive (first propagation)
    nis, nis_note = None, None if N > d + 2 else f"NIS needs more than d + 2 = {d + 2} members"
    if N > d + 2:
        try:
            nis = enku.nis(Lam, observed)
        except ValueError as exc:  # a diagnostic must not stop the inference: say why it is missing
            nis_note = str(exc)
    if method == "ensemble":
        post = enku.enkf_update(Psi, Lam, observed, noise_sigma_m=sigma, predicted=F, method=gain)
    timings["update_s"] = time.perf_counter() - t0
    if method == "es-mda":
        # Emerick & Reynolds (2013): n_a updates with the measurement noise and the process
        # noise inflated by alpha = n_a (sum of 1/alpha = 1), re-propagating in between
        alpha = float(iterations)
        post = Psi
        for it in range(iterations):
            t0 = time.perf_counter()
            if it > 0 or (alpha != 1.0 and noise is not None):
                F = _propagate_ensemble(fm, post, chunk, noise, progress, f"ES-MDA {it + 1}/{iterations}",
                                        stream=it + 1, noise_scale=math.sqrt(alpha))
            timings[f"propagation_{it + 1}_s"] = time.perf_counter() - t0
            s_inf = sigma * math.sqrt(alpha)
            Lam_i = enku.perturb(F, s_inf, rng_meas)
            post = enku.enkf_update(post, Lam_i, observed, noise_sigma_m=s_inf, predicted=F, method=gain)
    summary = enku.summarize(post)

    fit, resid = {}, {}
    if residuals:
        t0 = time.perf_counter()
        fit, resid = _residuals(fm, summary.mean, times, pos, sigma)
        timings["residuals_s"] = time.perf_counter() - t0

    prior = spec.to_dict()
    prior_summary = enku.summarize(Psi)
    prior["ensemble_mean"] = prior_summary.mean
    prior["ensemble_sigma"] = prior_summary.sigma
    wall = time.perf_counter() - t_start
    return Posterior(
        scenario_name=scenario.name,
        parameters=list(fm.parameter_names),
        ensemble=post,
        summary=summary,
        nis=nis,
        seed=seed,
        method=method,
        wall_time_s=wall,
        measurement_count=m,
        prior=prior,
        timings_s=timings,
        fit=fit,
        residuals=resid,
        extra={
            "gain": gain,
            **({"iterations": iterations} if method == "es-mda" else {}),
            "chunk_size": chunk,
            "gravity_degree": getattr(fm, "degree", degree),
            "step_s": getattr(fm, "step_max_s", getattr(fm, "step_s", step_s)),
            "process_noise": bool(s.process_noise),
            "noise_sigma_m": sigma,
            "measurement_source": str(getattr(measurements, "source", "")),
            **({"nis_unavailable": nis_note} if nis_note else {}),
        },
    )


def _trajectory_states(fm, psi_row) -> np.ndarray:
    """Positions and velocities (m, 6) at the measurement times of the noise-free
    trajectory of ``psi_row``, whatever form ``ForwardModel.trajectory`` returns."""
    tr = fm.trajectory(np.asarray(psi_row, dtype=float))
    if isinstance(tr, dict):
        if "states" in tr:
            return np.asarray(tr["states"], dtype=float)
        return np.hstack([np.asarray(tr["positions_m"]), np.asarray(tr["velocities_m_s"])])
    for attr in ("states", "measurement_states"):
        if hasattr(tr, attr):
            return np.asarray(getattr(tr, attr), dtype=float)
    arr = np.asarray(tr, dtype=float)
    return arr


def _residuals(fm, psi_mean, times, pos, sigma):
    st = _trajectory_states(fm, psi_mean)
    if st.shape[0] != times.size:  # a full-grid trajectory: pick the measurement nodes
        grid = getattr(fm, "grid", None)
        if grid is not None and hasattr(grid, "measurement_index"):
            st = st[np.asarray(grid.measurement_index, dtype=int)]
        elif hasattr(fm, "grid_s"):
            g = np.asarray(fm.grid_s)
            st = st[np.searchsorted(g, times - 1e-6)]
        if st.shape[0] != times.size:
            raise RuntimeError(f"trajectory returned {st.shape[0]} states for {times.size} measurement times")
    from oed.frames import inertial_to_rsw

    model_pos = st[:, :3]
    res = pos - model_pos
    res_rsw = inertial_to_rsw(model_pos, st[:, 3:6], res) if st.shape[1] >= 6 else None
    chi2 = float(np.sum((res / sigma) ** 2))
    fit = {
        "residual_rms_m": float(np.sqrt(np.mean(res**2))),
        "chi2": chi2,
        "chi2_per_measurement": chi2 / res.size,
        "measurement_components": int(res.size),
    }
    if res_rsw is not None:
        fit["residual_rms_rsw_m"] = np.sqrt(np.mean(res_rsw**2, axis=0))
        fit["residual_max_abs_rsw_m"] = np.max(np.abs(res_rsw), axis=0)
    resid = {"times_s": times, "residual_m": res}
    if res_rsw is not None:
        resid["residual_rsw_m"] = res_rsw
    return fit, resid


# --------------------------------------------------------------------------------------
# command handler
# --------------------------------------------------------------------------------------
