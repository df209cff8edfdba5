"""Sampling of the modelling-error process n(t) of Eqs. 9-10 of seed 000 on fixed times.

Each axis (radial, along-track, cross-track) is an independent zero-mean stationary
Gaussian process whose covariance is an :class:`inference.noise.kernels.AxisKernel`
(seed 000 Eq. 10's EQ kernel, or the deq kernel, plus floor and band terms).  Samples are
rotated to the inertial frame by the dynamics (not here).

Sampling is exact in distribution on a uniform grid by circulant embedding (Dietrich &
Newsam 1997): the kernel is truncated at 13 lengths (eta / tau^2 < 1e-36 there), embedded
in a circulant of size M >= m + 13 L / dt, whose eigenvalues come from one FFT; one
complex FFT of sqrt(lambda / M) (z1 + i z2) then yields two independent sample paths (real
and imaginary parts).  Cost O(M log M) per pair of paths, memory O(M) per path, generated
in chunks; the 2500 x 11521 x 3 float32 draw for a 16 h arc at 5 s (345 MB) takes 2-3 s on
2 cores.  For ensembles that must not hold every path, :meth:`ProcessNoise.members`
draws member i from its own stream ``default_rng([seed, i])`` and colours it as
C^(1/2) w = irfft(sqrt(lambda) rfft(w)) (also exact), batched over the requested members.
Times on a lattice of their smallest gap (a uniform grid with points missing) use the
same embedding on the full grid; other non-uniform times fall back to a Cholesky factor of
the kernel matrix with jitter (up to a few thousand times).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft
import scipy.linalg

from inference.noise.kernels import TRUNCATION_LENGTHS, AxisKernel, axis_kernels

__all__ = ["ProcessNoise", "sample_process_noise", "process_noise_members", "sample_autocovariance"]

UNIFORM_RTOL = 1e-9
CHOLESKY_MAX_TIMES = 6000
CHOLESKY_JITTER = 1e-10  # relative to k(0)
LATTICE_MAX_POINTS = 2_000_000


@dataclass
class _AxisFactor:
    """How to colour white noise for one axis on the given times."""

    kind: str  # "zero" | "circulant" | "cholesky"
    sqrt_eig: np.ndarray | None = None  # circulant: sqrt(lambda / M), length M
    chol: np.ndarray | None = None  # cholesky: lower factor (m, m)


class ProcessNoise:
    """Sampler of the three-axis process noise on fixed times (Eqs. 9-10 of seed 000).

    Args:
        times_s: (m,) sample times, s; uniform spacing (or a subset of a uniform lattice)
            uses circulant embedding (exact, fast), anything else a Cholesky factor (m up
            to ~6000).
        kernels: the three :class:`inference.noise.kernels.AxisKernel` (radial,
            along-track, cross-track), e.g. from
            :func:`inference.noise.kernels.scenario_kernels`.
        dtype: dtype of the returned samples (default float32: 2500 x 11521 x 3 is 345 MB).

    Example:
        >>> from inference.noise.kernels import axis_kernels
        >>> kernels = axis_kernels((6.78, 4.763, 4.788), (26.8, 20.7, 42.4))
        >>> pn = ProcessNoise(np.arange(0, 3600.0, 5.0), kernels)
        >>> pn.sample(10, np.random.default_rng(0)).shape
        (10, 720, 3)
    """

    def __init__(self, times_s, kernels, *, dtype=np.float32):
        t = np.asarray(times_s, dtype=float).reshape(-1)
        if t.size == 0:
            raise ValueError("times_s: no times")
        if not np.all(np.isfinite(t)):
            raise ValueError("times_s: non-finite time")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise ValueError("times_s: times must be strictly increasing")
        kernels = tuple(kernels)
        if len(kernels) != 3 or not all(isinstance(k, AxisKernel) for k in kernels):
            raise ValueError(f"kernels: expected three AxisKernel (radial, along-track, cross-track), got {kernels!r}")
        self.times_s = t
        self.kernels = kernels
        self.dtype = np.dtype(dtype)
        m = t.size
        gaps = np.diff(t)
        self.uniform = m < 2 or bool(np.allclose(gaps, gaps[0], rtol=UNIFORM_RTOL, atol=0.0))
        self.dt_s = float(gaps.mean()) if m > 1 else 1.0
        # circulant embedding on a uniform grid of n_grid points; the requested times are
        # grid points ``index`` (all of them when uniform, a subset when the times lie on a
        # lattice of their smallest gap, e.g. a uniform grid with a few points missing)
        self._grid_n = m
        self._index = np.arange(m)
        if not self.uniform:
            d = float(gaps.min())
            k = (t - t[0]) / d
            kr = np.round(k)
            if np.allclose(k, kr, rtol=0.0, atol=1e-6) and kr[-1] + 1 <= LATTICE_MAX_POINTS:
                self.uniform, self.dt_s = True, d
                self._grid_n = int(kr[-1]) + 1
                self._index = kr.astype(int)
        self._M = 0
        if self.uniform:
            n_g = self._grid_n
            c = [self._cutoff(k) for k in range(3)]
            self._M = scipy.fft.next_fast_len(max(n_g + max(c), 2 * max(c) + 1))
        self._factors = [self._factor(k) for k in range(3)]
        self.embedding_size = max((f.sqrt_eig.size for f in self._factors if f.kind == "circulant"), default=0)

    # -- set-up ---------------------------------------------------------------------

    def _cutoff(self, k: int) -> int:
        """Lags (grid points) of axis k's kernel kept in the circulant embedding: 13 lengths.
        Without bands it is capped at the grid (the short kernel has decayed long before);
        a band's length may exceed the arc, and its kernel is embedded whole so that the
        circulant is the periodised kernel, positive definite."""
        ker = self.kernels[k]
        c = int(math.ceil(TRUNCATION_LENGTHS * ker.reach_s / self.dt_s))
        return c if ker.bands else min(self._grid_n - 1, c)

    def _factor(self, k: int) -> _AxisFactor:
        ker = self.kernels[k]
        m = self.times_s.size
        if ker.is_zero:
            return _AxisFactor("zero")
        if self.uniform:
            c = self._cutoff(k)
            M = self._M
            lags = np.arange(M, dtype=float)
            lags = np.minimum(lags, M - lags) * self.dt_s
            row = ker.value(lags)
            row[np.minimum(np.arange(M), M - np.arange(M)) > c] = 0.0
            eig = scipy.fft.fft(row).real
            # negative eigenvalues are round-off (~1e-16 tau^2 M): clip
            if eig.min() < -1e-8 * eig.max():  # pragma: no cover - would mean a bad embedding
                raise RuntimeError(f"circulant embedding not positive: min eigenvalue {eig.min():.3g}")
            return _AxisFactor("circulant", sqrt_eig=np.sqrt(np.clip(eig, 0.0, None) / M))
        if m > CHOLESKY_MAX_TIMES:
            raise ValueError(
                f"times_s: {m} non-uniform times; the Cholesky fallback handles up to {CHOLESKY_MAX_TIMES}. "
                "Sample on a uniform grid (circulant embedding) instead."
            )
        K = ker.value(self.times_s[:, None] - self.times_s[None, :])
        K[np.diag_indices(m)] += CHOLESKY_JITTER * ker.variance_um2_s4
        return _AxisFactor("cholesky", chol=scipy.linalg.cholesky(K, lower=True))

    # -- sampling ---------------------------------------------------------------------

    def _colour(self, k: int, white: np.ndarray, out: np.ndarray) -> None:
        """Colour white noise for axis k into ``out`` (n, m).

        ``white``: circulant: (ceil(n/2), 2, M) standard normals; cholesky: (n, m).
        """
        f = self._factors[k]
        n, m = out.shape
        if f.kind == "zero":
            out[...] = 0.0
        elif f.kind == "circulant":
            M = f.sqrt_eig.size
            z = np.empty(white.shape[:1] + (M,), dtype=np.complex64 if white.dtype == np.float32 else complex)
            z.real = white[:, 0]
            z.imag = white[:, 1]
            z *= f.sqrt_eig.astype(z.real.dtype)
            y = scipy.fft.fft(z, axis=-1, workers=-1, overwrite_x=True)
            y = y[:, :m] if self._grid_n == m else y[:, self._index]
            half = (n + 1) // 2
            out[:half] = y.real[:half]
            out[half:] = y.imag[: n - half]
        else:
            out[...] = white @ f.chol.T

    def _white_shape(self, k: int, n: int) -> tuple[int, ...]:
        f = self._factors[k]
        if f.kind == "circulant":
            return ((n + 1) // 2, 2, f.sqrt_eig.size)
        return (n, self.times_s.size)

    def sample(self, n_samples: int, rng: np.random.Generator, *, chunk: int = 64) -> np.ndarray:
        """Draw ``n_samples`` independent three-axis paths from one generator.

        Args:
            n_samples: number of paths.
            rng: ``numpy.random.Generator``.
            chunk: paths coloured per FFT batch (bounds the temporary memory).

        Returns:
            (n_samples, m, 3) in um/s^2 (radial, along-track, cross-track), ``self.dtype``.
        """
        n_samples = int(n_samples)
        if n_samples < 0:
            raise ValueError(f"n_samples: expected >= 0, got {n_samples}")
        m = self.times_s.size
        out = np.empty((n_samples, m, 3), dtype=self.dtype)
        single = self.dtype == np.float32
        wdtype = np.float32 if single else np.float64
        buf = np.empty((min(chunk, max(n_samples, 1)), m), dtype=wdtype)
        for start in range(0, n_samples, chunk):
            n = min(chunk, n_samples - start)
            for k in range(3):
                white = rng.standard_normal(self._white_shape(k, n), dtype=wdtype)
                self._colour(k, white, buf[:n])
                out[start : start + n, :, k] = buf[:n]
        return out

    def members(self, seed: int, indices, *, chunk: int = 128) -> np.ndarray:
        """Paths for ensemble members ``indices``, each from its own stream
        ``numpy.random.default_rng([seed, index])``: member i's path is the same whichever
        batch it is drawn in (generate on demand, never hold the whole ensemble).

        Args:
            seed: base seed.
            indices: member indices (ints >= 0).
            chunk: members coloured per FFT batch (bounds the temporary memory).

        Returns:
            (len(indices), m, 3) in um/s^2, ``self.dtype``.
        """
        idx = [int(i) for i in np.atleast_1d(indices)]
        m = self.times_s.size
        out = np.empty((len(idx), m, 3), dtype=self.dtype)
        if not idx:
            return out
        # one stream per member (M normals per axis); the colouring, the heavy part, is
        # batched over members: y = C^(1/2) w = irfft(sqrt(lambda) rfft(w)), exact since
        # C^(1/2) C^(1/2) = C for the symmetric circulant C
        wdtype = np.float32 if self.dtype == np.float32 else np.float64
        M = max(self._M, 1)
        for start in range(0, len(idx), chunk):
            part = idx[start : start + chunk]
            w = np.empty((len(part), 3, M if self.uniform else m), dtype=wdtype)
            for j, i in enumerate(part):
                if i < 0:
                    raise ValueError(f"indices: member indices must be >= 0, got {i}")
                np.random.default_rng([int(seed), i]).standard_normal(dtype=wdtype, out=w[j])
            block = out[start : start + len(part)]
            for k in range(3):
                f = self._factors[k]
                if f.kind == "zero":
                    block[:, :, k] = 0.0
                elif f.kind == "circulant":
                    root = (f.sqrt_eig[: M // 2 + 1] * math.sqrt(M)).astype(wdtype)
                    spec = scipy.fft.rfft(w[:, k], axis=-1, workers=-1)
                    spec *= root
                    y = scipy.fft.irfft(spec, n=M, axis=-1, workers=-1)
                    block[:, :, k] = y[:, :m] if self._grid_n == m else y[:, self._index]
                else:
                    block[:, :, k] = w[:, k] @ f.chol.T.astype(wdtype)
        return out

    def member(self, seed: int, index: int) -> np.ndarray:
        """(m, 3) path of one member (see :meth:`members`), um/s^2."""
        return self.members(seed, [index])[0]


def sample_process_noise(
    times_s, scale_um_s2, length_s, n_samples: int, rng: np.random.Generator | int | None = None, *, dtype=np.float32
) -> np.ndarray:
    """Sample the modelling-error process n(t) with seed 000's EQ kernels (Eqs. 9-10) at ``times_s``.

    Args:
        times_s: (m,) times, s (uniform spacing: exact circulant embedding via FFT;
            otherwise Cholesky with jitter for up to ~6000 times).
        scale_um_s2: tau per axis (radial, along-track, cross-track), um/s^2 (one value: all three).
        length_s: L per axis, s.
        n_samples: number of independent paths.
        rng: ``numpy.random.Generator`` or a seed.
        dtype: output dtype (float32 default).

    Returns:
        (n_samples, m, 3) in um/s^2.

    Example:
        >>> x = sample_process_noise(np.arange(0, 57601, 5.0), (6.78, 4.763, 4.788),
        ...                          (26.8, 20.7, 42.4), 2500, np.random.default_rng(0))  # doctest: +SKIP
        >>> x.shape, x.dtype  # doctest: +SKIP
        ((2500, 11521, 3), dtype('float32'))
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    return ProcessNoise(times_s, axis_kernels(scale_um_s2, length_s), dtype=dtype).sample(n_samples, rng)


def process_noise_members(times_s, scale_um_s2, length_s, seed: int, indices, *, dtype=np.float32) -> np.ndarray:
    """Per-member reproducible paths with EQ kernels, see :meth:`ProcessNoise.members`; (k, m, 3) um/s^2."""
    return ProcessNoise(times_s, axis_kernels(scale_um_s2, length_s), dtype=dtype).members(seed, indices)


def sample_autocovariance(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Sample autocovariance of zero-mean stationary paths, pooled over paths and time (the
    check of sampled paths against their kernel; no mean is removed and lag j averages its
    m - j products, unlike :func:`inference.noise.calibration.autocorrelation` of one
    measured series).

    Args:
        x: (n, m) paths (or (m,) one path).
        max_lag: largest lag in samples.

    Returns:
        (max_lag + 1,) c[j] = mean over paths and t of x(t) x(t + j).
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    m = x.shape[1]
    return np.array([np.mean(x[:, : m - j] * x[:, j:]) for j in range(max_lag + 1)])
