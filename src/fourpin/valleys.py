"""Valleys of a constraint region: local minima of q(x, gamma) and their depths.

A valley is a basin of steepest descent on the (gamma, x) grid (8-neighbourhood, gamma
periodic). Its **depth** is its topological persistence, adapted to the cylinder and to
escape (all lengths in metres):

    depth = (lowest level at which its sublevel component {q <= level} either merges with
             an older (lower) basin, reaches an escaped cell, or winds once around the
             gamma circle) - (its minimum q)

Escaped cells (NaN: a palm misses the object or q < q_min) form one sink deeper than any
valley: sliding the object out of the gripper is an escape. Winding around gamma means
the object can turn a full revolution without the palms opening further than that level
(a disc, or the ring of a rotationally symmetric shape): such a valley confines nothing
beyond that level, so a disc has no deep valley. Walls (+inf: q > q_max) are impassable.
Ties in q are broken by a fixed total order, so a plateau yields one minimum of depth 0
per plateau piece. A basin that never dies (no escape, no winding, no lower basin) gets
the region's full finite range as its depth.

The global valley is the valid local minimum of lowest q (``Valley.is_global``).
Algorithm: steepest-descent pointers and pointer doubling (vectorised) label the basins
and their windings; the lowest saddle between adjacent basins is a vectorised reduction;
a union-find with winding potentials over the small basin graph (Kruskal order) gives
the deaths.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fourpin.region import Region

# Forward half of the 8-neighbourhood (d_gamma, d_x); the other half is its mirror.
_FORWARD = ((0, 1), (1, -1), (1, 0), (1, 1))
_ALL = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


@dataclass(frozen=True)
class Valley:
    """A local minimum of the region: grid cell (i, j), pose (x, gamma), q and depth (m)."""

    i: int
    j: int
    x: float
    gamma: float
    q: float
    depth: float
    is_global: bool


@dataclass
class ValleyMap:
    """Basins of one region: the valleys (deepest first) and each cell's basin minimum."""

    region: Region
    valleys: list[Valley]
    root: np.ndarray = field(repr=False)   # (G, X) flat index of each cell's basin minimum

    @property
    def global_valley(self) -> Valley | None:
        """The valley of lowest q (None when the region has no valid local minimum)."""
        return next((v for v in self.valleys if v.is_global), None)

    def descend(self, i: int, j: int) -> tuple[int, int] | None:
        """Cell of the local minimum that steepest descent reaches from cell (i, j).

        None when the start cell is escaped or a wall, or its descent escapes.
        """
        k = int(self.root[i, j])
        if k < 0:
            return None
        gi, gj = np.unravel_index(k, self.root.shape)
        return int(gi), int(gj)


def _ordered_values(q: np.ndarray) -> np.ndarray:
    """Values for ordering: escaped cells -inf, walls +inf, valid cells q."""
    return np.where(np.isnan(q), -np.inf, q)


def _shift(a: np.ndarray, di: int, dj: int, fill: float) -> np.ndarray:
    """Array of a[i + di, j + dj] (periodic in i, ``fill`` outside the x range)."""
    out = np.roll(a, -di, axis=0)
    if dj == 0:
        return out
    res = np.full_like(out, fill)
    if dj > 0:
        res[:, :-dj] = out[:, dj:]
    else:
        res[:, -dj:] = out[:, :dj]
    return res


def local_minima(region: Region, tie_tol: float | None = None) -> np.ndarray:
    """Boolean (G, X) mask of valid cells no 8-neighbour of which is lower (escaped = lower).

    With ``tie_tol`` None, equal neighbours do not disqualify a cell (a plateau keeps all
    its cells). With ``tie_tol`` (m), neighbours within it count as equal and ties go to
    the lower flat index, so a plateau keeps (about) one cell.
    """
    v = _ordered_values(region.q)
    ok = np.isfinite(v)
    idx = np.arange(v.size).reshape(v.shape)
    for di, dj in _ALL:
        nb = _shift(v, di, dj, np.inf)
        if tie_tol is None:
            ok &= nb >= v
            continue
        with np.errstate(invalid="ignore"):            # inf - inf: not a tie
            tie = np.abs(nb - v) <= tie_tol
        ok &= (nb > v + tie_tol) | (tie & (_shift(idx, di, dj, v.size) > idx))
    return ok


def analyse(region: Region) -> ValleyMap:
    """Label the basins of ``region`` and compute every valley's depth (module docstring)."""
    q = region.q
    n_g, n_x = q.shape
    v = _ordered_values(q)
    flat_v = v.ravel()
    rank = np.empty(v.size, dtype=np.int64)
    rank[np.argsort(flat_v, kind="stable")] = np.arange(v.size)
    rank = rank.reshape(v.shape)
    valid = np.isfinite(v)
    escaped = np.isneginf(v)
    idx = np.arange(v.size).reshape(v.shape)
    # Steepest descent: each valid cell points at its lowest-ranked neighbour (or itself).
    best_rank, ptr, step = rank.copy(), idx.copy(), np.zeros(v.shape, dtype=np.int64)
    big = np.iinfo(np.int64).max
    for di, dj in _ALL:
        r_n = _shift(rank, di, dj, big)
        better = valid & (r_n < best_rank)
        best_rank = np.where(better, r_n, best_rank)
        ptr = np.where(better, _shift(idx, di, dj, -1), ptr)
        step = np.where(better, di, step)
    ptr, step = ptr.ravel(), step.ravel()
    while True:                                       # pointer doubling to the roots
        nxt = ptr[ptr]
        if np.array_equal(nxt, ptr):
            break
        step = step + step[ptr]
        ptr = nxt
    root = np.where(valid.ravel() & ~escaped.ravel()[ptr], ptr, -1)
    minima = np.flatnonzero(valid.ravel() & (ptr == np.arange(v.size)))
    # Basin labels: 0 = sink (escaped), 1..M = minima in rank order.
    minima = minima[np.argsort(rank.ravel()[minima])]
    label = np.full(v.size, -1, dtype=np.int64)
    label[minima] = np.arange(1, len(minima) + 1)
    lab = np.where(escaped.ravel() | (valid.ravel() & escaped.ravel()[ptr]), 0,
                   np.where(valid.ravel(), label[ptr], -1))
    gmin = np.zeros(len(minima) + 1, dtype=np.int64)
    gmin[1:] = minima // n_x
    # unwrapped gamma index of each cell, its basin minimum at its canonical row
    pos = np.where(lab > 0, gmin[np.maximum(lab, 0)] - step, 0)
    edges = _basin_edges(lab.reshape(v.shape), pos.reshape(v.shape), v, n_g)
    depth = _persistence(flat_v[minima], edges, v[valid & ~escaped])
    valleys = []
    g_order = np.argsort(flat_v[minima], kind="stable")
    glob = int(g_order[0]) if len(minima) else -1
    for k, cell in enumerate(minima):
        i, j = divmod(int(cell), n_x)
        valleys.append(Valley(i, j, float(region.xs[j]), float(region.gammas[i]),
                              float(flat_v[cell]), float(depth[k]), k == glob))
    valleys.sort(key=lambda val: (-val.depth, val.q))
    return ValleyMap(region, valleys, root.reshape(v.shape))


def _basin_edges(lab: np.ndarray, pos: np.ndarray, v: np.ndarray, n_g: int) -> np.ndarray:
    """Lowest crossing (a, b, winding, level) between adjacent basins, sorted by level.

    Self-edges (a == b) with a nonzero winding are kept: a basin that closes around gamma.
    """
    parts = []
    for di, dj in _FORWARD:
        lb = _shift(lab, di, dj, -1)
        pb = _shift(pos, di, dj, 0)
        vb = _shift(v, di, dj, np.inf)
        a_ok, b_ok = lab >= 0, lb >= 0
        la, pa = lab, pos
        # winding of b's basin copy adjacent to a's canonical copy
        k = np.where((la > 0) & (lb > 0), np.round((pa + di - pb) / n_g), 0).astype(np.int64)
        keep = a_ok & b_ok & ((la != lb) | (k != 0)) & ~((la == 0) & (lb == 0))
        w = np.maximum(v, vb)
        parts.append(np.stack([la[keep], lb[keep], k[keep]], axis=1).astype(float))
        parts.append(w[keep][:, None])
    if sum(p.shape[0] for p in parts[::2]) == 0:
        return np.zeros((0, 4))
    e = np.concatenate([np.concatenate(parts[0::2]), np.concatenate(parts[1::2])], axis=1)
    swap = e[:, 0] > e[:, 1]
    e[swap, 0], e[swap, 1] = e[swap, 1], e[swap, 0].copy()
    e[swap, 2] = -e[swap, 2]
    order = np.lexsort((e[:, 3], e[:, 2], e[:, 1], e[:, 0]))
    e = e[order]
    first = np.ones(len(e), dtype=bool)
    first[1:] = np.any(e[1:, :3] != e[:-1, :3], axis=1)
    e = e[first]
    return e[np.argsort(e[:, 3], kind="stable")]


def _persistence(min_q: np.ndarray, edges: np.ndarray, finite_q: np.ndarray) -> np.ndarray:
    """Depth of each basin 1..M (minima in rank order) by Kruskal over the basin graph."""
    m = len(min_q)
    parent = list(range(m + 1))
    pot = [0] * (m + 1)                 # winding of a node's copy relative to its parent
    sinklike = [False] * (m + 1)
    sinklike[0] = True
    death = np.full(m, np.nan)

    def find(a: int) -> tuple[int, int]:
        w = 0
        path = []
        while parent[a] != a:
            path.append(a)
            w += pot[a]
            a = parent[a]
        acc = w                          # compress: every node on the path -> root
        for node in path:
            p_old = pot[node]
            parent[node], pot[node] = a, acc
            acc -= p_old
        return a, w

    for a_f, b_f, k_f, level in edges:
        a, b, k = int(a_f), int(b_f), int(k_f)
        ra, wa = find(a)
        rb, wb = find(b)
        if ra == rb:
            if not sinklike[ra] and wa + k != wb:
                death[ra - 1] = level - min_q[ra - 1]
                sinklike[ra] = True
            continue
        if sinklike[ra] and sinklike[rb]:
            keep, gone = ra, rb
        elif sinklike[ra] or (not sinklike[rb] and ra < rb):
            keep, gone = ra, rb          # labels are in rank order: smaller = older
        else:
            keep, gone = rb, ra
        if not sinklike[gone]:
            death[gone - 1] = level - min_q[gone - 1]
        # attach gone's root under keep's root with a consistent winding
        if keep == ra:
            parent[rb], pot[rb] = ra, wa + k - wb
        else:
            parent[ra], pot[ra] = rb, wb - k - wa
        sinklike[keep] = sinklike[keep] or sinklike[gone]
    span = float(finite_q.max() - finite_q.min()) if finite_q.size else 0.0
    return np.where(np.isnan(death), span, death)
