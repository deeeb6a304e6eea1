"""Make the held-out families' contact sheet of ``docs/objects.md``:
``python docs/make_random_families_figure.py``.

Writes ``docs/figures/random_families.png``: the first 6 members of every
``family:<name>`` object set (``fourpin.random_objects.family_set``), drawn to one scale
with a 6 mm pin for comparison.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from fourpin import random_objects as R  # noqa: E402

OUT = Path(__file__).resolve().parent / "figures" / "random_families.png"
N = 6
HALF = 37.0  # mm, half the side of each panel: no object is over 70 mm across


def main() -> None:
    """Draw the sheet and write it to ``OUT``."""
    fams = R.HELD_OUT_FAMILIES
    fig, axes = plt.subplots(len(fams), N, figsize=(1.25 * N + 0.6, 1.3 * len(fams)))
    for row, fam in zip(axes, fams, strict=True):
        for ax, v in zip(row, R.family_set(fam, N), strict=True):
            mm = v * 1e3
            mm = mm - (mm.max(axis=0) + mm.min(axis=0)) / 2    # box-centred: all in view
            ax.fill(mm[:, 0], mm[:, 1], color="#e8a33d", ec="k", lw=0.6)
            ax.add_patch(plt.Circle((-HALF + 5, -HALF + 5), 3.0, color="0.4"))  # the pin
            ax.set_xlim(-HALF, HALF)
            ax.set_ylim(-HALF, HALF)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
        row[0].set_ylabel(fam, fontsize=9)
    fig.suptitle("held-out families (first 6 of each family set; grey: 6 mm pin; "
                 f"panels {2 * HALF:.0f} mm)", fontsize=9)
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=100)
    print(OUT)


if __name__ == "__main__":
    main()
