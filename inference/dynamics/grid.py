"""The fixed-step integration grid of the Eq. 9 dynamics (seed 000) through every
measurement time and thrust switch.

The grid nodes are t = 0, every measurement time and every thrust-segment start/end up to
the last measurement; each interval between consecutive nodes is cut into
``ceil(dt / step_s)`` equal Runge-Kutta steps (so steps are <= ``step_s``).  Measurement
times are therefore grid nodes (no interpolation error) and thrust switches fall on step
boundaries (the method keeps its order across them).

Example:
    >>> g = integration_grid([600.0, 1000.0], [[0.0, 300.0]], 60.0)
    >>> g.n_steps, g.nodes_s[g.measurement_index].tolist(), int(g.thrust_on.sum())
    (17, [600.0, 1000.0], 5)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from oed.measurements import check_times
from oed.results import plain

__all__ = ["DEFAULT_STEP_S", "IntegrationGrid", "integration_grid"]

DEFAULT_STEP_S = 60.0
"""Default maximum step (s) of the default DOP853 + ``gauss2`` integrator: 0.013 m from
brahe's RKN12(10) degree-30 arc over 16 h (0.06 m at 90 s, 0.28 m at 120 s); see
benchmarks/bench_propagation.py."""

_NODE_TOL_S = 1e-6


@dataclass(frozen=True)
class IntegrationGrid:
    """Fixed-step grid: ``nodes_s`` (K+1,), ``step_s`` (K,), ``thrust_on`` (K, n_seg) of
    0/1 and ``measurement_index`` (m,) = node index of each measurement time."""

    nodes_s: np.ndarray
    step_s: np.ndarray
    thrust_on: np.ndarray
    measurement_index: np.ndarray

    @property
    def n_steps(self) -> int:
        return int(self.step_s.size)


def integration_grid(measurement_times_s, segments_s, step_s: float) -> IntegrationGrid:
    """Build the fixed-step grid through every measurement time and thrust switch.

    Args:
        measurement_times_s: measurement times (s since the epoch), strictly increasing,
            >= 0 (:func:`oed.measurements.check_times`).
        segments_s: thrust-on intervals ``(n_seg, 2)`` (s).
        step_s: maximum step (s), > 0.

    Returns:
        :class:`IntegrationGrid` ending at the last measurement time.
    """
    t_meas = check_times(measurement_times_s, "measurement_times_s")
    if isinstance(step_s, bool) or not (isinstance(step_s, (int, float)) and math.isfinite(step_s) and step_s > 0):
        raise ValueError(f"step_s: expected a positive step in seconds, got {plain(step_s)}")
    seg = np.asarray(segments_s, dtype=float).reshape(-1, 2)
    if not np.all(np.isfinite(seg)) or np.any(seg[:, 1] <= seg[:, 0]):
        raise ValueError(f"segments_s: expected [start, end] pairs with end > start, got {seg.tolist()}")
    t_end = float(t_meas[-1])
    cand = np.concatenate([[0.0], t_meas, seg.ravel()])
    cand = np.sort(cand[(cand >= 0.0) & (cand <= t_end)])
    keep = np.concatenate([[True], np.diff(cand) > _NODE_TOL_S])
    key_nodes = cand[keep]
    if key_nodes.size < 2:  # a single measurement at t = 0: a zero-length grid
        key_nodes = np.array([0.0, 0.0])
    pieces = [key_nodes[:1]]
    for a, b in zip(key_nodes[:-1], key_nodes[1:]):
        n = max(1, math.ceil((b - a) / step_s - 1e-9))
        pieces.append(np.linspace(a, b, n + 1)[1:])
    nodes = np.concatenate(pieces)
    h = np.diff(nodes)
    mid = 0.5 * (nodes[:-1] + nodes[1:])
    on = ((mid[:, None] >= seg[None, :, 0]) & (mid[:, None] < seg[None, :, 1])).astype(float)
    idx = np.minimum(np.searchsorted(nodes, t_meas - _NODE_TOL_S), nodes.size - 1)
    for arr in (nodes, h, on, idx):
        arr.setflags(write=False)
    return IntegrationGrid(nodes, h, on, idx)
