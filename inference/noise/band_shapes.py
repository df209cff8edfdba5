"""The shape of the modelling error's spectrum in each low-frequency band, fitted to the
measured periodogram (``calibrate --error full``, ``band_shapes = "fitted"``, the default).

With ``band_shapes = "line"`` every band ``[k - 1/2, k + 1/2)`` cycles per revolution carries its
measured power as one :class:`~inference.noise.kernels.Band` line at ``k`` cpr with a one-period
envelope (spectral width 0.16 cpr).  That shape is assumed, not measured, and it is wrong in two
opposite ways on the whole model error (measured at 350 km SSO, 16 h arcs, four RAAN):

* the radial and cross-track error is broadband: its periodogram is within a factor 2 of flat
  from 0 to 3.5 cpr (gravity truncation seen along the ground track), so a line at 0 cpr puts
  2.5x the measured density at 0-0.1 cpr, where a firing of hours and the drag live, and a
  tenth of it between the lines;
* the along-track error is the drag's once- and twice-per-revolution line, narrower than the
  envelope: the periodogram drops 25x from 1.0 to 0.86 cpr, where the line puts a third of its
  peak.

Here each band's power is split between three shapes per axis: a *narrow* line at ``k`` (an
envelope as long as the arc: a sinusoid of slowly varying amplitude), the *envelope* line of
``band_length_orbits`` (as before), and a *flat* floor across the band (lines every 1/4 cpr of spectral width 1/8 cpr,
:data:`FLAT_OFFSETS_CPR`).  Their weights are the non-negative least-squares
fit of the shapes' expected periodograms to the periodogram averaged over the calibration arcs,
with the short kernel's expected periodogram added to the model: the weights maximise the
Whittle likelihood ``-sum(log m + d / m)`` of the periodogram ``d`` averaged over the calibration
arcs under the expected periodogram ``m`` (the periodogram's scatter is proportional to its mean,
so the weak bins count as much as the strong ones), from a relative least-squares start.  The expected periodogram of a kernel is exact for the arc's length
and Hann window (:func:`expected_periodogram`), so a line's leakage is modelled, not mistaken for
power elsewhere.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import nnls

from inference.noise.kernels import Band

__all__ = ["BAND_SHAPES", "expected_periodogram", "shape_lines", "fit_band_shapes"]

BAND_SHAPES = ("fitted", "line")
"""``"fitted"``: narrow, envelope and flat shapes weighted by the periodogram fit; ``"line"``: one
envelope line per band at its integer cpr."""
FLAT_OFFSETS_CPR = (0.125, 0.375)
FLAT_WIDTH_CPR = 0.125
"""The flat floor: lines every 1/4 cpr (``k -/+ 1/8``, ``k -/+ 3/8``; one band's lines continue the
next's spacing) of spectral standard deviation 1/8 cpr, half their spacing: their sum is flat
within 1.5 % (a Gaussian comb of spacing D and width D/2 ripples by ~2 exp(-pi^2 / 2))."""


def hann(m: int) -> np.ndarray:
    """The Hann window of :func:`inference.noise.band_fit.periodogram` (no zero end points)."""
    return np.hanning(m + 2)[1:-1]


def expected_periodogram(cov, m: int, step_s: float, demeaned: bool = False) -> np.ndarray:
    """Expected value of :func:`inference.noise.band_fit.periodogram` for ``m`` samples ``step_s``
    apart of a zero-mean stationary process of covariance ``cov(dt_s)``.

    ``E|sum_j w_j x_j e^(-2 pi i q j / m)|^2 = sum_tau c_w(tau) k(tau dt) e^(-2 pi i q tau / m)``
    with ``c_w`` the window's autocorrelation, folded onto ``tau = 0..m-1``.  With ``demeaned``
    the series is ``x - mean(x)`` (an arc mean a parameter absorbs): with ``X``, ``W`` the
    windowed transforms of ``x`` and of ones, ``E|X - xbar W|^2 = E|X|^2 - 2 Re(W* E[X xbar])
    + |W|^2 E[xbar^2]``, where ``E[X xbar] = sum_j w_j c_j e^(-2 pi i q j / m) / m`` and
    ``c_j = sum_l k((j - l) dt)``, ``E[xbar^2] = mean(c) / m``: exact, O(m log m).

    Returns:
        ``(m // 2 + 1,)`` expected power per bin (units of ``cov``), normalised as the periodogram.
    """
    w = hann(m)
    k = np.asarray(cov(np.arange(m) * float(step_s)), dtype=float)
    W = np.fft.rfft(w, 2 * m)
    cw = np.fft.irfft(np.abs(W) ** 2, 2 * m)[:m]
    g = cw * k
    h = g.copy()
    h[1:] += g[1:][::-1]
    e = np.fft.rfft(h).real
    if demeaned:
        cs = np.cumsum(k)
        j = np.arange(m)
        c = cs[j] + cs[m - 1 - j] - k[0]  # row sums of the Toeplitz covariance
        Wq = np.fft.rfft(w)
        V = np.fft.rfft(w * c) / m
        e = e - 2.0 * np.real(np.conj(Wq) * V) + np.abs(Wq) ** 2 * (np.mean(c) / m)
    p = 2.0 * e / (m * np.sum(w**2))
    p[0] /= 2.0
    if m % 2 == 0:
        p[-1] /= 2.0
    return p


def shape_lines(k: int, shape: str, f_orb_hz: float, arc_s: float, envelope_s: float) -> list[tuple[float, float, float]]:
    """The :class:`Band` lines ``(frequency_cpr, length_s, share_of_variance)`` of one shape of band ``k``."""
    if shape == "narrow":
        return [(float(k), float(arc_s), 1.0)]
    if shape == "envelope":
        return [(float(k), float(envelope_s), 1.0)]
    if shape == "flat":
        length = 1.0 / (2.0 * math.pi * FLAT_WIDTH_CPR * f_orb_hz)
        if k == 0:  # with their mirrors at -0.125 and -0.375 cpr
            return [(o, length, 0.5) for o in FLAT_OFFSETS_CPR]
        return [(k + sign * o, length, 0.25) for o in FLAT_OFFSETS_CPR[::-1] for sign in (-1, 1)]
    raise ValueError(f"shape: expected narrow, envelope or flat, got {shape!r}")


SHAPES = ("narrow", "envelope", "flat")
START_FLOOR = 1e-3  # the starting fit's floor, a fraction of the largest bin


def fit_band_shapes(arcs, step_s: float, f_orb_hz: float, bands_cpr, short_kernel, envelope_s: float,
                    *, skip_bins: int = 0, demeaned: bool = False, spectra=None) -> tuple[dict, np.ndarray]:
    """Weights of the band shapes of one axis (see the module docstring).

    Args:
        arcs: the axis' error series, one ``(m,)`` array per arc (equal lengths; the arc mean
            removed where a parameter absorbs it).
        step_s: sampling interval, s.
        f_orb_hz: one cycle per revolution, Hz.
        bands_cpr: band centres, cpr (integers >= 0).
        short_kernel: the axis' short :class:`~inference.noise.kernels.AxisKernel` (its expected
            power is subtracted).
        envelope_s: the envelope shape's length, s.
        skip_bins: lowest periodogram bins left out of the fit (2 where the arc mean was removed
            and ``demeaned`` is off: the window spreads the mean over bins 0 and 1).
        demeaned: the arcs' mean was removed; the shapes' expected periodograms are those of
            the demeaned process (:func:`expected_periodogram`), so bins 0 and 1 can be fitted,
            and the narrow 0 cpr line (which the mean absorbs) is left out (weight 0).
        spectra: the arcs' :func:`~inference.noise.band_fit.periodogram` if already computed.

    Returns:
        ``({(k, shape): variance um^2/s^4}, fitted expected periodogram on the fitted bins)``.
    """
    m = {np.size(a) for a in arcs}
    if len(m) != 1:
        raise ValueError(f"arcs: expected series of one length, got lengths {sorted(m)}")
    m = m.pop()
    from inference.noise.band_fit import band_edges_hz, periodogram

    if spectra is None:
        spectra = [periodogram(np.asarray(a, dtype=float), step_s) for a in arcs]
    f = spectra[0][0]
    data = np.mean([sp[1] for sp in spectra], axis=0)
    top = band_edges_hz(int(max(bands_cpr)), f_orb_hz)[1]
    sel = (f < top) & (np.arange(f.size) >= skip_bins)
    arc_s = m * step_s
    keys, cols = [], []
    for k in bands_cpr:
        for shape in SHAPES:
            if demeaned and int(k) == 0 and shape == "narrow":
                # a line as narrow as the arc at 0 cpr is what the removed mean absorbs: the
                # demeaned data cannot measure it, and a fit would give it any weight
                continue
            col = np.zeros(f.size)
            for fc, length, share in shape_lines(int(k), shape, f_orb_hz, arc_s, envelope_s):
                col += share * expected_periodogram(Band(fc * f_orb_hz, length, 1.0).value, m, step_s, demeaned)
            keys.append((int(k), shape))
            cols.append(col[sel])
    A = np.array(cols).T
    short = expected_periodogram(short_kernel.value, m, step_s, demeaned)[sel]
    d = data[sel]
    # start: relative least squares against the data smoothed over 3 bins (floored), iterated once
    # against the fit itself; then the Whittle likelihood's maximum from there
    floor = START_FLOOR * max(float(np.max(d)), 1e-300)
    scale = np.maximum(np.convolve(d, np.ones(3) / 3.0, mode="same"), floor)
    for _ in range(2):
        x0, _ = nnls(A / scale[:, None], (d - short) / scale)
        scale = np.maximum(A @ x0 + short, floor)
    x = _whittle(A, short, d, x0, len(spectra))
    out = dict(zip(keys, (float(v) for v in x)))
    if demeaned and 0 in [int(k) for k in bands_cpr]:
        out[(0, "narrow")] = 0.0
    return out, A @ x


def _whittle(A: np.ndarray, short: np.ndarray, d: np.ndarray, x0: np.ndarray, arcs: int) -> np.ndarray:
    """The non-negative weights ``x`` maximising the Whittle likelihood of the arc-averaged
    periodogram ``d`` under the expected periodogram ``m = short + A x``:
    ``min sum(log m + d / m)`` (per arc; the arcs' periodograms averaged), L-BFGS-B from ``x0``.
    Relative weights taken from the data pull a fit towards the bins that happen to fall low,
    and a floor under them leaves the weakest bins (the along-track 0.1-0.5 cpr, 1e-4 of the drag
    line at 350 km SSO) unweighted; the likelihood needs neither."""
    from scipy.optimize import minimize

    tiny = 1e-12 * max(float(np.max(d)), 1e-300)
    s = np.where(x0 > 0, x0, 0.0) + 1e-6 * max(float(np.max(x0)), 1e-300)  # parameter scaling

    def nll(u):
        m = short + A @ (u * s) + tiny
        r = d / m
        return float(np.sum(np.log(m) + r)), (A.T @ ((1.0 - r) / m)) * s

    res = minimize(nll, x0 / s, jac=True, method="L-BFGS-B", bounds=[(0.0, None)] * x0.size,
                   options={"maxiter": 2000, "ftol": 1e-13, "gtol": 1e-10})
    return res.x * s
