"""A contact sheet of grasps: one panel per trial, the grasp where the physics left it.

Each panel is the plane of the gripper frame {G} (x right, y up, the same square span in
every panel): the object's outline at its pose in {G} after the close, the palms (the bars
at y = +-q/2 carrying their pins) and the four pins f1..f4 as circles of the pin radius
at ``pins_from_params(p1, p2, q, r)`` (Eq. 1; q as measured after the close), filled by
whether they touch the object. The panel's frame and status line say whether the object
was held and whether its grasp was certified (form closure, not friction). The records
are plain (:class:`Panel`), so the in-process trials and the ROS graph's results
(``grasp_cell --sheet``) draw the same picture. Lengths in metres (drawn in mm).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fourpin import polygon as P
from fourpin.gripper import default_spec, pins_from_params

if TYPE_CHECKING:
    from matplotlib.axes import Axes

PANEL_PX = 240        # side of a panel's square plot
BAND_PX = 34          # the name and status lines above each plot
PAD_PX = 8            # around each panel
HEADER_PX = 40        # the sheet's title and legend
DPI = 100
HALF_SPAN = 0.07      # m: every plot shows [-HALF_SPAN, HALF_SPAN]^2 of {G}
OUTLINE = "#000000"   # the object's outline (filled OBJECT_FILL)
OBJECT_FILL = "#c8c8c8"
PALM = "#40596f"
PIN_TOUCH = "#1f4e9c"  # a pin touching the object
PIN_FREE = "#f5a623"   # a pin off it
CERTIFIED = "#2ca02c"  # frame: held and certified
FRICTION = "#ff7f0e"   # frame: held, not certified (friction holds it)
DROPPED = "#d62728"    # frame: not held


@dataclass(frozen=True)
class Panel:
    """One trial's grasp (SI units; frames as in ``config/gripper.yaml``)."""

    name: str
    polygon: np.ndarray                # (N, 2) m, the cross-section in the object frame
    params: tuple[float, float, float, float] | None  # (p1, p2, q, r) m; None: no close
    pose: tuple[float, float, float] | None           # object frame in {G}: x, y m, gamma rad
    contacts: tuple[bool, ...] = ()    # pins f1..f4 touching the object
    held: bool = False
    certified: bool = False            # form closure, not friction


@dataclass(frozen=True)
class SheetLayout:
    """Where the panels of a sheet lie, in pixels of the PNG (row 0 at the top)."""

    count: int
    columns: int

    @property
    def rows(self) -> int:
        """Rows of panels."""
        return -(-self.count // self.columns)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the PNG, px."""
        cell_w, cell_h = PANEL_PX + 2 * PAD_PX, PANEL_PX + BAND_PX + 2 * PAD_PX
        return self.columns * cell_w, self.rows * cell_h + HEADER_PX

    def plot_box(self, i: int) -> tuple[int, int]:
        """(left column, top row) px of panel ``i``'s square plot."""
        row, col = divmod(i, self.columns)
        cell_w, cell_h = PANEL_PX + 2 * PAD_PX, PANEL_PX + BAND_PX + 2 * PAD_PX
        return col * cell_w + PAD_PX, HEADER_PX + row * cell_h + PAD_PX + BAND_PX

    def pixel(self, i: int, xy: Sequence[float]) -> tuple[float, float]:
        """(column, row) px of the point ``xy`` (m, in {G}) in panel ``i``."""
        left, top = self.plot_box(i)
        scale = PANEL_PX / (2 * HALF_SPAN)
        return left + (xy[0] + HALF_SPAN) * scale, top + (HALF_SPAN - xy[1]) * scale


def contact_sheet(panels: Sequence[Panel], path: Path | str, columns: int = 4,
                  title: str = "") -> SheetLayout:
    """Draw ``panels`` (module docstring), ``columns`` to a row, below ``title`` and a
    legend, into the PNG ``path`` (its folder made); return where the panels lie."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not panels:
        raise ValueError("a contact sheet needs at least one panel")
    if columns < 1:
        raise ValueError(f"columns must be >= 1, got {columns}")
    layout = SheetLayout(len(panels), min(columns, len(panels)))
    width, height = layout.size
    fig = plt.figure(figsize=(width / DPI, height / DPI), dpi=DPI)
    fig.text(PAD_PX / width, 1 - 4 / height, title, va="top", fontsize=10, weight="bold")
    fig.text(PAD_PX / width, 1 - 22 / height,
             "in {G} after the close: pins blue touching, orange free; grey bars the palms; "
             "frame green held and certified (form closure), orange held by friction only, "
             "red not held", va="top", fontsize=7)
    for i, panel in enumerate(panels):
        left, top = layout.plot_box(i)
        ax = fig.add_axes((left / width, 1 - (top + PANEL_PX) / height, PANEL_PX / width,
                           PANEL_PX / height))
        _draw(ax, panel)
        status, colour = _status(panel)
        x = left / width
        fig.text(x, 1 - (top - BAND_PX + 2) / height, panel.name, va="top", fontsize=9,
                 weight="bold")
        fig.text(x, 1 - (top - BAND_PX + 18) / height, status, va="top", fontsize=7,
                 color=colour)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return layout


def _status(panel: Panel) -> tuple[str, str]:
    """The status line and frame colour of a panel."""
    if panel.params is None:
        return "no grasp closed: not held", DROPPED
    if not panel.held:
        return "not held", DROPPED
    if panel.certified:
        return "held, certified (form closure)", CERTIFIED
    return "held by friction, not certified", FRICTION


def _draw(ax: Axes, panel: Panel) -> None:
    """The plot of one panel on the axes ``ax`` (in mm)."""
    from matplotlib.patches import Circle, Rectangle

    mm = 1e3
    span = HALF_SPAN * mm
    ax.set_xlim(-span, span)
    ax.set_ylim(-span, span)
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_color(_status(panel)[1])
        spine.set_linewidth(3)
    ax.axhline(0, color="0.9", lw=0.8, zorder=0)     # the axes of {G}
    ax.axvline(0, color="0.9", lw=0.8, zorder=0)
    ax.plot([-span + 5, -span + 15], [-span + 5] * 2, color="0.3", lw=2)
    ax.text(-span + 10, -span + 7, "10 mm", ha="center", fontsize=6, color="0.3")
    poly = np.asarray(panel.polygon, float)
    if panel.params is None or panel.pose is None:
        obj = poly * mm                              # where it is in {G} is unknown
        ax.fill(*np.vstack([obj, obj[:1]]).T, fc="none", ec=OUTLINE, lw=1, ls="--")
        return
    obj = P.transform(poly, *panel.pose) * mm
    ax.fill(*np.vstack([obj, obj[:1]]).T, fc=OBJECT_FILL, ec=OUTLINE, lw=1.2, zorder=1)
    rho = default_spec().pin_radius * mm
    pins = pins_from_params(np.asarray(panel.params, float)) * mm
    for a in (0, 2):                                 # palm 1 carries f1, f2; palm 2 f3, f4
        x0, x1 = pins[a, 0] - 2 * rho, pins[a + 1, 0] + 2 * rho
        ax.add_patch(Rectangle((x0, pins[a, 1] - rho), x1 - x0, 2 * rho, fc=PALM,
                               alpha=0.35, lw=0, zorder=2))
    contacts = tuple(panel.contacts) + (False,) * (4 - len(panel.contacts))
    for pin, touch in zip(pins, contacts[:4], strict=True):
        ax.add_patch(Circle(pin, rho, fc=PIN_TOUCH if touch else PIN_FREE, ec="black",
                            lw=0.5, zorder=3))
