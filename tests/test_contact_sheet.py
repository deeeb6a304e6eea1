"""The contact sheet: a PNG of the layout's size, pins, outline and frames drawn where they are."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib import colors
from matplotlib import image as mpimg

from fourpin import polygon as P
from fourpin import shapes
from fourpin.evaluation import contact_sheet as cs
from fourpin.gripper import default_spec, pins_from_params

RHO = default_spec().pin_radius
CUBE = shapes.get("cube")
HALF = float(np.max(CUBE[:, 1]))
PARAMS = (0.030, 0.020, 2 * (HALF + RHO), 0.008)   # pins on the cube's two long sides
POSE = (0.004, 0.0, 0.0)
CONTACTS = (True, False, True, False)


def _panels() -> list[cs.Panel]:
    """Held and certified, held by friction, dropped, and a trial that closed no grasp."""
    return [cs.Panel("certified", CUBE, PARAMS, POSE, CONTACTS, held=True, certified=True),
            cs.Panel("friction", CUBE, PARAMS, POSE, CONTACTS, held=True),
            cs.Panel("dropped", CUBE, PARAMS, POSE, CONTACTS),
            cs.Panel("no grasp", CUBE, None, None)]


def _rgb(img: np.ndarray, layout: cs.SheetLayout, i: int, xy: tuple[float, float]
         ) -> np.ndarray:
    """RGB (0..1) of the sheet at the point ``xy`` (m, {G}) of panel ``i``."""
    col, row = layout.pixel(i, xy)
    return img[int(row), int(col), :3]


def _is(rgb: np.ndarray, colour: str, tol: float = 0.08) -> bool:
    return bool(np.abs(rgb - np.array(colors.to_rgb(colour))).max() < tol)


@pytest.fixture(scope="module")
def sheet(tmp_path_factory: pytest.TempPathFactory) -> tuple[np.ndarray, cs.SheetLayout, Path]:
    """The sheet of :func:`_panels`, three to a row, read back."""
    path = tmp_path_factory.mktemp("sheet") / "sub" / "sheet.png"
    layout = cs.contact_sheet(_panels(), path, columns=3, title="synthetic")
    return mpimg.imread(path), layout, path


def test_the_png_has_the_layouts_size(sheet: tuple[np.ndarray, cs.SheetLayout, Path]) -> None:
    img, layout, path = sheet
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (layout.columns, layout.rows) == (3, 2)
    assert (img.shape[1], img.shape[0]) == layout.size == (
        3 * (cs.PANEL_PX + 2 * cs.PAD_PX),
        2 * (cs.PANEL_PX + cs.BAND_PX + 2 * cs.PAD_PX) + cs.HEADER_PX)


def test_pins_and_outline_are_drawn_where_they_are(
        sheet: tuple[np.ndarray, cs.SheetLayout, Path]) -> None:
    img, layout, _ = sheet
    pins = pins_from_params(np.array(PARAMS))
    for i in range(3):
        for pin, touch in zip(pins, CONTACTS, strict=True):
            assert _is(_rgb(img, layout, i, pin), cs.PIN_TOUCH if touch else cs.PIN_FREE)
        assert _is(_rgb(img, layout, i, POSE[:2]), cs.OBJECT_FILL)     # inside the object
        assert _is(_rgb(img, layout, i, (0.03, 0.055)), "white")       # clear of everything
        # the outline: the middle of the cube's left side, dark in a 3x3 neighbourhood
        left = P.transform(CUBE, *POSE)[:, 0].min()
        col, row = (int(v) for v in layout.pixel(i, (left, POSE[1])))
        assert img[row - 1:row + 2, col - 1:col + 2, :3].sum(axis=2).min() < 0.6
    # no grasp closed: no pins (the panel shows the object's outline only)
    for pin in pins:
        assert not _is(_rgb(img, layout, 3, pin), cs.PIN_TOUCH)
        assert not _is(_rgb(img, layout, 3, pin), cs.PIN_FREE)


def test_the_frames_tell_held_and_certified_apart(
        sheet: tuple[np.ndarray, cs.SheetLayout, Path]) -> None:
    img, layout, _ = sheet
    edge = (-cs.HALF_SPAN, 0.0)                           # on the plot's left frame
    frame = [_rgb(img, layout, i, edge) for i in range(4)]
    assert _is(frame[0], cs.CERTIFIED)
    assert _is(frame[1], cs.FRICTION)
    assert _is(frame[2], cs.DROPPED) and _is(frame[3], cs.DROPPED)
    assert len({tuple(np.round(f, 2)) for f in frame[:3]}) == 3


def test_bad_sheets_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least one panel"):
        cs.contact_sheet([], tmp_path / "x.png")
    with pytest.raises(ValueError, match="columns"):
        cs.contact_sheet(_panels(), tmp_path / "x.png", columns=0)
