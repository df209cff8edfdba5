"""Covariance kernels of the Gaussian-process modelling error n(t) of Eq. 9 of seed 000,
written once: per axis of the local frame (radial, along-track, cross-track) an
:class:`AxisKernel` gives the value k(dt), the normalised autocorrelation, the power
spectral density, the variance in a frequency band and the exact covariance of step
averages.  The sampler (:mod:`inference.noise.sampling`), the calibration fits
(:mod:`inference.noise.calibration`) and the linearised covariance R
(:mod:`inference.dynamics.linearization`) all evaluate the kernel through it, and
:func:`scenario_kernels` is the one place that builds the three kernels from
``scenario.inference``.

An axis kernel is the sum of

* the short kernel of scale tau (um/s^2) and length L (s), either the exponentiated
  quadratic of Eq. 10 of seed 000, ``"eq"``: ``tau^2 exp(-0.5 (dt/L)^2)`` (seed 000
  Table 3: 6.780/26.8 s, 4.763/20.7 s, 4.788/42.4 s), or the kernel of the time derivative
  of an EQ process, ``"deq"``: ``tau^2 (1 - (dt/L)^2) exp(-0.5 (dt/L)^2)``, whose spectral
  density vanishes at zero frequency (see :data:`KERNELS`);
* an EQ "floor" of scale ``floor_um_s2`` and the same length;
* low-frequency :class:`Band` terms ``scale^2 cos(2 pi f dt) exp(-0.5 (dt / length)^2)``.

Spectral densities (two-sided, ``k(dt) = int S(f) exp(2 pi i f dt) df``):
``S_eq(f) = tau^2 L sqrt(2 pi) exp(-2 pi^2 f^2 L^2)``, ``S_deq(f) = (2 pi f L)^2 S_eq(f)``,
and a band contributes ``scale^2 length sqrt(2 pi) [g(f - f_b) + g(f + f_b)] / 2`` with
``g(x) = exp(-2 pi^2 x^2 length^2)``.  The three axes are independent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import erf

__all__ = ["KERNELS", "Band", "AxisKernel", "axis_kernels", "scenario_kernels"]

KERNELS = ("eq", "deq")
"""Kernel shapes per axis: ``"eq"``, the exponentiated quadratic of seed 000 Eq. 10, and
``"deq"``, the kernel of the time derivative of an EQ process,
``tau^2 (1 - (dt/L)^2) exp(-0.5 (dt/L)^2)``, whose spectral density vanishes at zero
frequency.  The along-track gravity-truncation error is such a process: along the orbit
a_s = dU/ds = (1/v) dU/dt, so its power near the orbital frequencies, which is what moves
the trajectory, is 60-250x below the EQ fit's (measured on seed000-example, degree 30
vs 70), while radial and cross-track match the EQ fit within 30 %."""

TRUNCATION_LENGTHS = 13.0  # exp(-0.5 * 13^2) = 2e-37: a kernel component is negligible beyond 13 lengths
BAND_QUADRATURE_POINTS = 401  # trapezoid points of the band-variance integral


def _number(value, name: str, *, positive: bool = False) -> float:
    """``value`` as a finite float, >= 0 (``positive``: > 0), or a ValueError naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(x) or x < 0 or (positive and x == 0):
        raise ValueError(f"{name}: expected a finite value {'> 0' if positive else '>= 0'}, got {x:g}")
    return x


def _gaussian_spectrum(f_hz, scale_um_s2: float, length_s: float) -> np.ndarray:
    """Spectral density of ``scale^2 exp(-0.5 (dt/length)^2)``, (um/s^2)^2 / Hz."""
    f = np.asarray(f_hz, dtype=float)
    return scale_um_s2**2 * length_s * math.sqrt(2 * math.pi) * np.exp(-2 * math.pi**2 * f**2 * length_s**2)


def _phi2(x, L):
    """Second antiderivative of exp(-x^2 / 2L^2): L sqrt(pi/2) x erf(x / (L sqrt 2)) + L^2 exp(...)."""
    return L * math.sqrt(math.pi / 2.0) * x * erf(x / (L * math.sqrt(2.0))) + L * L * np.exp(-0.5 * (x / L) ** 2)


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
    (:func:`inference.noise.band_fit.fit_full_kernels` fits them).
    """

    frequency_hz: float
    length_s: float
    scale_um_s2: float

    def __post_init__(self):
        object.__setattr__(self, "frequency_hz", _number(self.frequency_hz, "band frequency_hz"))
        object.__setattr__(self, "length_s", _number(self.length_s, "band length_s", positive=True))
        object.__setattr__(self, "scale_um_s2", _number(self.scale_um_s2, "band scale_um_s2"))

    def value(self, dt_s) -> np.ndarray:
        """Covariance at lag(s) ``dt_s`` (s), (um/s^2)^2, shaped like ``dt_s``."""
        dt = np.asarray(dt_s, dtype=float)
        k = self.scale_um_s2**2 * np.exp(-0.5 * (dt / self.length_s) ** 2)
        return k * np.cos(2.0 * math.pi * self.frequency_hz * dt) if self.frequency_hz else k

    def spectral_density(self, f_hz) -> np.ndarray:
        """Two-sided spectral density at ``f_hz`` (Hz), (um/s^2)^2 / Hz."""
        if not self.frequency_hz:
            return _gaussian_spectrum(f_hz, self.scale_um_s2, self.length_s)
        f = np.asarray(f_hz, dtype=float)
        return 0.5 * (_gaussian_spectrum(f - self.frequency_hz, self.scale_um_s2, self.length_s)
                      + _gaussian_spectrum(f + self.frequency_hz, self.scale_um_s2, self.length_s))


@dataclass(frozen=True)
class AxisKernel:
    """The modelling-error kernel of one axis (see the module docstring).

    Attributes:
        kind: short-kernel shape, one of :data:`KERNELS`.
        scale_um_s2: tau of the short kernel, um/s^2.
        length_s: L of the short kernel (and of the floor), s.
        floor_um_s2: scale of the EQ floor component, um/s^2.
        bands: the axis' :class:`Band` terms.

    Example:
        >>> k = AxisKernel("eq", 2.0, 30.0)
        >>> float(k.value(30.0)) == 4.0 * math.exp(-0.5)
        True
    """

    kind: str
    scale_um_s2: float
    length_s: float
    floor_um_s2: float = 0.0
    bands: tuple = ()

    def __post_init__(self):
        if self.kind not in KERNELS:
            raise ValueError(f"kind: expected one of {', '.join(KERNELS)}, got {self.kind!r}")
        object.__setattr__(self, "scale_um_s2", _number(self.scale_um_s2, "scale_um_s2"))
        object.__setattr__(self, "length_s", _number(self.length_s, "length_s", positive=True))
        object.__setattr__(self, "floor_um_s2", _number(self.floor_um_s2, "floor_um_s2"))
        bands = tuple(self.bands)
        if not all(isinstance(b, Band) for b in bands):
            raise ValueError(f"bands: expected Band terms, got {bands!r}")
        object.__setattr__(self, "bands", bands)

    # -- properties ---------------------------------------------------------------------

    @property
    def is_zero(self) -> bool:
        """True if the kernel is identically zero (no short kernel, floor or band power)."""
        return self.scale_um_s2 == 0.0 and self.floor_um_s2 == 0.0 and not any(b.scale_um_s2 for b in self.bands)

    @property
    def variance_um2_s4(self) -> float:
        """k(0), (um/s^2)^2."""
        return float(self.value(0.0))

    @property
    def reach_s(self) -> float:
        """Longest length of the kernel's components (the short kernel's or a band's), s."""
        return max([self.length_s] + [b.length_s for b in self.bands])

    # -- kernel, autocorrelation, spectrum ------------------------------------------------

    def value(self, dt_s) -> np.ndarray:
        """Covariance k(dt) at lag(s) ``dt_s`` (s), (um/s^2)^2, shaped like ``dt_s``."""
        dt = np.asarray(dt_s, dtype=float)
        x2 = (dt / self.length_s) ** 2
        base = np.exp(-0.5 * x2)
        k = self.scale_um_s2**2 * (base if self.kind == "eq" else (1.0 - x2) * base)
        if self.floor_um_s2:
            k = k + self.floor_um_s2**2 * base
        for b in self.bands:
            k = k + b.value(dt)
        return k

    def correlation(self, dt_s) -> np.ndarray:
        """Normalised autocorrelation k(dt) / k(0) at lag(s) ``dt_s`` (s)."""
        var = self.variance_um2_s4
        if var == 0.0:
            raise ValueError("correlation: the kernel is zero (scale, floor and bands all 0)")
        return self.value(dt_s) / var

    def spectral_density(self, f_hz) -> np.ndarray:
        """Two-sided power spectral density S(f) at ``f_hz`` (Hz), (um/s^2)^2 / Hz."""
        f = np.asarray(f_hz, dtype=float)
        S = _gaussian_spectrum(f, self.scale_um_s2, self.length_s)
        if self.kind == "deq":
            S = S * (2 * math.pi * f * self.length_s) ** 2
        if self.floor_um_s2:
            S = S + _gaussian_spectrum(f, self.floor_um_s2, self.length_s)
        for b in self.bands:
            S = S + b.spectral_density(f)
        return S

    def band_variance(self, lo_hz: float, hi_hz: float) -> float:
        """Variance the kernel puts in ``lo_hz <= |f| < hi_hz``: ``2 int_lo^hi S(f) df``
        (trapezoid, 401 points), (um/s^2)^2."""
        if not (0 <= lo_hz <= hi_hz):
            raise ValueError(f"lo_hz, hi_hz: expected 0 <= lo_hz <= hi_hz, got {lo_hz:g} and {hi_hz:g}")
        f = np.linspace(lo_hz, hi_hz, BAND_QUADRATURE_POINTS)
        return float(2.0 * np.trapezoid(self.spectral_density(f), f))

    # -- step averages --------------------------------------------------------------------

    def step_average_covariance(self, starts_s, lengths_s, *, cutoff: float = TRUNCATION_LENGTHS) -> np.ndarray:
        """Covariance of the averages of the process over steps (exact for the short kernel,
        the floor and zero-frequency bands).

        ``Cov(nbar_k, nbar_j) = 1 / (h_k h_j) int_k int_j k(s - s') ds ds'``; for the EQ
        shape ``= tau^2 / (h_k h_j) [Phi2(b_k - a_j) - Phi2(a_k - a_j) - Phi2(b_k - b_j) +
        Phi2(a_k - b_j)]`` with ``Phi2'' = exp(-x^2 / 2L^2)``; the deq kernel is
        ``-tau^2 L^2 phi''``, whose double integral is a difference of ``phi`` at the four
        corner lags.  Pairs further apart than ``cutoff`` L (kernel < 1e-36) are zero.  For a
        band with ``f > 0`` the step average of ``cos(w dt)`` is exact, ``cos(w (m_k - m_j))
        sinc(w h_k / 2) sinc(w h_j / 2)`` at the step midpoints m, with the slowly varying
        envelope taken at the midpoints (relative error ~ (h / length)^2 / 12, 1e-5 for 60 s
        steps and a one-orbit length).

        Args:
            starts_s: (K,) step starts a_k, s.
            lengths_s: (K,) step lengths h_k, s, > 0.
            cutoff: independence distance in kernel lengths.

        Returns:
            (K, K) covariance, (um/s^2)^2.
        """
        a = np.asarray(starts_s, dtype=float).reshape(-1)
        h = np.asarray(lengths_s, dtype=float).reshape(-1)
        if a.shape != h.shape or np.any(h <= 0):
            raise ValueError("lengths_s: expected one positive length per step start")
        C = self._band_step_covariance(a, h, cutoff)
        if self.scale_um_s2 == 0.0 and not self.floor_um_s2:
            return C
        return C + _short_step_covariance(a, h, self.kind, self.scale_um_s2, self.length_s, self.floor_um_s2, cutoff)

    def _band_step_covariance(self, a: np.ndarray, h: np.ndarray, cutoff: float) -> np.ndarray:
        C = np.zeros((a.size, a.size))
        mid = a + 0.5 * h
        dm = mid[:, None] - mid[None, :]
        for bd in self.bands:
            if not bd.scale_um_s2:
                continue
            if bd.frequency_hz == 0.0:
                C += _short_step_covariance(a, h, "eq", bd.scale_um_s2, bd.length_s, 0.0, cutoff)
                continue
            w = 2.0 * math.pi * bd.frequency_hz
            sinc = np.sinc(w * h / (2.0 * math.pi))  # numpy's sinc(x) = sin(pi x) / (pi x)
            C += (bd.scale_um_s2**2 * np.exp(-0.5 * (dm / bd.length_s) ** 2) * np.cos(w * dm)
                  * sinc[:, None] * sinc[None, :])
        return C


def _short_step_covariance(a: np.ndarray, h: np.ndarray, kind: str, scale_um_s2: float, length_s: float,
                           floor_um_s2: float, cutoff: float) -> np.ndarray:
    """Step-average covariance of the short kernel plus the floor (closed forms above)."""
    b = a + h
    ak, aj = a[:, None], a[None, :]
    bk, bj = b[:, None], b[None, :]
    L = float(length_s)
    eq_val = _phi2(bk - aj, L) - _phi2(ak - aj, L) - _phi2(bk - bj, L) + _phi2(ak - bj, L)
    if kind == "eq":
        val = scale_um_s2**2 * eq_val
    else:
        phi = lambda x: np.exp(-0.5 * (x / L) ** 2)  # noqa: E731
        val = scale_um_s2**2 * L * L * (phi(bk - bj) + phi(ak - aj) - phi(bk - aj) - phi(ak - bj))
    if floor_um_s2:
        val = val + floor_um_s2**2 * eq_val
    C = val / (h[:, None] * h[None, :])
    far = np.abs(ak - aj) > cutoff * L + np.maximum(h[:, None], h[None, :])
    C[far] = 0.0
    return 0.5 * (C + C.T)


# -- construction ---------------------------------------------------------------------------


def _axes(values, name: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.repeat(arr, 3)
    if arr.size != 3:
        raise ValueError(f"{name}: expected 3 values (radial, along-track, cross-track) or one, got {arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name}: expected non-negative finite values, got {arr.tolist()}")
    return arr


def axis_kernels(scale_um_s2, length_s, kinds=("eq", "eq", "eq"), floor_um_s2=0.0, bands=()) -> tuple:
    """The three axis kernels (radial, along-track, cross-track).

    Args:
        scale_um_s2: tau per axis, um/s^2 (one value: all three).
        length_s: L per axis, s (> 0).
        kinds: short-kernel shape per axis (:data:`KERNELS`).
        floor_um_s2: EQ floor scale per axis, um/s^2.
        bands: ``(frequency_hz, length_s, (scale_r, scale_t, scale_n))`` tuples shared by
            the axes; each axis keeps its non-zero scales.

    Returns:
        ``(AxisKernel, AxisKernel, AxisKernel)``.
    """
    tau, L = _axes(scale_um_s2, "scale_um_s2"), _axes(length_s, "length_s")
    if np.any(L <= 0):
        raise ValueError(f"length_s: expected positive lengths, got {L.tolist()}")
    floor = _axes(floor_um_s2, "floor_um_s2")
    kinds = tuple(kinds)
    if len(kinds) != 3 or any(k not in KERNELS for k in kinds):
        raise ValueError(f"kinds: expected three of {', '.join(KERNELS)}, got {kinds!r}")
    return tuple(
        AxisKernel(kinds[j], tau[j], L[j], floor[j],
                   tuple(Band(float(f), float(bl), float(sc[j])) for f, bl, sc in bands or () if sc[j]))
        for j in range(3))


def scenario_kernels(scenario) -> tuple:
    """The scenario's three axis kernels, from ``scenario.inference`` (``gp_kernel``,
    ``gp_scale_um_s2``, ``gp_length_s``, ``gp_floor_um_s2``, ``gp_bands`` with their
    frequencies converted from cycles per revolution of ``scenario.orbit`` to Hz).

    Args:
        scenario: :class:`oed.scenario.Scenario`.

    Returns:
        ``(AxisKernel, AxisKernel, AxisKernel)`` (radial, along-track, cross-track).

    Raises:
        ValueError: ``inference.kernel = "auto"`` not resolved yet (the kernel is calibrated
            by :func:`inference.workflows.auto_kernel.resolve_kernel`).
    """
    s = scenario.inference
    if s.kernel in ("auto", "empirical"):
        raise ValueError(f"scenario '{scenario.name}': inference.kernel = '{s.kernel}' is not resolved; calibrate it with "
                         "inference.workflows.auto_kernel.resolve_kernel(scenario) first")
    return axis_kernels(s.gp_scale_um_s2, s.gp_length_s, s.gp_kernel, s.gp_floor_um_s2,
                        s.gp_bands_hz(scenario.orbit))
