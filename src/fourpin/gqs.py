"""Grasp quality score and reward (paper Eq. 5) with per-object caches.

For gripper parameters (p1, p2, q, r) and the object's pose (x, y, gamma) in {G}:

* pin i is **on the contour** when ``l_i = | d_i - rho | <= tol`` (``d_i`` the signed
  distance of its centre to the cross-section, rho the pin radius, ``tol`` =
  ``contact_tol`` of ``config/planner.yaml``, 0.1 mm); ``distances[i] = l_i`` for a pin
  off the contour (its gap, or its penetration depth), 0 on it;
* **reward** ``R = -sum_i distances[i]`` if any pin is off the contour, else
  ``R = f_GQS``, with

      f_GQS = [form closure] + min(1, q* / q)

  where ``[form closure]`` is 1 for a first-order form closure of the four contacts
  (:mod:`fourpin.closure`, closed form) and 0 otherwise, q the palm-line distance, and
  q* the q of the region's global valley (its lowest local minimum, refined to exact
  contact) for the same (p1, p2, r). So f_GQS > 1 exactly for form-closure grasps,
  f = 2 at the global valley, other valleys score 1 + q*/q_sub in (1, 2), and
  non-closure contact configurations score q*/q in [0, 1]. ``gqs`` is f_GQS (0 when a
  pin is off the contour). R is continuous in the pin positions on the off-contour
  branch and along the all-on-contour set between closure changes; it jumps when the
  last pin touches and by 1 where closure appears (``docs/gqs.md``).

:class:`GraspScorer` holds the object's :class:`~fourpin.region.Silhouette` (built once)
and an LRU cache of regions per (p1, p2, r); ``close``, ``settle`` and ``evaluate`` are
then look-ups plus a few exact envelope evaluations. Lengths in metres, angles in rad.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np

from fourpin import config
from fourpin import polygon as P
from fourpin.closure import form_closure_exact
from fourpin.gripper import GripperParams, GripperSpec, default_spec, pins_from_params
from fourpin.lru import LruCache
from fourpin.region import Region, Silhouette, pin_abscissae
from fourpin.valleys import ValleyMap, analyse, local_minima


@dataclass(frozen=True)
class GraspEvaluation:
    """Eq. 5 for one grasp: reward, f_GQS, closure, per-pin contact state (m, object frame)."""

    reward: float
    gqs: float
    form_closure: bool
    on_contour: np.ndarray
    distances: np.ndarray
    pins: np.ndarray

    def to_json(self) -> dict:
        """The contract's ``fourpin gqs --json`` object."""
        return {"reward": float(self.reward), "gqs": float(self.gqs),
                "form_closure": bool(self.form_closure),
                "on_contour": [bool(b) for b in self.on_contour],
                "distances": [float(d) for d in self.distances],
                "pins": [[float(a), float(b)] for a, b in self.pins]}


@dataclass
class _Entry:
    """Cached per-(p1, p2, r) data: the region and (lazily) its q* and valley map."""

    region: Region
    q_star: float | None = None
    q_star_done: bool = False
    valleys: ValleyMap | None = None


class GraspScorer:
    """Per-object GQS, closing and settling (module docstring); caches per object and setting."""

    def __init__(self, polygon: np.ndarray, spec: GripperSpec | None = None,
                 gamma_step: float | None = None, du: float | None = None, *,
                 validated: bool = False) -> None:
        """Validate ``polygon`` (object frame, m) and tabulate its silhouette.

        ``gamma_step`` (rad) and ``du`` (m) are the silhouette tables' steps (default
        ``config/planner.yaml``); the default region grid keeps its size in rad and m.
        ``validated``: ``polygon`` is what :func:`fourpin.polygon.as_polygon` returned for
        this ``spec`` (the check is not repeated; it costs ~1 ms of a plan).
        """
        self.spec = spec or default_spec()
        self.polygon = (np.asarray(polygon, dtype=float) if validated
                        else P.as_polygon(polygon, spec=self.spec))
        cfg = config.load("planner")
        self.contact_tol = float(cfg["contact_tol"])
        self.silhouette = Silhouette(self.polygon, self.spec, gamma_step, du)
        self._strides = self.silhouette.strides(
            np.deg2rad(cfg["silhouette"]["gamma_step_deg"]) * cfg["region"]["gamma_stride"],
            cfg["silhouette"]["du"] * cfg["region"]["x_stride"])
        self._round = float(cfg["gqs_round"])
        self._size = int(cfg["gqs_cache_size"])
        self._q_star_tries = int(cfg["q_star_tries"])
        self._cache: LruCache[tuple[int, int, int], _Entry] = LruCache(self._size)
        self._thinned: dict[float, GraspScorer] = {}

    def thinned(self, margin: float) -> GraspScorer:
        """A scorer of the same (validated) cross-section whose pins are ``margin`` m
        thinner, for the valleys' robustness test of :mod:`fourpin.planner`: it answers
        the exact queries only (:meth:`close`, :meth:`snap`, :meth:`refine` with explicit
        steps, :meth:`contacts`), as its silhouette has no tables."""
        key = float(margin)
        if key not in self._thinned:           # kept: the tables cost a silhouette
            out = copy.copy(self)
            out.spec = replace(self.spec, pin_radius=self.spec.pin_radius - key)
            sil = self.silhouette
            out.silhouette = Silhouette(self.polygon, out.spec,
                                        float(sil.gammas[1] - sil.gammas[0]), sil.du,
                                        tables=False)
            out._cache, out._thinned = LruCache(self._size), {}
            self._thinned[key] = out
        return self._thinned[key]

    # -- caches -----------------------------------------------------------------------
    def clear_cache(self) -> None:
        """Drop the per-setting cache (regions, valleys); the silhouette is kept."""
        self._cache.clear()

    def _entry(self, p1: float, p2: float, r: float) -> _Entry:
        """LRU entry of the setting (rounded to ``gqs_round``), computed on a miss."""
        key = tuple(int(round(v / self._round)) for v in (p1, p2, r))
        return self._cache.get(key, lambda: _Entry(self.silhouette.region(p1, p2, r,
                                                                          *self._strides)))

    def _q_star(self, reg: Region) -> float | None:
        """q of the region's global form-closure valley, refined to exact contact.

        Local minima are tried in ascending q; those where both pins of each palm touch
        (within one grid cell of motion) are refined and tested for closure; the first
        form closure wins. Without one: the lowest local minimum's q; None without minima.
        """
        mins = local_minima(reg, tie_tol=1e-9)
        if not mins.any():
            return None
        i, j = np.nonzero(mins)
        order = np.argsort(reg.q[i, j], kind="stable")
        i, j = i[order], j[order]
        lowest = float(reg.q[i[0], j[0]])
        p1, p2, r = reg.p1, reg.p2, reg.r
        a, b, c, d = pin_abscissae(p1, p2, r)
        xs, gs = reg.xs[j], reg.gammas[i]
        env = self.silhouette.upper_exact(
            np.concatenate([gs, gs + np.pi]),
            np.concatenate([np.stack([a - xs, b - xs], 1), np.stack([xs - c, xs - d], 1)]))
        n = len(xs)
        cell = (reg.xs[1] - reg.xs[0]) + (reg.gammas[1] - reg.gammas[0]) * self.silhouette.width
        touch = (np.abs(env[:n, 0] - env[:n, 1]) < cell) & (np.abs(env[n:, 0] - env[n:, 1]) < cell)
        tried: list[int] = []
        n_g = len(reg.gammas)
        for k in np.flatnonzero(touch):
            if len(tried) == self._q_star_tries:
                break
            near = [t for t in tried if abs(j[t] - j[k]) <= 3
                    and min((i[t] - i[k]) % n_g, (i[k] - i[t]) % n_g) <= 3]
            if near:                                   # the same valley, already refined
                continue
            tried.append(k)
            x, g = self.refine(p1, p2, r, float(xs[k]), float(gs[k]), precision=1e-5)
            q, y = self.silhouette.close(p1, p2, r, x, g)
            if np.isfinite(q) and self.contacts(np.array([p1, p2, q, r]), (x, y, g))[3]:
                return float(q)
        return lowest

    def region(self, p1: float, p2: float, r: float) -> Region:
        """The constraint region of (p1, p2, r) on the configured grid (cached)."""
        return self._entry(p1, p2, r).region

    def valleys(self, p1: float, p2: float, r: float) -> ValleyMap:
        """The valleys (with depths) of the setting's region (cached)."""
        e = self._entry(p1, p2, r)
        if e.valleys is None:
            e.valleys = analyse(e.region)
        return e.valleys

    def q_star(self, p1: float, p2: float, r: float) -> float | None:
        """q (m) of the global valley of (p1, p2, r), or None when the region has no valley."""
        e = self._entry(p1, p2, r)
        if not e.q_star_done:
            e.q_star, e.q_star_done = self._q_star(e.region), True
        return e.q_star

    # -- closing and settling -----------------------------------------------------------
    def close(self, p1: float, p2: float, r: float, x: float | np.ndarray,
              gamma: float | np.ndarray) -> tuple[float | np.ndarray, float | np.ndarray]:
        """Exact (q, y) (m) when the palms close on the object at (x, gamma) (rad).

        q is the palm-line distance when each palm touches, y the object's y in {G} that
        centres the grasp; NaN when a palm misses the object. Scalars in, floats out.
        """
        q, y = self.silhouette.close(p1, p2, r, x, gamma)
        if np.ndim(q) == 0:
            return float(q), float(y)
        return q, y

    def _q_exact(self, p1: float, p2: float, r: float, x: np.ndarray,
                 g: np.ndarray) -> np.ndarray:
        """Exact q with the gripper's range applied (NaN escaped -> +inf for minimising)."""
        q, _ = self.silhouette.close(p1, p2, r, x, g)
        q = self.silhouette.classify(q)
        return np.where(np.isfinite(q), q, np.inf)

    def refine(self, p1: float, p2: float, r: float, x: float, gamma: float,
               hx: float | None = None, hg: float | None = None,
               precision: float = 2e-7) -> tuple[float, float]:
        """Exact local minimum of q near (x, gamma): shrinking-stencil descent on the exact
        q, then Newton on the contact equations of a four-contact corner
        (U(a) = U(b), L(c) = L(d)) when that converges nearby and is not higher.
        ``hx`` (m) and ``hg`` (rad) are the initial steps (default: one grid cell); the
        stencil stops at an x step of ``precision`` (m).
        """
        sil = self.silhouette
        hx = sil.du * self._strides[1] if hx is None else hx
        hg = (sil.gammas[1] - sil.gammas[0]) * self._strides[0] if hg is None else hg
        off = np.array([-1.0, 0.0, 1.0])
        ox, og = np.meshgrid(off, off, indexing="ij")
        ox, og = ox.ravel(), og.ravel()
        best = float(self._q_exact(p1, p2, r, np.array([x]), np.array([gamma]))[0])
        x0 = x
        newton_tried = False
        for _ in range(80):
            qs = self._q_exact(p1, p2, r, x + hx * ox, gamma + hg * og)
            k = int(np.argmin(qs))
            if qs[k] < best - 1e-13:
                best, x, gamma = float(qs[k]), x + hx * ox[k], gamma + hg * og[k]
                continue
            hx, hg = hx / 2, hg / 2
            if hx < 2e-6 and not newton_tried:
                newton_tried = True
                xn, gn = self._corner(p1, p2, r, x, gamma)
                if xn is not None and abs(xn - x0) < 4 * sil.du * self._strides[1] + 1e-3:
                    qn = float(self._q_exact(p1, p2, r, np.array([xn]), np.array([gn]))[0])
                    if qn <= best + 1e-9:
                        return float(xn), float(np.mod(gn, 2 * np.pi))
            if hx < precision:
                break
        return float(x), float(np.mod(gamma, 2 * np.pi))

    def snap(self, p1: float, p2: float, r: float, x: float,
             gamma: float) -> tuple[float, float] | None:
        """The four-contact corner (U(a) = U(b), L(c) = L(d)) that Newton reaches from
        (x, gamma), when it is a local minimum of the exact q (no lower value 20 um /
        0.006 deg around it); else None (then :meth:`refine` searches). The fast path of
        aiming from a coarse valley cell."""
        xn, gn = self._corner(p1, p2, r, x, gamma)
        if xn is None:
            return None
        off = np.array([-1.0, 0.0, 1.0])
        ox, og = (a.ravel() for a in np.meshgrid(off * 2e-5, off * 1e-4, indexing="ij"))
        qs = self._q_exact(p1, p2, r, xn + ox, gn + og)
        if not np.isfinite(qs[4]) or np.any(qs < qs[4] - 1e-12):
            return None
        return float(xn), float(np.mod(gn, 2 * np.pi))

    def _corner(self, p1: float, p2: float, r: float, x: float,
                gamma: float) -> tuple[float | None, float]:
        """Newton solve of U(a - x) = U(b - x), L(c - x) = L(d - x) from (x, gamma)."""
        a, b, c, d = pin_abscissae(p1, p2, r)
        sil = self.silhouette

        def resid(xs: np.ndarray, gs: np.ndarray) -> np.ndarray:
            us = np.concatenate([np.stack([a - xs, b - xs], 1), np.stack([xs - c, xs - d], 1)])
            env = sil.upper_exact(np.concatenate([gs, gs + np.pi]), us)
            m = len(xs)
            return np.stack([env[:m, 0] - env[:m, 1], env[m:, 0] - env[m:, 1]], axis=1)

        h = 1e-7
        for _ in range(8):
            f = resid(np.array([x, x + h, x]), np.array([gamma, gamma, gamma + h]))
            if np.any(np.abs(f) > 1.0):
                return None, gamma
            if np.all(np.abs(f[0]) < 1e-10):
                return x, gamma
            jac = np.stack([(f[1] - f[0]) / h, (f[2] - f[0]) / h], axis=1)
            if abs(np.linalg.det(jac)) < 1e-12:
                return None, gamma
            dx, dg = np.linalg.solve(jac, -f[0])
            if abs(dx) > 2e-3 or abs(dg) > 0.05:
                return None, gamma
            x, gamma = x + dx, gamma + dg
        f = resid(np.array([x]), np.array([gamma]))
        return (x, gamma) if np.all(np.abs(f) < 1e-9) else (None, gamma)

    def settle(self, p1: float, p2: float, r: float, x: float,
               gamma: float) -> tuple[float, float]:
        """The pose (x, gamma) the closing squeeze drives the object to from (x, gamma).

        Steepest descent of q on the setting's grid from the start cell to its basin's
        local minimum, then :meth:`refine` to exact contact. A start where the palms
        miss the object is returned unchanged; a descent that escapes stops at the last
        held cell (the object slips out there).
        """
        reg = self.region(p1, p2, r)
        q = reg.q
        n_g, n_x = q.shape
        i, j = reg.cell(x, gamma)
        if not np.isfinite(q[i, j]):
            return float(x), float(np.mod(gamma, 2 * np.pi))
        while True:
            block = np.take(q, [(i - 1) % n_g, i, (i + 1) % n_g], axis=0)
            lo, hi = max(j - 1, 0), min(j + 2, n_x)
            win = np.where(np.isnan(block[:, lo:hi]), -np.inf, block[:, lo:hi])
            k = int(np.argmin(win))
            di, dj = divmod(k, hi - lo)
            if win[di, dj] >= q[i, j]:
                break
            if not np.isfinite(win[di, dj]):
                return float(reg.xs[j]), float(reg.gammas[i])
            i, j = (i + di - 1) % n_g, lo + dj
        return self.refine(p1, p2, r, float(reg.xs[j]), float(reg.gammas[i]))

    # -- Eq. 5 ------------------------------------------------------------------------
    def evaluate(self, params: GripperParams | np.ndarray,
                 pose: tuple[float, float, float] | np.ndarray) -> GraspEvaluation:
        """Eq. 5 for gripper ``params`` ([p1, p2, q, r] m) and object ``pose`` (x, y, gamma)."""
        p = params.as_array() if isinstance(params, GripperParams) else np.asarray(params, float)
        on, distances, pins, fc = self.contacts(p, pose)
        if not on.all():
            return GraspEvaluation(-float(distances.sum()), 0.0, False, on, distances, pins)
        p1, p2, q, r = (float(v) for v in p)
        q_star = self.q_star(p1, p2, r)
        ratio = 1.0 if q_star is None or q <= 0 else min(1.0, q_star / q)
        f = float(fc) + ratio
        return GraspEvaluation(f, f, fc, on, distances, pins)

    def contacts(self, params: np.ndarray, pose: tuple[float, float, float] | np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """Contact state of the pins: ``(on_contour (4,), distances (4,) m, pins (4, 2) m in
        the object frame, form_closure)``; closure is tested only when all four are on.
        """
        p = np.asarray(params, dtype=float)
        x, y, gamma = (float(v) for v in pose)
        if p.shape != (4,) or not np.all(np.isfinite(p)) or not np.isfinite([x, y, gamma]).all():
            raise ValueError(f"params must be 4 finite numbers and pose 3, got {p} and {pose}")
        pins = P.inverse_transform_points(pins_from_params(p), x, y, gamma)
        dist, closest, _ = P.nearest_boundary(self.polygon, pins)
        sd = np.where(P.contains(self.polygon, pins), -dist, dist)
        gap = np.abs(sd - self.spec.pin_radius)
        if not np.all(np.isfinite(gap)):
            raise ValueError(f"pose {pose} is too far from the gripper: pin distances overflow")
        on = gap <= self.contact_tol
        distances = np.where(on, 0.0, gap)
        fc = bool(on.all() and form_closure_exact(closest, closest - pins))
        return on, distances, pins, fc
