"""Gaussian-process modelling error n(t) of Eq. 9 of seed 000.

Seed 000, Section 5: the acceleration error of the truncated gravity field is represented,
per axis of the local frame (radial, along-track, cross-track), by a zero-mean stationary
Gaussian process with the exponentiated-quadratic kernel of Eq. 10,

    eta(dt) = tau^2 exp(-0.5 (dt / L)^2),

with scale tau (um/s^2) and length L (s) per axis (seed 000 Table 3: 6.780/26.8 s,
4.763/20.7 s, 4.788/42.4 s; ``scenario.inference.gp_scale_um_s2`` / ``gp_length_s``).  The
three axes are independent.  Samples are rotated to the inertial frame by the dynamics
(not here).

Sampling is exact in distribution on a uniform grid by circulant embedding (Dietrich &
Newsam 1997): the kernel is truncated at 13 L (eta / tau^2 < 1e-36 there), embedded in a
circulant of size M >= m + 13 L / dt, whose eigenvalues come from one FFT; one complex FFT
of sqrt(lambda / M) (z1 + i z2) then yields two independent sample paths (real and
imaginary parts).  Cost O(M log M) per pair of paths, memory O(M) per path, generated in
chunks; the 2500 x 11521 x 3 float32 draw for a 16 h arc at 5 s (345 MB) takes 2-3 s on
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
from scipy.special import erf

__all__ = [
    "eq_kernel",
    "band_kernel",
    "Band",
    "kernel",
    "KERNELS",
    "ProcessNoise",
    "sample_process_noise",
    "process_noise_members",
    "sample_autocovariance",
]

TRUNCATION_LENGTHS = 13.0  # exp(-0.5 * 13^2) = 2e-37
UNIFORM_RTOL = 1e-9
CHOLESKY_MAX_TIMES = 6000
CHOLESKY_JITTER = 1e-10  # relative to tau^2
LATTICE_MAX_POINTS = 2_000_000


def eq_kernel(dt_s, scale_um_s2: float, length_s: float) -> np.ndarray:
    """Exponentiated-quadratic kernel, Eq. 10 of seed 000.

    Args:
        dt_s: lag(s), s.
        scale_um_s2: tau, um/s^2.
        length_s: L, s.

    Returns:
        eta(dt) = tau^2 exp(-0.5 (dt/L)^2), (um/s^2)^2, shaped like ``dt_s``.
    """
    dt = np.asarray(dt_s, dtype=float)
    return scale_um_s2**2 * np.exp(-0.5 * (dt / length_s) ** 2)


KERNELS = ("eq", "deq")
"""Kernel shapes per axis: ``"eq"``, the exponentiated quadratic of seed 000 Eq. 10, and
``"deq"``, the kernel of the time derivative of an EQ process,
``tau^2 (1 - (dt/L)^2) exp(-0.5 (dt/L)^2)``, whose spectral density vanishes at zero
frequency.  The along-track gravity-truncation error is such a process: along the orbit
a_s = dU/ds = (1/v) dU/dt, so its power near the orbital frequencies, which is what moves
the trajectory, is 60-250x below the EQ fit's (measured on seed000-example, degree 30
vs 70), while radial and cross-track match the EQ fit within 30 %."""


@dataclass(frozen=True)
class Band:
    """A low-frequency component of the modelling error: ``scale^2 cos(2 pi f dt)
    exp(-0.5 (dt / length)^2)`` (a spectral-mixture term, Wilson & Adams 2013), i.e. a
    Gaussian spectral line at ``frequency_hz`` of width ``1 / (2 pi length)``; with
    ``frequency_hz = 0`` an EQ kernel of long length.

    Seed 000 leaves a kernel that fits the autocorrelation beyond one minute as future
    work (its Section 8); these terms add, per axis, the power the whole model error has
    near 0, 1, 2, ... cycles per revolution (drag varying around the orbit, the Sun's and
    the Moon's tides), which the short kernel of Eq. 10 does not represent
    (:func:`inference.noise.calibration.calibrate_gp` fits them).
    """

    frequency_hz: float
    length_s: float
    scale_um_s2: float

    def __post_init__(self):
        if not (math.isfinite(self.frequency_hz) and self.frequency_hz >= 0):
            raise ValueError(f"band frequency_hz: expected a finite value >= 0, got {self.frequency_hz!r}")
        if not (math.isfinite(self.length_s) and self.length_s > 0):
            raise ValueError(f"band length_s: expected a positive length, got {self.length_s!r}")
        if not (math.isfinite(self.scale_um_s2) and self.scale_um_s2 >= 0):
            raise ValueError(f"band scale_um_s2: expected a finite value >= 0, got {self.scale_um_s2!r}")


def band_kernel(dt_s, band: Band) -> np.ndarray:
    """Covariance of one :class:`Band` at lag(s) ``dt_s``, (um/s^2)^2."""
    dt = np.asarray(dt_s, dtype=float)
    k = band.scale_um_s2**2 * np.exp(-0.5 * (dt / band.length_s) ** 2)
    return k * np.cos(2.0 * math.pi * band.frequency_hz * dt) if band.frequency_hz else k


def kernel(kind: str, dt_s, scale_um_s2: float, length_s: float, floor_um_s2: float = 0.0,
           bands: tuple = ()) -> np.ndarray:
    """Covariance at lag ``dt_s`` of one axis: the ``kind`` kernel (:data:`KERNELS`) plus an
    EQ "floor" component of scale ``floor_um_s2`` and the same length, plus the
    low-frequency :class:`Band` terms ``bands``."""
    if kind not in KERNELS:
        raise ValueError(f"kernel: expected one of {', '.join(KERNELS)}, got {kind!r}")
    dt = np.asarray(dt_s, dtype=float)
    x2 = (dt / length_s) ** 2
    base = np.exp(-0.5 * x2)
    k = scale_um_s2**2 * (base if kind == "eq" else (1.0 - x2) * base)
    if floor_um_s2:
        k = k + floor_um_s2**2 * base
    for b in bands:
        k = k + band_kernel(dt, b)
    return k


def axis_bands(bands, axis: int) -> tuple:
    """The non-zero :class:`Band` terms of one axis from scenario-style band tuples
    ``(frequency_hz, length_s, (scale_r, scale_t, scale_n))``."""
    return tuple(Band(float(f), float(L), float(sc[axis])) for f, L, sc in bands or () if sc[axis])


def _as_axes(values, name: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.repeat(arr, 3)
    if arr.size != 3:
        raise ValueError(f"{name}: expected 3 values (radial, along-track, cross-track) or one, got {arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name}: expected non-negative finite values, got {arr.tolist()}")
    return arr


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
        scale_um_s2: tau per axis (radial, along-track, cross-track), um/s^2; one value is
            used for all three.
        length_s: L per axis, s.
        dtype: dtype of the returned samples (default float32: 2500 x 11521 x 3 is 345 MB).

    Example:
        >>> pn = ProcessNoise(np.arange(0, 3600.0, 5.0), (6.78, 4.763, 4.788), (26.8, 20.7, 42.4))
        >>> pn.sample(10, np.random.default_rng(0)).shape
        (10, 720, 3)
    """

    def __init__(self, times_s, scale_um_s2, length_s, *, dtype=np.float32, kinds=("eq", "eq", "eq"),
                 floor_um_s2=(0.0, 0.0, 0.0), bands=()):
        t = np.asarray(times_s, dtype=float).reshape(-1)
        if t.size == 0:
            raise ValueError("times_s: no times")
        if not np.all(np.isfinite(t)):
            raise ValueError("times_s: non-finite time")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise ValueError("times_s: times must be strictly increasing")
        self.times_s = t
        self.scale_um_s2 = _as_axes(scale_um_s2, "scale_um_s2")
        self.length_s = _as_axes(length_s, "length_s")
        self.kinds = tuple(kinds)
        if len(self.kinds) != 3 or any(k not in KERNELS for k in self.kinds):
            raise ValueError(f"kinds: expected three of {', '.join(KERNELS)}, got {kinds!r}")
        self.floor_um_s2 = _as_axes(floor_um_s2, "floor_um_s2")
        # bands: ``(frequency_hz, length_s, (scale_r, scale_t, scale_n))`` tuples shared by the axes
        self.bands = tuple(axis_bands(bands, k) for k in range(3))
        if np.any(self.length_s <= 0):
            raise ValueError(f"length_s: expected positive lengths, got {self.length_s.tolist()}")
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

    def _reach_s(self, k: int) -> float:
        """Longest kernel length of axis k (the short kernel's or a band's)."""
        return max([float(self.length_s[k])] + [b.length_s for b in self.bands[k]])

    def _cutoff(self, k: int) -> int:
        """Lags (grid points) of axis k's kernel kept in the circulant embedding: 13 lengths.
        Without bands it is capped at the grid (the short kernel has decayed long before);
        a band's length may exceed the arc, and its kernel is embedded whole so that the
        circulant is the periodised kernel, positive definite."""
        c = int(math.ceil(TRUNCATION_LENGTHS * self._reach_s(k) / self.dt_s))
        return c if self.bands[k] else min(self._grid_n - 1, c)

    def _factor(self, k: int) -> _AxisFactor:
        tau, L = self.scale_um_s2[k], self.length_s[k]
        kind, floor = self.kinds[k], self.floor_um_s2[k]
        m = self.times_s.size
        bands = self.bands[k]
        if tau == 0.0 and floor == 0.0 and not bands:
            return _AxisFactor("zero")
        if self.uniform:
            c = self._cutoff(k)
            M = self._M
            lags = np.arange(M, dtype=float)
            lags = np.minimum(lags, M - lags) * self.dt_s
            row = kernel(kind, lags, tau, L, floor, bands)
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
        K = kernel(kind, self.times_s[:, None] - self.times_s[None, :], tau, L, floor, bands)
        K[np.diag_indices(m)] += CHOLESKY_JITTER * (tau**2 + floor**2 + sum(b.scale_um_s2**2 for b in bands))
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
    """Sample the modelling-error process n(t) (Eqs. 9-10 of seed 000) at ``times_s``.

    Args:
        times_s: (m,) times, s (uniform spacing: exact circulant embedding via FFT;
            otherwise Cholesky with jitter for up to ~6000 times).
        scale_um_s2: tau per axis (radial, along-track, cross-track), um/s^2.
        length_s: L per axis, s.
        n_samples: number of independent paths.
        rng: ``numpy.random.Generator`` or a seed.
        dtype: output dtype (float32 default).

    Returns:
        (n_samples, m, 3) in um/s^2.

    Example:
        >>> x = sample_process_noise(np.arange(0, 57601, 5.0), (6.78, 4.763, 4.788),
        ...                          (26.8, 20.7, 42.4), 2500, np.random.default_rng(0))  # doctest: +SKIP
        >>> x.shape, x.dtype
        ((2500, 11521, 3), dtype('float32'))
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    return ProcessNoise(times_s, scale_um_s2, length_s, dtype=dtype).sample(n_samples, rng)


def process_noise_members(times_s, scale_um_s2, length_s, seed: int, indices, *, dtype=np.float32) -> np.ndarray:
    """Per-member reproducible paths, see :meth:`ProcessNoise.members`; (k, m, 3) um/s^2."""
    return ProcessNoise(times_s, scale_um_s2, length_s, dtype=dtype).members(seed, indices)


def sample_autocovariance(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Sample autocovariance of zero-mean stationary paths, pooled over paths and time.

    Args:
        x: (n, m) paths (or (m,) one path).
        max_lag: largest lag in samples.

    Returns:
        (max_lag + 1,) c[j] = mean over paths and t of x(t) x(t + j).
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    m = x.shape[1]
    return np.array([np.mean(x[:, : m - j] * x[:, j:]) for j in range(max_lag + 1)])


def _phi2(x, L):
    """Second antiderivative of exp(-x^2 / 2L^2): L sqrt(pi/2) x erf(x / (L sqrt 2)) + L^2 exp(...)."""
    return L * math.sqrt(math.pi / 2.0) * x * erf(x / (L * math.sqrt(2.0))) + L * L * np.exp(-0.5 * (x / L) ** 2)


def step_average_covariance(starts_s, lengths_s, scale_um_s2: float, length_s: float, *, cutoff: float = 13.0,
                            kind: str = "eq", floor_um_s2: float = 0.0, bands: tuple = ()):
    """Covariance of the averages of a stationary Eq. 10 process over steps (exact).

    ``Cov(nbar_k, nbar_j) = tau^2 / (h_k h_j) int_k int_j exp(-(s - s')^2 / 2L^2) ds ds'``
    ``= tau^2 / (h_k h_j) [Phi2(b_k - a_j) - Phi2(a_k - a_j) - Phi2(b_k - b_j) + Phi2(a_k - b_j)]``
    with ``Phi2'' = exp(-x^2 / 2L^2)`` (:func:`_phi2`); pairs further apart than
    ``cutoff`` L (kernel < 1e-36) are zero.

    Args:
        starts_s: (K,) step starts a_k (s).
        lengths_s: (K,) step lengths h_k (s), > 0.
        scale_um_s2: tau (um/s^2).
        length_s: L (s), > 0.
        bands: low-frequency :class:`inference.noise.kernels.Band` terms of this axis.  A
            band of frequency 0 (a long EQ) is exact as above; for ``f > 0`` the step
            average of ``cos(w dt)`` is exact, ``cos(w (m_k - m_j)) sinc(w h_k / 2)
            sinc(w h_j / 2)`` at the step midpoints m, with the slowly varying envelope
            taken at the midpoints (relative error ~ (h / length)^2 / 12, 1e-5 for 60 s
            steps and a one-orbit length).

    Returns:
        (K, K) covariance in (um/s^2)^2.
    """
    a = np.asarray(starts_s, dtype=float).reshape(-1)
    h = np.asarray(lengths_s, dtype=float).reshape(-1)
    if a.shape != h.shape or np.any(h <= 0):
        raise ValueError("lengths_s: expected one positive length per step start")
    if not (length_s > 0):
        raise ValueError(f"length_s: expected a positive kernel length, got {length_s!r}")
    band_cov = _band_step_covariance(a, h, bands)
    if scale_um_s2 == 0.0 and not floor_um_s2:
        return band_cov
    b = a + h
    ak, aj = a[:, None], a[None, :]
    bk, bj = b[:, None], b[None, :]
    L = float(length_s)
    eq_val = _phi2(bk - aj, L) - _phi2(ak - aj, L) - _phi2(bk - bj, L) + _phi2(ak - bj, L)
    if kind == "eq":
        val = scale_um_s2**2 * eq_val
    elif kind == "deq":
        # k = -tau^2 L^2 phi'': the double integral of phi'' over the two steps is a
        # difference of phi at the four corner lags
        phi = lambda x: np.exp(-0.5 * (x / L) ** 2)  # noqa: E731
        val = scale_um_s2**2 * L * L * (phi(bk - bj) + phi(ak - aj) - phi(bk - aj) - phi(ak - bj))
    else:
        raise ValueError(f"kind: expected 'eq' or 'deq', got {kind!r}")
    if floor_um_s2:
        val = val + floor_um_s2**2 * eq_val
    C = val / (h[:, None] * h[None, :])
    far = np.abs(ak - aj) > cutoff * L + np.maximum(h[:, None], h[None, :])
    C[far] = 0.0
    return 0.5 * (C + C.T) + band_cov


def _band_step_covariance(a: np.ndarray, h: np.ndarray, bands) -> np.ndarray:
    """Covariance of step averages of the :class:`~inference.noise.kernels.Band` terms."""
    C = np.zeros((a.size, a.size))
    mid = a + 0.5 * h
    dm = mid[:, None] - mid[None, :]
    for bd in bands:
        if not bd.scale_um_s2:
            continue
        if bd.frequency_hz == 0.0:
            C += step_average_covariance(a, h, bd.scale_um_s2, bd.length_s)
            continue
        w = 2.0 * math.pi * bd.frequency_hz
        sinc = np.sinc(w * h / (2.0 * math.pi))  # numpy's sinc(x) = sin(pi x) / (pi x)
        C += (bd.scale_um_s2**2 * np.exp(-0.5 * (dm / bd.length_s) ** 2) * np.cos(w * dm)
              * sinc[:, None] * sinc[None, :])
    return C
