"""Constraint region q(x, gamma | p1, p2, r) of the four-pin gripper (paper Eq. 6).

The object, at orientation ``gamma`` and offset ``x`` along the palms, is squeezed by the
closing palms: palm 1 (pins f1, f2 at abscissae ``a, b = r/2 -+ p1/2``) comes down from
+y, palm 2 (f3, f4 at ``c, d = -r/2 -+ p2/2``) comes up from -y, and each stops when one
of its pins (a disc of radius ``rho``) touches the cross-section. With the object rotated
by gamma about its frame origin (not yet translated), let

* ``U_gamma(u)`` = the largest y of the polygon dilated by rho on the vertical line x = u,
* ``L_gamma(u)`` = the smallest such y (so ``L_gamma(u) = -U_{gamma+pi}(-u)``).

A pin at abscissa e of {G} meets the object translated by x at ``u = e - x``, so

    q(x, gamma) = max(U(a - x), U(b - x)) - min(L(c - x), L(d - x))
    y(x, gamma) = -(max U + min L) / 2

(y eliminated: the object's y that puts the palm lines at +-q/2). ``U`` is the upper
envelope of the outward edge offsets (segments) and of the vertex arcs of the dilation,
both restricted to upward-facing pieces, which is exact. :class:`Silhouette` tabulates U
once per object on a periodic (gamma, u) grid (every region is then 4 interpolated table
look-ups per cell) and evaluates U exactly at any (gamma, u) for contact-exact queries.

Cells where a palm misses the object, or where q < q_min (the palms close past it), are
*escaped* (``NaN``); cells with q > q_max (the palms cannot open that wide) are walls
(``+inf``). Lengths in metres, angles in radians.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fourpin import config
from fourpin.gripper import GripperSpec, default_spec
from fourpin.planar import wrap_angle

# Sentinel height (m) of an envelope where the vertical line misses the dilated object.
_MISS = 10.0


def pin_abscissae(p1: float, p2: float, r: float) -> np.ndarray:
    """Abscissae [a, b, c, d] (m, in {G}) of pins f1..f4 for palm spreads p1, p2 and offset r."""
    return np.array([r / 2 - p1 / 2, r / 2 + p1 / 2, -r / 2 - p2 / 2, -r / 2 + p2 / 2])


@dataclass(frozen=True)
class Region:
    """q over a periodic (gamma, x) grid for one gripper setting (p1, p2, r).

    ``q[i, j]`` (m) is the palm-line distance with the object at ``gammas[i]`` (rad, a
    uniform grid over [0, 2 pi)) and ``xs[j]`` (m); ``NaN`` marks escaped cells, ``+inf``
    walls (module docstring). ``y[i, j]`` is the eliminated object y (m).
    """

    p1: float
    p2: float
    r: float
    gammas: np.ndarray
    xs: np.ndarray
    q: np.ndarray
    y: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """Boolean (G, X) mask of cells where the gripper holds the object (finite q)."""
        return np.isfinite(self.q)

    def cell(self, x: float, gamma: float) -> tuple[int, int]:
        """Grid indices (i, j) of the cell nearest to (x, gamma), gamma taken mod 2 pi."""
        n = len(self.gammas)
        step = 2 * np.pi / n
        i = int(np.round(np.mod(gamma - self.gammas[0], 2 * np.pi) / step)) % n
        dx = self.xs[1] - self.xs[0] if len(self.xs) > 1 else 1.0
        j = int(np.clip(np.round((x - self.xs[0]) / dx), 0, len(self.xs) - 1))
        return i, j

    def global_min(self) -> tuple[float, float, float] | None:
        """(q*, x, gamma) of the lowest valid cell, or None when no cell holds the object."""
        v = np.where(self.valid, self.q, np.inf)
        k = int(np.argmin(v))
        if not np.isfinite(v.flat[k]):
            return None
        i, j = np.unravel_index(k, v.shape)
        return float(v.flat[k]), float(self.xs[j]), float(self.gammas[i])


class Silhouette:
    """Per-object envelope tables U(gamma, u) of the pin-dilated cross-section.

    Built once per object (vectorised over orientations, edge offsets and vertex arcs);
    :meth:`region` then evaluates any gripper setting by table look-ups and
    :meth:`close` computes q and y exactly (no grid) at given poses.
    """

    def __init__(self, polygon: np.ndarray, spec: GripperSpec | None = None,
                 gamma_step: float | None = None, du: float | None = None,
                 tables: bool = True) -> None:
        """Tabulate the envelopes of ``polygon`` ((N, 2) CCW, m; see ``polygon.as_polygon``).

        ``gamma_step`` (rad) and ``du`` (m) default to ``config/planner.yaml``; 2 pi /
        gamma_step must round to an even number of steps. ``tables`` False skips the
        tables: only the exact envelopes (:meth:`upper_exact`, :meth:`close`) then work.
        """
        cfg = config.load("planner")["silhouette"]
        self.spec = spec or default_spec()
        self.rho = float(self.spec.pin_radius)
        v = np.asarray(polygon, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
            raise ValueError(f"polygon must be an (N >= 3, 2) array, got shape {v.shape}")
        self.polygon = v
        step = np.deg2rad(cfg["gamma_step_deg"]) if gamma_step is None else float(gamma_step)
        n_g = int(round(2 * np.pi / step))
        if n_g < 4 or n_g % 2:
            raise ValueError(f"gamma step {step} rad must divide 2 pi into an even number")
        self.du = float(cfg["du"] if du is None else du)
        self.gammas = np.arange(n_g) * (2 * np.pi / n_g)
        self.n_half = int(np.ceil((np.linalg.norm(v, axis=1).max() + self.rho) / self.du)) + 1
        self.width = self.n_half * self.du              # tables cover u in [-width, width]
        self._prepare_pieces()
        self.tables = bool(tables)
        if not tables:
            return
        self.upper = self._tabulate()                   # (G, 2 n_half + 1)
        # L_gamma(u) = -U_{gamma + pi}(-u): the lower envelope for free.
        self.lower = -np.roll(self.upper, -n_g // 2, axis=0)[:, ::-1]
        # Padded copies: any pin abscissa of the ranges, over any x window of
        # :meth:`pin_envelopes`, is a strided view of these (no gather).
        r_hi = max(abs(v) for v in self.spec.ranges["r"])
        reach = max(self.spec.ranges["p1"][1], self.spec.ranges["p2"][1]) + r_hi
        self._pad = int(np.ceil(reach / self.du)) + 64
        pad = ((0, 0), (self._pad, self._pad))
        self._upper_pad = np.pad(self.upper, pad, constant_values=-_MISS)
        self._lower_pad = np.pad(self.lower, pad, constant_values=_MISS)

    def strides(self, gamma_step: float, x_step: float) -> tuple[int, int]:
        """(gamma stride, x stride) of these tables nearest to a grid of ``gamma_step`` rad x
        ``x_step`` m (at least 1; the gamma stride divides the table's orientations)."""
        n_g = len(self.gammas)
        gs = max(1, int(round(gamma_step / (2 * np.pi / n_g))))
        while n_g % gs:
            gs -= 1
        return gs, max(1, int(round(x_step / self.du)))

    # -- geometry of the dilation ------------------------------------------------------
    def _prepare_pieces(self) -> None:
        """Outward edge offsets and convex-vertex normal cones in the object frame."""
        v, rho = self.polygon, self.rho
        e = np.roll(v, -1, axis=0) - v
        n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
        self._seg0 = v + rho * n                        # edge k offset: seg0[k] -> seg1[k]
        self._seg1 = np.roll(v, -1, axis=0) + rho * n
        self._nrm = n
        n_prev = np.roll(n, 1, axis=0)                  # normal of the edge ending at vertex k
        cross = n_prev[:, 0] * n[:, 1] - n_prev[:, 1] * n[:, 0]
        dot = np.einsum("ij,ij->i", n_prev, n)
        convex = cross > 0
        self._arc_c = v[convex]                         # reflex vertices add no arc
        self._arc_phi = np.arctan2(n_prev[convex, 1], n_prev[convex, 0])
        self._arc_turn = np.arctan2(cross[convex], dot[convex])

    @staticmethod
    def _rot(p: np.ndarray, c: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotate (K, 2) object points by angles with cos c, sin s (M, 1) -> x, y (M, K)."""
        return c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]

    def _arc_span(self, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Upward part [lo, hi] (rad, in [0, pi]) of each rotated convex-vertex normal cone."""
        phi = wrap_angle(self._arc_phi + g)
        return np.maximum(phi, 0.0), np.minimum(phi + self._arc_turn, np.pi)

    def _tabulate(self) -> np.ndarray:
        """U on the (gamma, u) grid by rasterising the upward pieces (max per cell)."""
        g = self.gammas[:, None]
        c, s = np.cos(g), np.sin(g)
        n_u = 2 * self.n_half + 1
        table = np.full(len(self.gammas) * n_u, -_MISS)
        rows = np.broadcast_to(np.arange(len(self.gammas))[:, None], (len(g), len(self._nrm)))
        # Edge offsets facing up (rotated normal y > 0): straight pieces of the boundary.
        px, py = self._rot(self._seg0, c, s)
        qx, qy = self._rot(self._seg1, c, s)
        up = s * self._nrm[:, 0] + c * self._nrm[:, 1] > 1e-12
        px, py, qx, qy = px[up], py[up], qx[up], qy[up]
        slope = (qy - py) / (qx - px)
        self._raster(table, rows[up], np.minimum(px, qx), np.maximum(px, qx), n_u,
                     lambda k, u: py[k] + (u - px[k]) * slope[k])
        # Convex-vertex arcs, restricted to the upward part of their normal cones.
        cx, cy = self._rot(self._arc_c, c, s)
        a_lo, a_hi = self._arc_span(g)
        ok = a_lo <= a_hi
        rho = self.rho
        x_lo, x_hi = (cx + rho * np.cos(a_hi))[ok], (cx + rho * np.cos(a_lo))[ok]
        cx, cy = cx[ok], cy[ok]
        rows = np.broadcast_to(np.arange(len(self.gammas))[:, None], ok.shape)
        self._raster(table, rows[ok], x_lo, x_hi, n_u,
                     lambda k, u: cy[k] + np.sqrt(np.maximum(rho**2 - (u - cx[k]) ** 2, 0.0)))
        return table.reshape(len(self.gammas), n_u)

    def _raster(self, table: np.ndarray, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                n_u: int, height: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> None:
        """Max-accumulate ``height(piece, u)`` into ``table`` for grid u in [lo, hi]."""
        u0, du = -self.width, self.du
        i0 = np.maximum(np.ceil((lo - u0) / du - 1e-9).astype(np.int64), 0)
        i1 = np.minimum(np.floor((hi - u0) / du + 1e-9).astype(np.int64), n_u - 1)
        cnt = np.maximum(i1 - i0 + 1, 0)
        total = int(cnt.sum())
        if total == 0:
            return
        k = np.repeat(np.arange(len(cnt)), cnt)
        start = np.cumsum(cnt) - cnt
        iu = i0[k] + (np.arange(total) - start[k])
        np.maximum.at(table, rows[k] * n_u + iu, height(k, u0 + iu * du))

    # -- exact envelopes -----------------------------------------------------------------
    def upper_exact(self, gammas: np.ndarray, us: np.ndarray) -> np.ndarray:
        """Exact U_gamma(u) (m) for (M,) orientations and (M, K) abscissae -> (M, K).

        ``-10`` where the vertical line misses the dilated object.
        """
        g = np.asarray(gammas, dtype=float).reshape(-1, 1)
        u = np.asarray(us, dtype=float)[:, :, None]                  # (M, K, 1)
        c, s = np.cos(g), np.sin(g)
        px, py = self._rot(self._seg0, c, s)
        qx, qy = self._rot(self._seg1, c, s)
        ny = s * self._nrm[:, 0] + c * self._nrm[:, 1]
        up = ny > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(up, (qy - py) / (qx - px), 0.0)
        lo, hi = np.minimum(px, qx)[:, None], np.maximum(px, qx)[:, None]
        inside = up[:, None] & (u >= lo) & (u <= hi)
        seg = np.where(inside, py[:, None] + (u - px[:, None]) * slope[:, None], -_MISS)
        best = seg.max(axis=2)
        if len(self._arc_c):
            cx, cy = self._rot(self._arc_c, c, s)
            a_lo, a_hi = self._arc_span(g)
            rho = self.rho
            x_lo = (cx + rho * np.cos(a_hi))[:, None]
            x_hi = (cx + rho * np.cos(a_lo))[:, None]
            ok = (a_lo <= a_hi)[:, None] & (u >= x_lo - 1e-12) & (u <= x_hi + 1e-12)
            h = cy[:, None] + np.sqrt(np.maximum(rho**2 - (u - cx[:, None]) ** 2, 0.0))
            best = np.maximum(best, np.where(ok, h, -_MISS).max(axis=2))
        return best

    def close(self, p1: float, p2: float, r: float, x: np.ndarray | float,
              gamma: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Exact (q, y) (m) of closing the palms on the object at poses (x, gamma).

        ``x`` and ``gamma`` broadcast together; q is NaN where a palm misses the object
        (no range check here: see :meth:`classify`).
        """
        x, gamma = np.broadcast_arrays(np.asarray(x, float), np.asarray(gamma, float))
        shape = x.shape
        x, gamma = x.ravel(), gamma.ravel()
        a, b, c, d = pin_abscissae(p1, p2, r)
        m = len(x)
        us = np.concatenate([np.stack([a - x, b - x], axis=1),
                             np.stack([x - c, x - d], axis=1)])      # lower via -U(g+pi, -u)
        env = self.upper_exact(np.concatenate([gamma, gamma + np.pi]), us)
        top = env[:m].max(axis=1)
        bottom = -env[m:].max(axis=1)
        miss = (top < -1.0) | (bottom > 1.0)
        q = np.where(miss, np.nan, top - bottom)
        y = np.where(miss, np.nan, -(top + bottom) / 2)
        return q.reshape(shape), y.reshape(shape)

    def classify(self, q: np.ndarray) -> np.ndarray:
        """Apply the gripper's q range: NaN below q_min (escaped), +inf above q_max (wall)."""
        q_min, q_max = self.spec.ranges["q"]
        q = np.where(q < q_min - 1e-9, np.nan, q)
        return np.where(q > q_max + 1e-9, np.inf, q)

    # -- regions ----------------------------------------------------------------------
    def region(self, p1: float, p2: float, r: float, gamma_stride: int = 1,
               x_stride: int = 1) -> Region:
        """The constraint region on every ``gamma_stride``-th table orientation and an x grid
        of step ``x_stride * du`` (x_j = j * step) covering every pose both palms can touch,
        plus an escaped margin. Pin abscissae are linearly interpolated in the tables.
        """
        xs, (ua, ub, lc, ld) = self.pin_envelopes(p1, p2, r, gamma_stride, x_stride)
        top, bottom = np.maximum(ua, ub), np.minimum(lc, ld)
        miss = (top < -1.0) | (bottom > 1.0)
        q = self.classify(np.where(miss, np.nan, top - bottom))
        y = np.where(miss, np.nan, -(top + bottom) / 2)
        return Region(float(p1), float(p2), float(r), self.gammas[::gamma_stride], xs, q, y)

    def pin_envelopes(self, p1: float, p2: float, r: float, gamma_stride: int = 1,
                      x_stride: int = 1, interpolate: bool = True
                      ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """x grid (X,) and the four pins' envelope heights (G', X) each (m): U at f1, f2 and
        L at f3, f4 (+-10 where a pin misses), on the grid of :meth:`region`; linear in u
        (nearest at the silhouette's rims), or the nearest table column when not
        ``interpolate`` (then views of the tables, read-only).
        """
        if not self.tables:
            raise ValueError("this silhouette has no tables (built with tables=False): "
                             "only upper_exact and close work on it")
        if gamma_stride < 1 or x_stride < 1 or len(self.gammas) % gamma_stride:
            raise ValueError(f"strides must be positive and gamma_stride must divide "
                             f"{len(self.gammas)}: got {gamma_stride}, {x_stride}")
        a, b, c, d = pin_abscissae(p1, p2, r)
        dx = x_stride * self.du
        w = self.width
        j_lo = int(np.floor((max(a, c) - w) / dx)) - 2
        j_hi = int(np.ceil((min(b, d) + w) / dx)) + 2
        j = np.arange(j_lo, max(j_hi, j_lo) + 1)
        env = tuple(self._lookup(tab, e, j, gamma_stride, x_stride, interpolate)
                    for tab, e in ((self._upper_pad, a), (self._upper_pad, b),
                                   (self._lower_pad, c), (self._lower_pad, d)))
        return j * dx, env

    def _lookup(self, table: np.ndarray, e: float, j: np.ndarray, gamma_stride: int,
                x_stride: int, interpolate: bool) -> np.ndarray:
        """Padded-table value at u = e - x_j for every gamma_stride-th row (module docstring)."""
        s = (e + self.width) / self.du + self._pad
        i0 = int(np.floor(s)) if interpolate else int(np.round(s))
        start, stop = i0 - j[0] * x_stride, i0 - j[-1] * x_stride - 1
        if stop < 0 or start + 1 >= table.shape[1]:
            raise ValueError(f"pin abscissa {e:.4f} m is outside the gripper's reach")
        va = table[::gamma_stride, start:stop:-x_stride]
        if not interpolate:
            return va
        vb = table[::gamma_stride, start + 1:stop + 1:-x_stride]
        t = s - i0
        hit = (np.abs(va) < 1.0) & (np.abs(vb) < 1.0)
        return np.where(hit, va + t * (vb - va), va if t < 0.5 else vb)
