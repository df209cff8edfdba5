"""The band terms of the whole-model-error kernel (``calibrate --error full``): the
Hann-windowed periodogram, band variances at integer cycles per revolution, the short kernels
fitted above the bands, and the slow drag band (see :mod:`inference.noise.calibration` for
the series and the fit of Eq. 10 of seed 000)."""

from __future__ import annotations

import logging
import math

import numpy as np

from inference.noise.calibration import (
    AXES,
    ErrorSeries,
    KernelFit,
    _lags,
    autocorrelation,
    fit_length,
    running_mean,
)
from inference.noise.band_shapes import BAND_SHAPES, SHAPES, fit_band_shapes, shape_lines
from inference.noise.kernels import KERNELS, AxisKernel

__all__ = ["band_edges_hz", "periodogram", "band_variances", "band_centroids", "check_full_options",
           "fit_full_kernels", "slow_drag_band", "BAND_CENTRES"]

BAND_CENTRES = ("centroid", "integer")
"""Where a band term is centred: the power centroid of its band, per axis, or its integer cpr."""


def band_edges_hz(k: int, f_orb_hz: float) -> tuple[float, float]:
    """Edges ``[k - 1/2, k + 1/2)`` cycles per revolution of band ``k`` (the lowest from 0), Hz."""
    return max(0.0, (k - 0.5) * f_orb_hz), (k + 0.5) * f_orb_hz


def periodogram(x: np.ndarray, step_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Hann-windowed periodogram of a uniform series sampled every ``step_s`` s (the
    window: :func:`band_variances`), normalised so that its sum is the series' mean square.

    Returns:
        ``(f_hz, p)``: frequencies (Hz) and power per bin (units of ``x`` squared).
    """
    x = np.asarray(x, dtype=float)
    w = np.hanning(x.size + 2)[1:-1]  # no zero end points
    p = 2.0 * np.abs(np.fft.rfft(x * w)) ** 2 / (x.size * np.sum(w**2))
    p[0] /= 2.0
    if x.size % 2 == 0:
        p[-1] /= 2.0
    return np.fft.rfftfreq(x.size, step_s), p


def band_variances(x: np.ndarray, step_s: float, f_orb_hz: float, bands_cpr, spectrum=None) -> tuple[np.ndarray, np.ndarray]:
    """Variance of a uniformly sampled series in the bands ``[k - 1/2, k + 1/2)`` cycles per
    revolution (the lowest from 0, with the series mean), from its Hann-windowed
    periodogram, and the series with every frequency below the highest band's upper edge
    removed (for the short kernel's fit).

    Args:
        x: (m,) series.
        step_s: sampling interval, s.
        f_orb_hz: orbital frequency, Hz.
        bands_cpr: band centres, cycles per revolution (integers >= 0).
        spectrum: ``x``'s :func:`periodogram` if already computed.

    The window matters: the series does not repeat over the arc, and a plain periodogram
    leaks the strong once-per-revolution drag line into the lowest band (its ends jump).
    With a Hann window over a 16 h arc (10 revolutions, 0.1 cpr resolution) a line half a
    band away leaks below -30 dB.

    Returns:
        ``(variances (len(bands_cpr),), high_passed (m,))``; the periodogram is
        normalised so that its sum is the series' mean square.
    """
    x = np.asarray(x, dtype=float)
    m = x.size
    f, p = periodogram(x, step_s) if spectrum is None else spectrum
    X = np.fft.rfft(x)
    v = []
    for k in bands_cpr:
        lo, hi = band_edges_hz(int(k), f_orb_hz)
        v.append(float(p[(f >= lo) & (f < hi)].sum()))
    top = band_edges_hz(int(max(bands_cpr)), f_orb_hz)[1]
    Xh = X.copy()
    Xh[f < top] = 0.0
    return np.array(v), np.fft.irfft(Xh, m)


def band_centroids(x: np.ndarray, step_s: float, f_orb_hz: float, bands_cpr, spectrum=None) -> tuple[np.ndarray, np.ndarray]:
    """Power-weighted mean frequency (cpr) and power of the bands ``[k - 1/2, k + 1/2)`` of
    :func:`periodogram` (``(len(bands_cpr),)`` each; the centre ``k`` where a band has no power;
    ``spectrum``: ``x``'s periodogram if already computed)."""
    f, p = periodogram(np.asarray(x, dtype=float), step_s) if spectrum is None else spectrum
    fc, pw = [], []
    for k in bands_cpr:
        lo, hi = band_edges_hz(int(k), f_orb_hz)
        m = (f >= lo) & (f < hi)
        w = float(p[m].sum())
        pw.append(w)
        fc.append(float(np.sum(f[m] * p[m]) / w / f_orb_hz) if w > 0 else float(k))
    return np.array(fc), np.array(pw)


def check_full_options(bands_cpr, band_length_orbits: float, kinds) -> tuple[list[int], float, str | tuple]:
    """Validated options of :func:`fit_full_kernels`: ``(bands_cpr, band_length_orbits, kinds)``."""
    bands_cpr = [int(k) for k in bands_cpr]
    if not bands_cpr or len(set(bands_cpr)) != len(bands_cpr) or min(bands_cpr) < 0:
        raise ValueError(f"bands_cpr: expected distinct integers >= 0, got {bands_cpr}")
    if not band_length_orbits > 0:
        raise ValueError(f"band_length_orbits: expected a positive number, got {band_length_orbits!r}")
    if kinds != "auto":
        kinds = tuple(kinds)
        if len(kinds) != 3 or any(k not in KERNELS for k in kinds):
            raise ValueError(f"kinds: expected 'auto' or three of 'eq', 'deq', got {kinds!r}")
    return bands_cpr, float(band_length_orbits), kinds


def fit_full_kernels(series: ErrorSeries, step_s: float, orbit_frequency_hz: float, *,
                     bands_cpr=(0, 1, 2, 3), band_length_orbits: float = 1.0, kinds="auto",
                     max_lag_s: float = 60.0, plot_max_lag_s: float = 600.0, other_arcs=(),
                     absorbed_mean_axes=(), band_centres: str = "integer",
                     band_shapes: str = "fitted", mean_bins: str = "skip") -> tuple[list, tuple, list]:
    """Short kernels above the bands and :class:`~inference.noise.kernels.Band` terms in
    them, fitted to the whole-model-error series (see the module docstring).

    Args:
        series: the whole-model-error series (uniform, ``step_s`` apart).
        step_s: sampling interval, s.
        orbit_frequency_hz: one cycle per revolution, Hz.
        bands_cpr: band centres, cycles per revolution (distinct integers >= 0).
        band_length_orbits: length of every band's envelope, orbital periods (spectral
            width 1 / (2 pi length), 0.16 cpr for one period).
        kinds: the short kernel per axis, three of ``"eq"``/``"deq"``, or ``"auto"``
            (``"deq"`` only where an EQ kernel would put more than twice the measured power
            in the lowest band).
        max_lag_s, plot_max_lag_s: as :func:`fit_gravity_kernels`.
        other_arcs: more whole-model-error series of the same orbit at other phases (other
            RAAN, so other Sun geometry and ground track): each band's measured variance is
            the mean over ``series`` and these (the error an arc of this orbit meets, not
            the one realisation of ``series``); the short kernels are ``series``'.
        absorbed_mean_axes: axes (0 radial, 1 along-track, 2 cross-track) whose arc mean a
            model parameter absorbs (along-track: the estimated drag), removed from each
            arc before its band variances.
        band_centres: ``"integer"`` (default): every band term at ``k`` cpr;
            ``"centroid"``: each band term of each axis at the measured power centroid of
            its band (power-weighted mean over the arcs), so power at 0.1-0.4 cpr is not
            modelled as centred on a constant.  Measured at 350 km SSO (``calibrate --arcs 4
            --slow-drag-hours 8``, centroids 0.14 / 0.21 / 0.19 cpr in the lowest band): the
            16 h thrust sigma falls 12 %, but over the Monte Carlo's 2-16 h arcs the error
            falls with it and the normalised error's std moved 0.807 -> 0.778 (99 samples),
            so it is not the default.
        band_shapes: ``"fitted"`` (default): each band's power split between a narrow line,
            the envelope line and a flat floor by a fit to the periodogram averaged over the
            arcs (:mod:`inference.noise.band_shapes`; integer centres only); ``"line"``: one
            envelope line per band.
        mean_bins: with ``"fitted"`` shapes, the periodogram bins 0 and 1 of an axis whose arc
            mean is absorbed: ``"skip"`` (default) leaves them out of the fit; ``"model"`` fits
            them with the shapes' expected periodograms of the demeaned process, so the power
            below 0.2 cpr of a 16 h arc (where the thrust functional looks) is measured, not
            extrapolated from the bins above.

    Returns:
        ``(fits, bands, table)``: three :class:`KernelFit` (tau and L of the high-passed
        series; the autocorrelation kept is the whole series'), scenario-style bands
        ``(frequency_cpr, length_s, (scale_r, scale_t, scale_n))`` of the bands with power
        (with ``"centroid"`` one per band and axis, the other axes' scales zero), and per band
        and axis the measured and short-kernel variances (um^2/s^4) and the centre (cpr).
    """
    bands_cpr, band_length_orbits, kinds = check_full_options(bands_cpr, band_length_orbits, kinds)
    if band_centres not in BAND_CENTRES:
        raise ValueError(f"band_centres: expected one of {', '.join(BAND_CENTRES)}, got {band_centres!r}")
    if band_shapes not in BAND_SHAPES:
        raise ValueError(f"band_shapes: expected one of {', '.join(BAND_SHAPES)}, got {band_shapes!r}")
    if mean_bins not in ("skip", "model"):
        raise ValueError(f"mean_bins: expected 'skip' or 'model', got {mean_bins!r}")
    if band_shapes == "fitted" and band_centres != "integer":
        raise ValueError("band_centres: 'centroid' moves one envelope line per band; it needs band_shapes='line', "
                         "got band_shapes='fitted'")
    length = band_length_orbits / orbit_frequency_hz
    shape_var = {}
    total = series.error_rsw_um_s2
    f_orb = orbit_frequency_hz
    lags = _lags(step_s, total.shape[0], max_lag_s, plot_max_lag_s)
    max_j = lags.size - 1
    fits, table = [], []
    band_var = np.zeros((len(bands_cpr), 3))
    centre = np.tile(np.asarray(bands_cpr, dtype=float)[:, None], (1, 3))
    for a, name in enumerate(AXES):
        def seen(x):
            return x - np.mean(x) if a in absorbed_mean_axes else x

        arcs = [seen(x) for x in [total[:, a]] + [o.error_rsw_um_s2[:, a] for o in other_arcs]]
        spectra = [periodogram(x, step_s) for x in arcs]  # one periodogram per arc serves every use
        v, high = band_variances(arcs[0], step_s, f_orb, bands_cpr, spectra[0])
        if other_arcs:
            v = np.mean([v] + [band_variances(x, step_s, f_orb, bands_cpr, sp)[0]
                               for x, sp in zip(arcs[1:], spectra[1:])], axis=0)
        if band_centres == "centroid":
            cs = [band_centroids(x, step_s, f_orb, bands_cpr, sp) for x, sp in zip(arcs, spectra)]
            pw = np.sum([c[1] for c in cs], axis=0)
            fw = np.sum([c[0] * c[1] for c in cs], axis=0)
            centre[:, a] = np.where(pw > 0, fw / np.where(pw > 0, pw, 1.0), centre[:, a])
        rho = autocorrelation(high, max_j)
        tau = float(np.std(high))
        L_eq, res_eq = fit_length(lags, rho, max_lag_s)
        kind = kinds[a] if kinds != "auto" else "eq"
        lowest = int(np.argmin(bands_cpr))
        lo, hi = band_edges_hz(bands_cpr[lowest], f_orb)
        if kinds == "auto" and AxisKernel("eq", tau, L_eq).band_variance(lo, hi) > 2.0 * v[lowest]:
            kind = "deq"
        L, res = (L_eq, res_eq) if kind == "eq" else fit_length(lags, rho, max_lag_s, "deq")
        fit = KernelFit(name, tau, L, float(np.mean(total[:, a])), lags, autocorrelation(total[:, a], max_j),
                        max_lag_s, res, kind)
        fits.append(fit)
        if band_shapes == "fitted":
            absorbed = a in absorbed_mean_axes
            w, _ = fit_band_shapes(arcs, step_s, f_orb, bands_cpr, fit.kernel, length,
                                   skip_bins=2 if absorbed and mean_bins == "skip" else 0,
                                   demeaned=absorbed and mean_bins == "model", spectra=spectra)
            for key, var in w.items():
                shape_var.setdefault(key, np.zeros(3))[a] = var
        for i, k in enumerate(bands_cpr):
            short = fit.kernel.band_variance(*band_edges_hz(k, f_orb))
            band_var[i, a] = max(0.0, v[i] - short)
            row = {"axis": name, "frequency_cpr": k, "measured_um2_s4": float(v[i]),
                   "short_kernel_um2_s4": short, "band_um2_s4": float(band_var[i, a]),
                   "centre_cpr": float(centre[i, a])}
            if band_shapes == "fitted":
                row.update({f"{sh}_um2_s4": float(shape_var[(k, sh)][a]) for sh in SHAPES})
            table.append(row)
    if band_shapes == "fitted":
        arc_s = total.shape[0] * step_s
        bands = tuple((fc, float(L), tuple(float(math.sqrt(share * x)) for x in shape_var[(k, sh)]))
                      for k in bands_cpr for sh in SHAPES if np.any(shape_var[(k, sh)] > 0)
                      for fc, L, share in shape_lines(k, sh, f_orb, arc_s, length))
    elif band_centres == "integer":
        bands = tuple((float(k), length, tuple(float(math.sqrt(x)) for x in band_var[i]))
                      for i, k in enumerate(bands_cpr) if np.any(band_var[i] > 0))
    else:
        bands = tuple((round(float(centre[i, a]), 4), length,
                       tuple(float(math.sqrt(band_var[i, a])) if j == a else 0.0 for j in range(3)))
                      for i in range(len(bands_cpr)) for a in range(3) if band_var[i, a] > 0)
    return fits, bands, table


def slow_drag_band(bands: tuple, drag_along_um_s2, step_s: float, orbit_frequency_hz: float, length_s: float) -> tuple:
    """``bands`` with an along-track 0 cpr band of envelope ``length_s`` added for the slow
    drag error.

    The atmosphere's density changes with longitude and universal time, not only with the
    altitude the model follows (:mod:`inference.dynamics.atmosphere`): over an arc the drag
    drifts by a few per cent, coherently for hours, and a firing of several hours cannot
    tell such a drift from less thrust.  Its power below 1/2 cpr (the mean square over the
    arcs of the drag component's lowest band, :func:`band_variances`) moves from the
    one-period 0 cpr band (where a drift would average down over a long firing) to this
    band of length ``length_s``.  When the drift holds more than that band, the band is
    emptied, the along-track total grows by the difference, and a warning says so.

    Args:
        bands: scenario-style ``(frequency_cpr, length_s, (r, t, n))`` bands.
        drag_along_um_s2: along-track drag error series, one per arc, um/s^2.
        step_s: sampling interval, s.
        orbit_frequency_hz: one cycle per revolution, Hz.
        length_s: the new band's envelope length, s.
    """
    # the drift: each arc's one-revolution running mean (it nulls 1, 2, 3 .. cpr, whose
    # periodogram leakage would otherwise pass for drift: 0.076 um/s^2 at 350 km SSO against
    # 0.003 of running-mean drift), less its mean, which the estimated drag absorbs
    n = max(1, int(round(1.0 / (orbit_frequency_hz * step_s))))
    drift = []
    for x in drag_along_um_s2:
        x = np.asarray(x, dtype=float)
        if x.size <= n:
            raise ValueError(f"drag_along_um_s2: expected series longer than one revolution ({n} samples), got {x.size}")
        rm = running_mean(x, n)
        drift.append(np.mean((rm - rm.mean()) ** 2))
    v = float(np.mean(drift))
    # the lowest band's along-track term (at 0 cpr, or at its centroid below 1/2 cpr)
    low = [i for i, (f, _, sc) in enumerate(bands) if f < 0.5 and sc[1] > 0]
    first = min(low, key=lambda i: bands[i][0]) if low else None
    out = []
    for i, (f, L, sc) in enumerate(bands):
        if i == first:
            if sc[1] ** 2 < v:  # the drift is more than the band holds: it empties, the total grows
                logging.getLogger("thrust_oed").warning(
                    "slow drag band: the drift's along-track variance %.3g (um/s^2)^2 exceeds the %.3g of the "
                    "lowest band (%g cpr); that band is emptied and the along-track total grows by %.3g",
                    v, sc[1] ** 2, f, v - sc[1] ** 2)
            sc = (sc[0], float(math.sqrt(max(0.0, sc[1] ** 2 - v))), sc[2])
        out.append((f, L, sc))
    return tuple(out) + ((0.0, float(length_s), (0.0, float(math.sqrt(v)), 0.0)),)
