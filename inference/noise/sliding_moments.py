"""The mean outer product of the modelling error's windows at the cost of one pass over the lags
(:func:`inference.noise.empirical.window_covariance`'s fast path): the windows slide over the same
per-shift averages of each calibration arc, so the sum over the windows is a difference of prefix
sums of lag products, and the cells cut by nodes off the shifts (thrust switches) add their own
cross-correlations.
"""

from __future__ import annotations

import numpy as np

from inference.noise.empirical import step_averages

__all__ = ["MAX_CUT_CELLS", "sliding_moments"]

MAX_CUT_CELLS = 128
"""Above this many cells cut by nodes off the shifts, the windows are summed one by one (their cost
grows as the square of the cut cells here)."""
_LATTICE: dict = {}  # (id of the arcs, N, J, shift) -> (arcs, a, G): the last two


def _lattice_moments(arcs, N: int, J: int, shift_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The per-shift averages ``a`` ``(arcs, N + J - 1, 3)`` of every arc and their lag moments over
    ``N`` windows of ``J`` shift cells, ``G[i, :, i + d, :] = mean_s a_{s+i} a_{s+i+d}^T`` (a difference of
    prefix sums of the lag-d products), read-only.  They depend on the arcs and the window's length
    only: every chunk of a campaign, whatever its nodes, shares them (the last two are kept)."""
    key = (id(arcs), int(N), int(J), float(shift_s))
    hit = _LATTICE.get(key)
    if hit is not None and hit[0] is arcs:
        return hit[1], hit[2]
    t = np.arange(arcs.series_um_s2.shape[1]) * arcs.step_s
    grid = np.arange(N + J) * shift_s
    a = np.stack([step_averages(grid, t, x) for x in arcs.series_um_s2])  # (arcs, N + J - 1, 3)
    G = np.zeros((J, 3, J, 3))
    for d in range(J):
        prod = np.einsum("rti,rtj->tij", a[:, : a.shape[1] - d], a[:, d:])  # summed over the arcs
        P = np.concatenate([np.zeros((1, 3, 3)), np.cumsum(prod, axis=0)])
        block = P[N: N + J - d] - P[: J - d]                             # (J - d, 3, 3): G[i, :, i + d, :]
        i = np.arange(J - d)
        G[i, :, i + d, :] = block
        if d:
            G[i + d, :, i, :] = block.transpose(0, 2, 1)
    G /= arcs.series_um_s2.shape[0] * N
    a.setflags(write=False)
    G.setflags(write=False)
    while len(_LATTICE) >= 2:
        _LATTICE.pop(next(iter(_LATTICE)))
    _LATTICE[key] = (arcs, a, G)
    return a, G


def sliding_moments(arcs, nodes_s, shift_s: float) -> np.ndarray | None:
    """The mean of ``v v^T`` over the windows as :func:`window_covariance` sums it, ``(K, 3, K, 3)``,
    at the cost of one pass over the lags instead of one product per window.

    The windows slide over the same per-shift averages ``a_t`` of each arc.  Cut each window at
    its multiples of the shift and at the grid's nodes: a cell between two cuts lies in one shift
    cell ``j`` at the fractions ``(f_l, f_r)`` of it, and its average in the window that starts
    ``s`` shifts in is ``e_t`` at ``t = s + j`` of the sequence of averages over ``[(t + f_l) shift,
    (t + f_r) shift]`` (``a_t`` itself for a whole cell).  So ``sum_s v_s v_s^T = B M B^T`` (``B`` the
    length-weighted average of each step's cells) with ``M`` between two cells the lag product
    ``sum_s e_{s+i} e'_{s+i'}^T``: for whole cells ``G[i, i+d] = sum_s a_{s+i} a_{s+i+d}^T``, a
    difference of prefix sums of the lag-d products; for the few cells cut by a node off the
    shifts (a thrust switch), their cross-correlations with every cell.  None: arcs too short for
    the windows (:meth:`ErrorArcs.windows` says so).
    """
    from scipy.signal import correlate

    nodes = np.asarray(nodes_s, dtype=float).reshape(-1)
    if nodes.size < 2 or np.any(np.diff(nodes) <= 0) or not shift_s > 0:
        return None
    rel = nodes - nodes[0]
    span = rel[-1]
    window = span if arcs.window_s is None else arcs.window_s
    room = arcs.duration_s - window
    if room < -1e-9 or span > window + 1e-6:
        arcs.windows(nodes_s, shift_s)  # its error names the mismatch
    N = np.arange(0.0, max(room, 0.0) + 1e-9, shift_s).size    # windows per arc
    J = int(np.ceil(span / shift_s - 1e-6))                     # shift cells the grid touches
    t = np.arange(arcs.series_um_s2.shape[1]) * arcs.step_s
    grid = np.arange(N + J) * shift_s
    if grid[-1] > t[-1] + 1e-9:
        return None
    # the cells: the grid cut at the shifts and at its nodes (nodes within 1e-6 s of a shift are on it)
    lattice = np.arange(J + 1) * shift_s
    near = np.abs(rel[:, None] - lattice[None, :]) <= 1e-6 * shift_s
    off_nodes = rel[~near.any(axis=1)]
    cuts = np.unique(np.concatenate([lattice[lattice <= span + 1e-6], off_nodes]))
    cuts[-1] = span
    cell_j = np.minimum(np.floor(cuts[:-1] / shift_s + 1e-9).astype(int), J - 1)
    f_l = cuts[:-1] / shift_s - cell_j
    f_r = cuts[1:] / shift_s - cell_j
    whole = (f_l < 1e-9) & (f_r > 1 - 1e-9)
    a, G = _lattice_moments(arcs, N, J, shift_s)
    n_arcs = arcs.series_um_s2.shape[0]
    K = nodes.size - 1
    pos = np.searchsorted(cuts, rel - 1e-6 * shift_s)  # each node's cut
    if whole.all():
        if J == K:
            return G.copy()
        B = np.zeros((K, J))
        for k in range(K):
            B[k, pos[k]: pos[k + 1]] = 1.0 / (pos[k + 1] - pos[k])
        return np.einsum("kp,piqj,lq->kilj", B, G, B, optimize=True)
    cut_cells = np.nonzero(~whole)[0]
    if cut_cells.size > MAX_CUT_CELLS:  # nodes off the shifts all over (fixes at arbitrary seconds)
        return None
    # each cut cell's sequence of averages over its part of every shift cell, in its window slot
    e = {}
    for c in cut_cells:
        g2 = np.stack([grid[:-1] + f_l[c] * shift_s, grid[:-1] + f_r[c] * shift_s], axis=1)
        e[c] = np.stack([step_averages(g2, t, x)[:, 0] for x in arcs.series_um_s2])  # (arcs, N + J - 1, 3)
    n_cells = cuts.size - 1
    M = np.zeros((n_cells, 3, n_cells, 3))
    w_idx = np.nonzero(whole)[0]
    M[np.ix_(w_idx, range(3), w_idx, range(3))] = G[np.ix_(cell_j[w_idx], range(3), cell_j[w_idx], range(3))]
    for c in cut_cells:
        x = e[c][:, cell_j[c]: cell_j[c] + N]                     # (arcs, N, 3): the cut cell in each window
        corr = np.zeros((J, 3, 3))                                # sum_s x_s a_{s + j'}^T for every shift cell j'
        for r in range(n_arcs):
            for i in range(3):
                for q in range(3):
                    corr[:, i, q] += correlate(a[r, :, q], x[r, :, i], mode="valid", method="fft")[:J]
        corr /= n_arcs * N
        M[c, :, w_idx, :] = corr[cell_j[w_idx]]
        M[w_idx, :, c, :] = corr[cell_j[w_idx]].transpose(0, 2, 1)
    X = np.stack([e[c][:, cell_j[c]: cell_j[c] + N] for c in cut_cells])   # (cut, arcs, N, 3)
    X = X.transpose(0, 3, 1, 2).reshape(3 * cut_cells.size, -1)
    M[np.ix_(cut_cells, range(3), cut_cells, range(3))] = (X @ X.T / (n_arcs * N)).reshape(
        cut_cells.size, 3, cut_cells.size, 3)
    import scipy.sparse as sp

    length = np.diff(cuts)
    step_of = np.repeat(np.arange(K), np.diff(pos))             # each cell's step
    B = sp.csr_matrix((length / np.bincount(step_of, weights=length)[step_of], (step_of, np.arange(n_cells))),
                      shape=(K, n_cells))
    T = (B @ M.reshape(n_cells, -1)).reshape(K, 3, n_cells, 3)  # sum over the first cell
    U = (B @ T.transpose(2, 0, 1, 3).reshape(n_cells, -1)).reshape(K, K, 3, 3)  # [l, k, i, j]
    return np.ascontiguousarray(U.transpose(1, 2, 0, 3))
