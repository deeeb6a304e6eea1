"""Make the figures of ``docs/gqs.md``: ``python docs/make_gqs_figures.py``.

Writes ``docs/figures/gqs_path.png`` (Eq. 5 along a path through the valleys of the
X shape, and along a pin moved off the contour of the square) and
``docs/figures/region_cube.png`` (the square's constraint region, the paper's Figure 4).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fourpin import shapes  # noqa: E402
from fourpin.cli import draw_region  # noqa: E402
from fourpin.gqs import GraspScorer  # noqa: E402

OUT = Path(__file__).resolve().parent / "figures"


def path_through_valleys(ax_q, ax_r) -> None:
    """X shape, p1 = p2 = 10 mm, r = 0, gamma = 0: slide the object along x with the palms
    closed; the refined valley bottoms are inserted into the samples."""
    sc = GraspScorer(shapes.get("X"))
    p1, p2, r, g = 0.010, 0.010, 0.0, 0.0
    xs = list(np.linspace(-0.03, 0.03, 1201))
    bottoms = []
    for v in sc.valleys(p1, p2, r).valleys:
        if abs(v.gamma) < 1e-9 and v.depth > 1e-3:
            x, gam = sc.refine(p1, p2, r, v.x, v.gamma)
            if abs(gam) < 1e-6 or abs(gam - 2 * np.pi) < 1e-6:
                bottoms.append(x)
    bottoms = sorted(set(np.round(bottoms, 9)))
    xs = np.array(sorted(xs + bottoms))
    q, y = sc.close(p1, p2, r, xs, np.zeros_like(xs))
    reward = np.full_like(xs, np.nan)
    for k, (x, qq, yy) in enumerate(zip(xs, q, y, strict=True)):
        if np.isfinite(qq):
            reward[k] = sc.evaluate(np.array([p1, p2, qq, r]), (x, yy, g)).reward
    ax_q.plot(xs * 1e3, q * 1e3, "k-", lw=1)
    ax_q.set_ylabel("q (mm)")
    ax_q.set_title("X shape, p1 = p2 = 10 mm, r = 0, gamma = 0: palms closed, object at x")
    on = reward >= 0
    ax_r.plot(xs[~on] * 1e3, reward[~on], "b.", ms=2, label="-sum l_i (m): a pin off the contour")
    ax_r.plot(xs[on] * 1e3, reward[on], "r*", ms=10,
              label="f_GQS: all four pins on (within the contact tolerance)")
    for x in bottoms:
        rr = reward[np.searchsorted(xs, x)]
        ax_r.annotate(f"{rr:.3f}", (x * 1e3, rr), textcoords="offset points",
                      xytext=(6, -4), fontsize=8)
    ax_r.set_yscale("symlog", linthresh=1e-3)
    ax_r.set_xlabel("x (mm)")
    ax_r.set_ylabel("reward (symlog)")
    ax_r.legend(fontsize=7, loc="center right")


def pin_off_contour(ax) -> None:
    """Square at its diamond valley (p1 = p2 = 30 mm): move only f1 horizontally by D."""
    sc = GraspScorer(shapes.get("cube"))
    p1, p2, r = 0.03, 0.03, 0.0
    x, g = sc.refine(p1, p2, r, 0.0, np.pi / 4)
    q, y = sc.close(p1, p2, r, x, g)
    d = np.linspace(-2e-3, 2e-3, 401)
    rew = [sc.evaluate(np.array([p1 + dd, p2, q, r - dd / 2]), (x + dd / 4, y, g)).reward
           for dd in d]
    ax.plot(d * 1e3, np.array(rew), "b-", lw=1, label="reward")
    ax.plot(d * 1e3, -np.abs(d) / np.sqrt(2), "k:", lw=1.5, label="-|D| / sqrt 2")
    ax.axvspan(-1e-1 * np.sqrt(2), 1e-1 * np.sqrt(2), color="0.9",
               label="|gap| <= contact tolerance (0.1 mm)")
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_xlabel("D: f1 moved along x (mm), f2..f4 fixed")
    ax.set_ylabel("reward (symlog)")
    ax.set_title("square at its global valley (f_GQS = 2 at D = 0)")
    ax.legend(fontsize=7)


def main() -> None:
    """Write both figures."""
    OUT.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(3, 1, figsize=(7, 9), dpi=110)
    path_through_valleys(axes[0], axes[1])
    pin_off_contour(axes[2])
    fig.tight_layout()
    fig.savefig(OUT / "gqs_path.png")
    plt.close(fig)
    sc = GraspScorer(shapes.get("cube"))
    draw_region(sc.valleys(0.03, 0.03, 0.0), str(OUT / "region_cube.png"), 5e-4)


if __name__ == "__main__":
    main()
