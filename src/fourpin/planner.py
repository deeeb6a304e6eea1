"""Synthetic form-closure grasp planner (the paper's baseline [12], our learning oracle).

Search of the gripper space (p1, p2, r) and of each setting's constraint-region valleys:

1. **Coarse sweep** over a grid of (p1, p2, r) (``config/planner.yaml``; a finer grid
   when the first finds nothing; p1 <= p2 only, as swapping the palms is a half turn),
   each region on
   a coarse (gamma, x) grid built from the object's silhouette tables. Candidates are
   cells that are the minimum of their (2k+1)^2 window, where both pins of each palm
   touch to within the grid's resolution (a four-contact corner), scored by a lower
   bound of the valley depth: the lowest q on the window's boundary ring minus the
   minimum (any escape from a window minimum crosses that ring).
2. **Verification** of the best candidates: exact refinement of the contact
   (:meth:`GraspScorer.refine`), all four pins touching to ``exact_tol`` (1 um),
   closed-form form closure, and robustness: with pins ``robust_margin`` thinner the
   valley must still end in a closure within ``robust_shift`` (a fit finer than the
   physics' contacts and the camera is no grasp).
3. **Refinement** of the best verified grasp by a coordinate search in (p1, p2, r) with a
   halving step, following its valley, kept only when verified and deeper.

The result is the verified grasp with the deepest valley (margin against breaking), or
None when no candidate in the ranges is a form closure. Lengths in metres, angles in rad.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter

from fourpin import config
from fourpin.gqs import GraspScorer
from fourpin.gripper import GripperParams, pins_from_params
from fourpin.planar import wrap_angle
from fourpin.polygon import inverse_transform_points, signed_distance


@dataclass(frozen=True)
class PlannedGrasp:
    """A planned grasp: parameters, object pose (x, y, gamma) in {G}, pins (object frame)."""

    params: GripperParams
    pose: tuple[float, float, float]
    pins: np.ndarray
    gqs: float
    form_closure: bool
    planning_time_s: float
    depth: float
    pin_radius: float

    def to_json(self) -> dict:
        """The contract's ``fourpin plan --json`` object."""
        x, y, g = self.pose
        p = self.params
        return {"p1": p.p1, "p2": p.p2, "q": p.q, "r": p.r,
                "pose": {"x": x, "y": y, "gamma": g},
                "pins": [[float(a), float(b)] for a, b in self.pins],
                "pin_radius": self.pin_radius, "gqs": self.gqs,
                "form_closure": self.form_closure, "planning_time_s": self.planning_time_s}


@dataclass(frozen=True)
class _Candidate:
    """A (verified or not) grasp candidate with its depth lower bound (m)."""

    depth: float
    p1: float
    p2: float
    r: float
    x: float
    gamma: float


class _Search:
    """One object's planning state: the scorer and the coarse-grid settings."""

    def __init__(self, scorer: GraspScorer, fine: bool = False,
                 robust: GraspScorer | None = None) -> None:
        full = config.load("planner")
        cfg = full["planner"]
        self.scorer, self.robust = scorer, robust
        self.robust_shift = np.array(cfg["robust_shift"], dtype=float)
        self.sil = scorer.silhouette
        # the coarse grid in rad and m (strides of the default tables), on these tables
        tab = full["silhouette"]
        self.gs, self.xs = self.sil.strides(
            np.deg2rad(tab["gamma_step_deg"]) * int(cfg["coarse_gamma_stride"]),
            float(tab["du"]) * int(cfg["coarse_x_stride"]))
        self.k = int(cfg["window"])
        self.n_cand = int(cfg["candidates"])
        self.rounds = int(cfg["refine_rounds"])
        self.min_depth = float(cfg["min_depth"])
        self.exact_tol = float(cfg["exact_tol"])
        self.dx = self.xs * self.sil.du
        self.dg = (self.sil.gammas[1] - self.sil.gammas[0]) * self.gs
        # both pins of a palm touch within the grid: one coarse cell of motion
        self.touch_tol = self.dx + self.dg * self.sil.width
        ring = np.ones((2 * self.k + 1,) * 2, dtype=bool)
        ring[1:-1, 1:-1] = False
        self.ring = np.nonzero(ring)[0] - self.k, np.nonzero(ring)[1] - self.k
        spec = scorer.spec
        self.ranges = spec.ranges
        self.q_lo, self.q_hi = spec.ranges["q"]
        n_p, n_r = ((int(cfg["fallback_p_values"]), int(cfg["fallback_r_values"])) if fine
                    else (int(cfg["p_values"]), int(cfg["r_values"])))
        self.p1s = np.linspace(*spec.ranges["p1"], n_p)
        self.p2s = np.linspace(*spec.ranges["p2"], n_p)
        self.rs = np.linspace(*spec.ranges["r"], n_r)

    def minima(self, p1: float, p2: float, r: float) -> tuple[np.ndarray, ...]:
        """Coarse window minima of a setting: (depth bound, x, gamma) arrays."""
        xs, (ua, ub, lc, ld) = self.sil.pin_envelopes(p1, p2, r, self.gs, self.xs, False)
        q = np.maximum(ua, ub) - np.minimum(lc, ld)
        # escaped (a palm misses: |q| > 1, or q < q_min) -> -inf, walls (q > q_max) -> inf
        v = np.where(q < self.q_lo, -np.inf, np.where(q > self.q_hi, np.inf, q))
        mode = ("wrap", "nearest")
        is_min = (v == minimum_filter(v, size=2 * self.k + 1, mode=mode)) & np.isfinite(v)
        touch = (np.abs(ua - ub) < self.touch_tol) & (np.abs(lc - ld) < self.touch_tol)
        cand = is_min & touch
        if not cand.any():
            return np.zeros(0), np.zeros(0), np.zeros(0)
        i, j = np.nonzero(cand)
        ri = (i[:, None] + self.ring[0]) % v.shape[0]
        rj = np.clip(j[:, None] + self.ring[1], 0, v.shape[1] - 1)
        depth = v[ri, rj].min(axis=1) - v[i, j]
        keep = depth > 0
        gam = self.sil.gammas[::self.gs]
        return depth[keep], xs[j[keep]], gam[i[keep]]

    def verify(self, c: _Candidate, fast: bool = False) -> _Candidate | None:
        """Refine a candidate to exact contact; the candidate at that pose if it is a form
        closure with all pins on the contour, else None. ``fast`` tries the Newton corner
        (:meth:`GraspScorer.snap`) first, and the stencil search where it is no grasp."""
        snapped = self.scorer.snap(c.p1, c.p2, c.r, c.x, c.gamma) if fast else None
        if snapped is not None:
            done = self._verified(c, *snapped)
            if done is not None:
                return done
        x, g = self.scorer.refine(c.p1, c.p2, c.r, c.x, c.gamma, hx=self.dx, hg=self.dg)
        return self._verified(c, x, g)

    def _verified(self, c: _Candidate, x: float, g: float) -> _Candidate | None:
        """``c`` at the exact pose (x, gamma) if it is a form closure there with all pins
        touching to ``exact_tol``, else None."""
        sc = self.scorer
        q, y = sc.close(c.p1, c.p2, c.r, x, g)
        q_lo, q_hi = self.ranges["q"]
        if not np.isfinite(q) or not q_lo <= q <= q_hi:
            return None
        params = np.array([c.p1, c.p2, q, c.r])
        on, _, pins, fc = sc.contacts(params, (x, y, g))
        if not (on.all() and fc):
            return None
        # planned grasps touch exactly, not just within the reward's contact tolerance
        gap = np.abs(signed_distance(sc.polygon, pins) - sc.spec.pin_radius)
        if gap.max() > self.exact_tol:
            return None
        if self.robust is not None and not self._robust(c, x, g):
            return None
        return _Candidate(c.depth, c.p1, c.p2, c.r, x, g)

    def _robust(self, c: _Candidate, x: float, g: float) -> bool:
        """Whether the valley at (x, g) survives thinner pins (``self.robust``): from there
        the thin pins' squeeze must end in a form closure within ``robust_shift``. A valley
        that needs a fit finer than the physics and the camera hold (an end of a bar wedged
        between two pins by 0.06 mm, measured) vanishes: the object slips through."""
        rs = self.robust
        snapped = rs.snap(c.p1, c.p2, c.r, x, g)     # the thin pins' corner, else a search
        xr, gr = snapped if snapped is not None else rs.refine(
            c.p1, c.p2, c.r, x, g, hx=self.robust_shift[0] / 4,
            hg=np.deg2rad(self.robust_shift[1]) / 4, precision=2e-6)
        dg = abs(float(wrap_angle(gr - g)))
        if abs(xr - x) > self.robust_shift[0] or dg > np.deg2rad(self.robust_shift[1]):
            return False
        q, y = rs.close(c.p1, c.p2, c.r, xr, gr)
        if not np.isfinite(q) or not self.q_lo <= q <= self.q_hi:
            return False
        if snapped is not None:     # a four-contact corner at a local minimum of q
            return True
        on, _, _, fc = rs.contacts(np.array([c.p1, c.p2, q, c.r]), (xr, y, gr))
        return bool(on.all() and fc)

    def coarse(self) -> list[_Candidate]:
        """All coarse candidates over the (p1, p2, r) grid, deepest first."""
        out = []
        # (p2, p1, r) is (p1, p2, r) turned by pi: q(x, gamma) = q'(-x, gamma + pi), the
        # same valleys; with equal p ranges only p1 <= p2 is swept.
        same = np.array_equal(self.p1s, self.p2s)
        for a, p1 in enumerate(self.p1s):
            for p2 in self.p2s[a:] if same else self.p2s:
                for r in self.rs:
                    depth, x, g = self.minima(p1, p2, r)
                    out.extend(_Candidate(float(d), float(p1), float(p2), float(r),
                                          float(a), float(b))
                               for d, a, b in zip(depth, x, g, strict=True))
        out.sort(key=lambda c: -c.depth)
        return out

    def follow(self, best: _Candidate, p1: float, p2: float, r: float) -> _Candidate | None:
        """The candidate of setting (p1, p2, r) nearest to ``best``'s valley (within 3 cells)."""
        depth, x, g = self.minima(p1, p2, r)
        if not len(depth):
            return None
        dg = np.abs(wrap_angle(g - best.gamma)) / self.dg
        dist = np.maximum(np.abs(x - best.x) / self.dx, dg)
        k = int(np.argmin(dist))
        if dist[k] > 3:
            return None
        return _Candidate(float(depth[k]), p1, p2, r, float(x[k]), float(g[k]))

    def refine_params(self, best: _Candidate) -> _Candidate:
        """Coordinate search in (p1, p2, r) around ``best`` with a halving step."""
        steps = np.array([self.p1s[1] - self.p1s[0], self.p2s[1] - self.p2s[0],
                          self.rs[1] - self.rs[0]]) / 2
        lo = np.array([self.ranges[n][0] for n in ("p1", "p2", "r")])
        hi = np.array([self.ranges[n][1] for n in ("p1", "p2", "r")])
        for _ in range(self.rounds):
            for axis in range(3):
                for sign in (-1.0, 1.0):
                    p = np.array([best.p1, best.p2, best.r])
                    p[axis] = np.clip(p[axis] + sign * steps[axis], lo[axis], hi[axis])
                    c = self.follow(best, *(float(v) for v in p))
                    if c is None or c.depth <= best.depth:
                        continue
                    c = self.verify(c)
                    if c is not None:
                        best = c
            steps = steps / 2
        return best


def plan(polygon: np.ndarray, scorer: GraspScorer | None = None) -> PlannedGrasp | None:
    """Best form-closure grasp of a cross-section (object frame, m), or None if none exists.

    ``scorer`` (a :class:`GraspScorer` of the same polygon) reuses its silhouette tables.
    """
    t0 = time.perf_counter()
    scorer = scorer or GraspScorer(polygon)
    robust = robust_scorer(scorer)
    best = None
    for fine in (False, True):                 # a finer (p1, p2, r) grid if nothing found
        search = _Search(scorer, fine, robust)
        best = next((v for v in map(search.verify, search.coarse()[:search.n_cand])
                     if v is not None and v.depth >= search.min_depth), None)
        if best is not None:
            break
    if best is None:
        return None
    return _planned(scorer, search.refine_params(best), t0)


def aim(polygon: np.ndarray, settings: np.ndarray,
        scorer: GraspScorer | None = None) -> PlannedGrasp | None:
    """The planner's search restricted to given gripper settings, e.g. a learned policy's
    proposals: the deepest verified form-closure grasp over ``settings`` ((K, 3): p1, p2,
    r in m), at its valley's bottom, or None.

    For each setting the coarse valley candidates are refined to exact contact in order of
    their depth bound (at most ``planner.aim_candidates``) and the first form closure at
    least ``min_depth`` deep is its grasp; no (p1, p2, r) sweep, no refinement of the
    setting. ``scorer`` (a :class:`GraspScorer` of the same polygon) reuses its tables.
    """
    t0 = time.perf_counter()
    scorer = scorer or GraspScorer(polygon)
    search = _Search(scorer, robust=robust_scorer(scorer))
    tries = int(config.load("planner")["planner"]["aim_candidates"])
    best = None
    for p1, p2, r in np.asarray(settings, dtype=float).reshape(-1, 3):
        p1, p2, r = float(p1), float(p2), float(r)
        depth, x, g = search.minima(p1, p2, r)
        for k in np.argsort(-depth, kind="stable")[:tries]:
            c = search.verify(_Candidate(float(depth[k]), p1, p2, r, float(x[k]), float(g[k])),
                              fast=True)
            if c is not None and c.depth >= search.min_depth:
                if best is None or c.depth > best.depth:
                    best = c
                break
    return None if best is None else _planned(scorer, best, t0, score=False)


def robust_scorer(scorer: GraspScorer) -> GraspScorer | None:
    """The scorer of the valleys' robustness test: ``scorer`` with pins thinner by
    ``planner.robust_margin`` (m); None when that is 0."""
    margin = float(config.load("planner")["planner"]["robust_margin"])
    return scorer.thinned(margin) if margin > 0 else None


def _planned(scorer: GraspScorer, best: _Candidate, t0: float,
             score: bool = True) -> PlannedGrasp:
    """The :class:`PlannedGrasp` of a verified candidate (q and y closed exactly); its
    ``gqs`` is Eq. 5 when ``score``, else NaN (the global valley q* costs a region)."""
    q, y = scorer.close(best.p1, best.p2, best.r, best.x, best.gamma)
    params = GripperParams(best.p1, best.p2, float(q), best.r)
    pose = (float(best.x), float(y), float(best.gamma))
    gqs = scorer.evaluate(params, pose).gqs if score else float("nan")
    pins = inverse_transform_points(pins_from_params(params.as_array()), *pose)
    return PlannedGrasp(params, pose, pins, float(gqs), True, time.perf_counter() - t0,
                        float(best.depth), float(scorer.spec.pin_radius))
