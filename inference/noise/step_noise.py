"""Process noise of seed 000 Section 5 (Eq. 10) averaged over the integration steps of a
forward model, one reproducible path per ensemble member.

With ``inference.error_series`` (the empirical covariance, :mod:`inference.noise.empirical`)
member i's step averages are ``F xi_i`` directly, ``xi_i`` standard normal from its own stream.

A forward model holds the noise constant over each step ``[t_k, t_k + h_k)``, so each value
is the step average of the Gaussian process (Eq. 10; scales and lengths
``inference.gp_scale_um_s2`` / ``gp_length_s``, radial / along-track / cross-track):

    n_k = (1 / h_k) * integral_{t_k}^{t_k + h_k} n(t) dt.

Averaging keeps the low-frequency intensity ``tau^2 L sqrt(2 pi)`` of the kernel, which is
what moves the trajectory; point samples held over a step longer than ``L`` would give
``tau^2 h`` instead (too little noise for h < 2.5 L, too much above).

The process is sampled exactly (circulant embedding, :class:`inference.noise.sampling.ProcessNoise`)
on a uniform grid of spacing at most a third of the shortest kernel length covering the arc,
whatever the steps are (measurement times and thrust switches make them uneven), and each
step's average is the difference of the path's cumulative trapezoid integral at the step's
ends.  Its covariance is :func:`inference.noise.kernels.step_average_covariance`.
"""

from __future__ import annotations

import math

import numpy as np

from inference.noise.empirical import covariance_factor, scenario_covariance
from inference.noise.kernels import scenario_kernels
from inference.noise.sampling import ProcessNoise
from oed.scenario import Scenario

__all__ = ["StepNoise"]


class StepNoise:
    """Step-averaged process noise (seed 000 Eq. 10) on a forward model's steps.

    Member ``i`` of draw ``stream`` comes from its own generator
    (:meth:`inference.noise.sampling.ProcessNoise.members`), so a run is reproducible
    whatever the chunk size.

    Args:
        starts_s: ``(K,)`` start time of each step, s since the epoch (a forward model's
            ``noise_times_s()``).
        lengths_s: ``(K,)`` length of each step, s (``step_lengths_s``).
        scenario: supplies the kernel (``scenario.inference``) and the orbit (band frequencies).
        seed: base seed of the noise streams (non-negative integer).

    Example:
        >>> import numpy as np
        >>> from oed.scenario import load_scenario
        >>> starts = np.arange(0.0, 3600.0, 60.0)                      # one hour of 60 s steps
        >>> noise = StepNoise(starts, np.full(60, 60.0), load_scenario("seed000-example"), seed=7)
        >>> noise.members(range(2)).shape                                # members x steps x RSW
        (2, 60, 3)
    """

    def __init__(self, starts_s, lengths_s, scenario: Scenario, seed: int):
        s = scenario.inference
        t0 = np.asarray(starts_s, dtype=float).reshape(-1)
        h = np.asarray(lengths_s, dtype=float).reshape(-1)
        if h.shape != t0.shape:
            raise ValueError(f"lengths_s: expected one length per step ({t0.size}), got {h.size}")
        if t0.size == 0 or not np.all(h > 0):
            raise ValueError("lengths_s: expected at least one step and positive step lengths in s")
        t_end = float(t0[-1] + h[-1])
        self.seed = int(seed)
        self.n_steps = t0.size
        self._h = h
        S = scenario_covariance(scenario, np.append(t0, t_end))
        self._factor = None if S is None else covariance_factor(S)
        if self._factor is not None:  # the empirical covariance: no process on a fine grid
            return
        dt = min(s.gp_length_s) / 3.0
        n = max(2, int(math.ceil(t_end / dt - 1e-9)) + 1)
        self.grid_s = np.linspace(0.0, max(t_end, dt), n)
        self.dt_s = float(self.grid_s[1] - self.grid_s[0])
        self._gp = ProcessNoise(self.grid_s, scenario_kernels(scenario), dtype=np.float64)

        def locate(t):
            x = np.clip(t / self.dt_s, 0.0, n - 1.0)
            i = np.minimum(np.floor(x).astype(int), n - 2)
            return i, x - i

        self._a = locate(t0)
        self._b = locate(t0 + h)

    def members(self, indices, stream: int = 0, scale: float = 1.0) -> np.ndarray:
        """Step averages for some members of one draw.

        Args:
            indices: member indices (iterable of non-negative integers).
            stream: index of the draw (ES-MDA re-draws the noise for every update).
            scale: factor applied to the noise (ES-MDA inflation ``sqrt(alpha)``).

        Returns:
            ``(len(indices), K, 3)`` RSW noise, um/s^2.
        """
        seed = int(np.random.SeedSequence([self.seed, int(stream)]).generate_state(1)[0])
        if self._factor is not None:  # F xi, xi standard normal from the member's own stream
            idx = [int(i) for i in np.atleast_1d(indices)]
            if any(i < 0 for i in idx):
                raise ValueError(f"indices: member indices must be >= 0, got {min(idx)}")
            xi = np.stack([np.random.default_rng([seed, i]).standard_normal(self._factor.shape[1]) for i in idx]) \
                if idx else np.zeros((0, self._factor.shape[1]))
            avg = (xi @ self._factor.T).reshape(len(idx), self.n_steps, 3)
            return avg * scale if scale != 1.0 else avg
        z = self._gp.members(seed, indices)                     # (N, n, 3) on the fine grid
        C = np.zeros_like(z)
        C[:, 1:] = np.cumsum(0.5 * (z[:, 1:] + z[:, :-1]), axis=1) * self.dt_s

        def at(loc):
            i, w = loc
            return C[:, i] * (1.0 - w)[None, :, None] + C[:, i + 1] * w[None, :, None]

        avg = (at(self._b) - at(self._a)) / self._h[None, :, None]
        return avg * scale if scale != 1.0 else avg
