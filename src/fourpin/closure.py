"""First-order planar form closure of point contacts (Trinkle's LP and a closed form).

A contact i at point p_i with unit inward normal n_i (the direction the pin pushes the
object) has the wrench ``w_i = (n_i, ((p_i - c) x n_i) / L)``, with c the contacts'
centroid and L their RMS distance from it (torque made a force; positive row scalings do
not change closure). The grasp matrix ``G = [w_1 ... w_k]`` (3 x k) is first-order form
closure iff its columns positively span R^3: rank G = 3 and some ``x > 0`` has
``G x = 0``.

* :func:`form_closure_lp` (Trinkle 1992): maximise d subject to ``G x = 0``,
  ``sum x = 1``, ``x_i >= d``; closure iff ``d* > tol`` and rank 3.
* :func:`form_closure_exact`, four contacts: the null space of a rank-3 3x4 G is spanned
  by the signed 3x3 minors ``c_i = (-1)^i det(G without column i)``; closure iff the c_i
  all have the same strict sign, with the same margin ``min c / sum c > tol`` as the LP
  (for a 1-D null space the LP optimum is exactly that ratio).

Lengths in metres; normals need not be normalised (they are normalised here).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from fourpin import config
from fourpin import polygon as P


def _tol() -> float:
    """Closure tolerance of ``config/planner.yaml``."""
    return float(config.load("planner")["closure_tol"])


def wrench_matrix(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Grasp matrices (..., 3, k) of (..., k, 2) contact points and (..., k, 2) normals."""
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    if p.shape != n.shape or p.shape[-1] != 2 or p.ndim < 2:
        raise ValueError(f"points and normals must both have shape (..., k, 2), "
                         f"got {p.shape} and {n.shape}")
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    if np.any(norm <= 0) or not np.all(np.isfinite(norm)):
        raise ValueError("contact normals must be finite and nonzero")
    n = n / norm
    rel = p - p.mean(axis=-2, keepdims=True)
    scale = np.sqrt(np.mean(np.sum(rel**2, axis=-1), axis=-1))[..., None]
    scale = np.where(scale > 0, scale, 1.0)
    torque = (rel[..., 0] * n[..., 1] - rel[..., 1] * n[..., 0]) / scale
    return np.stack([n[..., 0], n[..., 1], torque], axis=-2)


def null_cofactors(g: np.ndarray) -> np.ndarray:
    """Signed 3x3 minors ``c_i = (-1)^i det(G_{-i})`` (..., 4) of (..., 3, 4) matrices: G c = 0."""
    g = np.asarray(g, dtype=float)
    if g.shape[-2:] != (3, 4):
        raise ValueError(f"expected (..., 3, 4) grasp matrices, got {g.shape}")
    cols = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]
    minors = np.stack([np.linalg.det(g[..., :, c]) for c in cols], axis=-1)
    return minors * np.array([1.0, -1.0, 1.0, -1.0])


def closure_margin_exact(g: np.ndarray) -> np.ndarray:
    """``min c / sum c`` (..., ) of the sign-normalised null cofactors; -1 where rank < 3.

    Positive iff the 1-D null vector is strictly positive; equals the LP optimum d*.
    """
    c = null_cofactors(g)
    norm = np.linalg.norm(c, axis=-1)
    col = np.linalg.norm(g, axis=-2).prod(axis=-1) ** 0.75      # scale of a 3x3 minor
    total = c.sum(axis=-1)
    sign = np.where(total >= 0, 1.0, -1.0)[..., None]
    c = c * sign
    with np.errstate(divide="ignore", invalid="ignore"):
        margin = c.min(axis=-1) / c.sum(axis=-1)
    full_rank = norm > 1e-9 * np.maximum(col, 1e-300)
    return np.where(full_rank & np.isfinite(margin), margin, -1.0)


def form_closure_exact(points: np.ndarray, normals: np.ndarray,
                       tol: float | None = None) -> np.ndarray | bool:
    """Closed-form first-order form closure of four contacts ((..., 4, 2) each) -> bool."""
    g = wrench_matrix(points, normals)
    if g.shape[-1] != 4:
        raise ValueError(f"the closed form needs exactly 4 contacts, got {g.shape[-1]}")
    ok = closure_margin_exact(g) > (_tol() if tol is None else tol)
    return bool(ok) if ok.ndim == 0 else ok


def lp_margin(g: np.ndarray) -> float:
    """Trinkle's LP optimum d* for one (3, k) grasp matrix; -1 when rank G < 3."""
    g = np.asarray(g, dtype=float)
    k = g.shape[1]
    s = np.linalg.svd(g, compute_uv=False)
    if s[-1] <= 1e-9 * max(s[0], 1e-300):
        return -1.0
    # variables (x_1..x_k, d): maximise d; G x = 0, sum x = 1, d - x_i <= 0
    cost = np.zeros(k + 1)
    cost[-1] = -1.0
    a_eq = np.zeros((4, k + 1))
    a_eq[:3, :k] = g
    a_eq[3, :k] = 1.0
    b_eq = np.array([0.0, 0.0, 0.0, 1.0])
    a_ub = np.hstack([-np.eye(k), np.ones((k, 1))])
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(k), A_eq=a_eq, b_eq=b_eq,
                  bounds=[(0, None)] * k + [(None, 1.0)], method="highs")
    return float(res.x[-1]) if res.status == 0 else -1.0


def form_closure_lp(points: np.ndarray, normals: np.ndarray, tol: float | None = None) -> bool:
    """First-order form closure of k contacts ((k, 2) points, (k, 2) normals) by Trinkle's LP."""
    return lp_margin(wrench_matrix(points, normals)) > (_tol() if tol is None else tol)


def is_form_closure(contact_points: np.ndarray, normals: np.ndarray,
                    method: str = "exact") -> bool:
    """First-order form closure of planar contacts: ``method`` "exact" (4 contacts) or "lp"."""
    if method == "exact":
        return bool(form_closure_exact(contact_points, normals))
    if method == "lp":
        return form_closure_lp(contact_points, normals)
    raise ValueError(f"unknown closure method {method!r}; use 'exact' or 'lp'")


def pins_form_closure(polygon: np.ndarray, pins: np.ndarray, touches: np.ndarray) -> bool:
    """First-order form closure (Trinkle's LP) of round pins at reported contact points.

    ``pins`` (k, 2) are the pin centres and ``touches`` (m, 2) the points where something
    (a simulation) reports them touching, both in the polygon's frame (m). A reported
    point names only the edge it lies on (the nearest) and its pin (the nearest centre):
    the contact is that edge's point nearest to the pin centre and the pin pushes along
    centre -> contact (a disc's normal, on the edge or at its end vertex), so noise in
    where along an edge a contact is reported cannot tilt its normal. A pin in a concave
    corner is reported on both of its edges. Fewer than four contacts are never a planar
    form closure.
    """
    pins = np.asarray(pins, dtype=float).reshape(-1, 2)
    touches = np.asarray(touches, dtype=float).reshape(-1, 2)
    if len(touches) < 4 or not len(pins):
        return False
    _, _, edge = P.nearest_boundary(polygon, touches)
    centre = pins[np.argmin(np.linalg.norm(touches[:, None] - pins[None], axis=-1), axis=1)]
    v = np.asarray(polygon, dtype=float)
    a, b = v[edge], np.roll(v, -1, axis=0)[edge]
    t = np.clip(np.sum((centre - a) * (b - a), axis=1) / np.sum((b - a) ** 2, axis=1), 0, 1)
    contact = a + t[:, None] * (b - a)
    return form_closure_lp(contact, contact - centre)
