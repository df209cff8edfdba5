"""The empirical modelling-error covariance: the model error of the orbit itself, in every
window of calibration arcs, instead of a fitted kernel.

Seed 000 models the modelling error n(t) as a Gaussian process with a fitted kernel (Eqs. 9-10)
and leaves its limits on other orbits to future work.  Checked on the thrust error it predicts
(:mod:`inference.workflows.kernel_check`, 36 arcs at other RAAN each), the fitted kernel of
``kernel = "auto"`` over-predicts the thrust error's variance on every orbit tried, by
1.3-2.3x (350 km sun-synchronous 16 h and 6 h, seed 000's orbit, 600 km at 30 deg): its
radial and along-track axes are independent, while the gravity-truncation error that sets the
realised thrust error is the gradient of the missing potential, so the two are coherent (at
350 km SSO the radial x along-track term cancels half the axes' sum), and its lowest band
spreads power over the frequencies below 1/4 cycle per revolution where the thrust estimate is
sensitive.  The empirical covariance has neither approximation:

    Sigma_n = 1/N sum_{j, u} v_{j,u} v_{j,u}^T,

with ``v_{j,u}`` the step averages (on the model's step grid, as the forward model holds the
noise, :class:`inference.noise.step_noise.StepNoise`) of calibration arc ``j``'s whole
truth-minus-model error (:func:`inference.truth.model_error.model_error_series`) in the window
that starts ``u`` into the arc, for every shift ``u`` a multiple of ``shift_s`` that fits (the
calibration arcs are the arc plus a day or more, so ``u`` spans at least a day).  It
is the second moment of the error a fit of this orbit meets, averaged over the orbit's phase
(time shifts) and its plane (the arcs' RAAN): positive semi-definite by construction, with the
radial x along-track terms and every frequency as measured (the cross-track axis is kept
apart, :func:`window_covariance`).  Noise columns are step-major as
:meth:`inference.dynamics.linearization.Linearization.noise_jacobian`; an ensemble member's
noise is ``F xi`` with ``F F^T = Sigma_n`` (:func:`covariance_factor`) and ``xi`` standard
normal: Gaussian, with exactly this covariance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = ["ErrorArcs", "SHIFT_S", "CHAIN_ARC_H", "CHAIN_SHIFT_H", "chunk_bounds", "step_averages", "window_covariance",
           "union_grid", "coarsen_steps", "covariance_factor", "scenario_error_arcs", "scenario_covariance"]

SHIFT_S = 60.0
"""Shift between windows, s (one model step: shifts closer than that give nearly the same window)."""

CHAIN_ARC_H = 24.0
"""The longest chunk of a long arc whose modelling error is taken independent of the other chunks'
(:mod:`inference.estimation.chained`), h: a day of ground track, the span over which the
calibration's windows are shifted.  Arcs up to 1.25 chunks keep one covariance over the whole
arc (seed 000's 16 h arc among them); longer ones are calibrated on windows of a chunk."""


CHAIN_SHIFT_H = 96.0
"""The span over which a long arc's calibration shifts its windows of one chunk, h (at most the
arc): four days, 5761 windows per calibration arc.  On the four-day campaign's brahe truth a span
of one day (1441 windows an arc, as a 16 h arc's calibration) gave thrust sigmas 25-40 % smaller
and one thrust 3.3 sigma off; four days gave every thrust within 2.3 sigma."""


def chunk_bounds(nodes_s, chunk_h: float = CHAIN_ARC_H) -> list[int]:
    """Node indices ``[0, ..., K]`` cutting the grid into ``ceil(T / chunk_h)`` near-equal chunks
    (each at most ``chunk_h``, the calibration's window); ``[0, K]`` for an arc up to
    ``1.25 chunk_h``.

    Example:
        >>> nodes = np.arange(0.0, 100 * 3600.0 + 1.0, 60.0)
        >>> [float(nodes[i]) / 3600.0 for i in chunk_bounds(nodes)]
        [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]
    """
    nodes = np.asarray(nodes_s, dtype=float)
    K, T, L = nodes.size - 1, float(nodes[-1] - nodes[0]), chunk_h * 3600.0
    if T <= 1.25 * L:
        return [0, K]
    n = math.ceil(T / L - 1e-9)
    inner = sorted({int(np.searchsorted(nodes, nodes[0] + T * i / n - 1e-6)) for i in range(1, n)} - {0, K})
    return [0] + inner + [K]


def step_averages(nodes_s, times_s, series) -> np.ndarray:
    """``(..., K, 3)`` averages over each step ``[nodes_s[..., k], nodes_s[..., k+1]]`` of a sampled
    ``(m, 3)`` series (trapezoid rule on its cumulative integral, linear between samples); ``nodes_s``
    is one grid ``(K + 1,)`` or a stack of them ``(..., K + 1)`` (the windows of :class:`ErrorArcs`),
    the series' integral computed once for all.

    Raises:
        ValueError: the series does not cover the grid.
    """
    t = np.asarray(times_s, dtype=float)
    x = np.asarray(series, dtype=float)
    nodes = np.asarray(nodes_s, dtype=float)
    if x.shape != (t.size, 3):
        raise ValueError(f"series: expected shape ({t.size}, 3) (samples, RSW), got {x.shape}")
    if nodes.min() < t[0] - 1e-9 or nodes.max() > t[-1] + 1e-9:
        raise ValueError(f"series: covers [{t[0]:g}, {t[-1]:g}] s, the step grid [{nodes.min():g}, {nodes.max():g}] s")
    c = np.vstack([np.zeros(3), np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t)[:, None], axis=0)])
    ci = np.stack([np.interp(nodes, t, c[:, a]) for a in range(3)], axis=-1)
    return np.diff(ci, axis=-2) / np.diff(nodes, axis=-1)[..., None]


@dataclass(frozen=True)
class ErrorArcs:
    """Whole truth-minus-model error series of calibration arcs.

    Attributes:
        series_um_s2: ``(arcs, m, 3)`` RSW error, um/s^2, sampled every ``step_s`` from 0.
        step_s: sampling interval, s.
        raan_deg: each arc's RAAN, deg (a record).
        window_s: the length of the windows, s (the arc calibrated for): every grid, whatever
            its span up to it, takes its step averages from the same windows, shifted over
            ``duration - window_s`` (so a fit on fixes that end early has the covariance of the
            whole arc's); None: windows as long as the grid's span.
    """

    series_um_s2: np.ndarray
    step_s: float
    raan_deg: tuple = ()
    window_s: float | None = None

    def __post_init__(self):
        x = np.asarray(self.series_um_s2, dtype=float)
        if x.ndim != 3 or x.shape[2] != 3 or x.shape[0] < 1 or x.shape[1] < 2:
            raise ValueError(f"series_um_s2: expected (arcs, samples, 3) RSW series, got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("series_um_s2: non-finite values")
        if not (math.isfinite(self.step_s) and self.step_s > 0):
            raise ValueError(f"step_s: expected a positive sampling interval in s, got {self.step_s!r}")
        object.__setattr__(self, "series_um_s2", x)
        if self.window_s is not None:
            w = float(self.window_s)
            if not (math.isfinite(w) and 0 < w <= self.duration_s + 1e-9):
                raise ValueError(f"window_s: expected a window length in (0, {self.duration_s:g}] s, got {w!r}")
            object.__setattr__(self, "window_s", w)
        object.__setattr__(self, "raan_deg", tuple(float(r) for r in self.raan_deg))

    @property
    def duration_s(self) -> float:
        return (self.series_um_s2.shape[1] - 1) * self.step_s

    def save(self, path) -> Path:
        """Write ``path`` (``.npz``: the series as float32, the step and the RAAN)."""
        path = Path(path)
        np.savez_compressed(path, series_um_s2=self.series_um_s2.astype(np.float32), step_s=self.step_s,
                            raan_deg=np.asarray(self.raan_deg, dtype=float),
                            window_s=np.nan if self.window_s is None else self.window_s)
        return path

    @classmethod
    def load(cls, path) -> "ErrorArcs":
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"error series: no file {path} (written by kernel = 'empirical' into the "
                                    "kernel cache, or by ErrorArcs.save)")
        with np.load(path) as d:
            missing = {"series_um_s2", "step_s"} - set(d.files)
            if missing:
                raise ValueError(f"{path}: not an error-series file (missing {', '.join(sorted(missing))})")
            w = float(d["window_s"]) if "window_s" in d.files else math.nan
            return cls(d["series_um_s2"].astype(float), float(d["step_s"]),
                       tuple(d["raan_deg"]) if "raan_deg" in d.files else (), None if math.isnan(w) else w)

    def windows(self, nodes_s, shift_s: float = SHIFT_S, batch: int | None = None):
        """``(N, K, 3)``: the step averages over ``[nodes_k, nodes_k+1]`` (s from the window's start)
        of every window of every arc, windows ``shift_s`` apart; with ``batch``, an iterator over
        blocks of at most ``batch`` windows (the same windows in the same order).

        Raises:
            ValueError: the arcs are shorter than the grid.
        """
        nodes = np.asarray(nodes_s, dtype=float).reshape(-1)
        if nodes.size < 2 or np.any(np.diff(nodes) <= 0):
            raise ValueError("nodes_s: expected an increasing step grid of at least two nodes")
        if not shift_s > 0:
            raise ValueError(f"shift_s: expected a positive shift in s, got {shift_s!r}")
        span = nodes[-1] - nodes[0]
        window = span if self.window_s is None else self.window_s
        room = self.duration_s - window
        if room < -1e-9 or span > window + 1e-6:
            raise ValueError(f"error series: the calibration arcs span {self.duration_s / 3600:.3g} h in windows of "
                             f"{window / 3600:.3g} h, the step grid {span / 3600:.3g} h; recalibrate with arcs at least "
                             "as long as the maneuver")
        shifts = np.arange(0.0, max(room, 0.0) + 1e-9, shift_s)
        t = np.arange(self.series_um_s2.shape[1]) * self.step_s
        grids = nodes[None, :] - nodes[0] + shifts[:, None]  # one grid per shift, as the realised error's
        if batch is None:
            return np.concatenate([step_averages(grids, t, x) for x in self.series_um_s2])
        return (step_averages(grids[i:i + batch], t, x) for x in self.series_um_s2
                for i in range(0, grids.shape[0], batch))


def window_covariance(arcs: ErrorArcs, nodes_s, shift_s: float = SHIFT_S) -> np.ndarray:
    """``Sigma_n`` (``3K x 3K``, row ``3k + axis``) on the step grid ``nodes_s``: the mean of
    ``v v^T`` over the windows (see the module docstring), in-plane (radial and along-track
    jointly) and cross-track, their cross terms zero.

    The zero is physics, not only thrift: to first order the cross-track error moves the
    trajectory out of plane and the in-plane errors in plane, and the windows' sample cross
    terms between the two are noise that the fit would exploit (a 6 h arc at 350 km SSO: a
    predicted radial x cross-track thrust term of -0.0102 (um/s^2)^2 against a realised
    +0.0014, the error bar 2x optimistic).
    """
    K = np.asarray(nodes_s).size - 1
    from inference.noise.sliding_moments import sliding_moments

    sliding = sliding_moments(arcs, nodes_s, shift_s)
    if sliding is not None:
        S = sliding
        S[:, :2, :, 2] = 0.0
        S[:, 2, :, :2] = 0.0
    else:
        ip, ct, n = np.zeros((2 * K, 2 * K)), np.zeros((K, K)), 0
        for w in arcs.windows(nodes_s, shift_s, batch=_WINDOW_BATCH):  # memory: one batch of windows at a time
            v = w[:, :, :2].reshape(w.shape[0], -1)
            ip += v.T @ v
            ct += w[:, :, 2].T @ w[:, :, 2]
            n += w.shape[0]
        S = np.zeros((K, 3, K, 3))
        S[:, :2, :, :2] = (ip / n).reshape(K, 2, K, 2)
        S[:, 2, :, 2] = ct / n
    S = S.reshape(3 * K, 3 * K)
    return 0.5 * (S + S.T)


_WINDOW_BATCH = 1024
"""Windows held at once while the covariance is summed (a 24 h grid of 60 s steps: 35 MB a batch)."""


def union_grid(grids, tol_s: float = 1e-6) -> np.ndarray:
    """The increasing union of step grids (nodes closer than ``tol_s`` taken as one)."""
    t = np.sort(np.concatenate([np.asarray(g, dtype=float).reshape(-1) for g in grids]))
    return t[np.concatenate([[True], np.diff(t) > tol_s])]


def coarsen_steps(S_fine: np.ndarray, fine_nodes_s, nodes_s, tol_s: float = 1e-6) -> np.ndarray:
    """``Sigma_n`` on the step grid ``nodes_s`` from the one on a finer grid that holds every
    node of it: a step's average is the length-weighted mean of the fine steps it covers, so
    ``Sigma = B Sigma_fine B^T`` exactly (rows ``3k + axis`` as :func:`window_covariance`).

    ``B`` is applied as a gather of the rows and columns of the steps that are one fine step and
    weighted sums for the few that hold several (3-4x faster than a sparse product on a day of
    60 s steps; a step of one fine step is taken as it is, where the product scales it by its
    length ratio, 1 to rounding).

    Raises:
        ValueError: a node of ``nodes_s`` is not on the fine grid.
    """
    fine = np.asarray(fine_nodes_s, dtype=float)
    nodes = np.asarray(nodes_s, dtype=float)
    pos = np.searchsorted(fine, nodes - tol_s)
    if np.any(pos >= fine.size) or np.any(np.abs(fine[np.minimum(pos, fine.size - 1)] - nodes) > tol_s):
        raise ValueError("nodes_s: every node must lie on the fine grid")
    K, Kf = nodes.size - 1, fine.size - 1
    if K == Kf:
        return S_fine
    h = np.diff(fine)
    steps = [np.arange(pos[k], pos[k + 1]) for k in range(K)]  # the fine steps of each step
    weights = [h[u] / (nodes[k + 1] - nodes[k]) for k, u in enumerate(steps)]
    several = [k for k in range(K) if steps[k].size != 1]
    rows = (3 * pos[:-1, None] + np.arange(3)).reshape(-1)

    def gather(X, axis: int):  # the steps' rows (columns): a fine step's own, or its fine steps' weighted sum
        out = np.take(X, rows, axis=axis)
        for k in several:
            acc = 0.0
            for u, wu in zip(steps[k], weights[k]):
                acc = acc + wu * (X[3 * u:3 * u + 3] if axis == 0 else X[:, 3 * u:3 * u + 3])
            if axis == 0:
                out[3 * k:3 * k + 3] = acc
            else:
                out[:, 3 * k:3 * k + 3] = acc
        return out

    out = gather(gather(np.asarray(S_fine), 0), 1)
    return 0.5 * (out + out.T)


def covariance_factor(S: np.ndarray) -> np.ndarray:
    """``F`` with ``F F^T = S`` (``S`` symmetric positive semi-definite): a Cholesky factor with
    a jitter of 1e-10 of the mean variance, or the eigen-decomposition's where that fails."""
    S = np.asarray(S, dtype=float)
    jitter = 1e-10 * max(float(np.trace(S)) / max(S.shape[0], 1), 1e-300)
    try:
        return np.linalg.cholesky(S + jitter * np.eye(S.shape[0]))
    except np.linalg.LinAlgError:
        lam, U = np.linalg.eigh(S)
        return U * np.sqrt(np.clip(lam, 0.0, None))


@lru_cache(maxsize=8)
def _load(path: str, mtime_ns: int) -> ErrorArcs:
    return ErrorArcs.load(path)


def scenario_error_arcs(scenario) -> ErrorArcs | None:
    """The scenario's ``inference.error_series`` (read once per file version), or None (the kernel)."""
    path = scenario.inference.error_series
    if not path:
        return None
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"scenario '{scenario.name}': inference.error_series = {path!r}: no such file "
                                "(written by kernel = 'empirical' into the kernel cache)")
    return _load(str(p), p.stat().st_mtime_ns)


@lru_cache(maxsize=4)
def _covariance(path: str, mtime_ns: int, nodes: tuple) -> np.ndarray:
    S = window_covariance(_load(path, mtime_ns), np.array(nodes))
    S.setflags(write=False)  # shared between callers
    return S


def scenario_covariance(scenario, nodes_s) -> np.ndarray | None:
    """:func:`window_covariance` of the scenario's ``error_series`` on the step grid ``nodes_s``,
    computed once per file version and grid (the samples of a study share it: 4 s for a 16 h
    arc of 60 s steps), read-only; None without ``error_series``.  A grid longer than the
    calibration's windows (a long arc calibrated on chunks) gets the block-diagonal covariance
    of its :func:`chunk_bounds` chunks, the chained model of :mod:`inference.estimation.chained`."""
    arcs = scenario_error_arcs(scenario)
    if arcs is None:
        return None
    p = Path(scenario.inference.error_series)
    nodes = np.asarray(nodes_s, dtype=float)
    if arcs.window_s is not None and nodes[-1] - nodes[0] > arcs.window_s + 1e-6:
        bounds = chunk_bounds(nodes, arcs.window_s / 3600.0)
        S = np.zeros((3 * (nodes.size - 1),) * 2)
        for b0, b1 in zip(bounds[:-1], bounds[1:]):
            S[3 * b0:3 * b1, 3 * b0:3 * b1] = scenario_covariance(scenario, nodes[b0:b1 + 1] - nodes[b0])
        S.setflags(write=False)
        return S
    return _covariance(str(p), p.stat().st_mtime_ns, tuple(float(x) for x in nodes))
