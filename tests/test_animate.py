"""``fourpin animate``: a real trial filmed into a GIF; objects, sizes and rates checked."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fourpin import random_objects, shapes
from fourpin.cli import main
from fourpin.evaluation import animate as A
from fourpin.evaluation.table2 import Runner


def test_objects_are_shapes_or_members_of_a_set() -> None:
    i, poly = A.resolve_object("star")
    assert i == shapes.NAMES.index("star") and np.array_equal(poly, shapes.get("star"))
    i, poly = A.resolve_object("test:2")
    assert i == 2 and np.array_equal(poly, random_objects.object_set("test", 3)[2])
    for bad in ("blob", "test:x", ":3", "nope:1"):
        with pytest.raises(ValueError):
            A.resolve_object(bad)


def test_sizes_parse_as_width_by_height() -> None:
    assert A.parse_size("320x240") == (320, 240)
    for bad in ("320", "320x", "ax2", "-3x4"):
        with pytest.raises(ValueError, match="WIDTHxHEIGHT"):
            A.parse_size(bad)


def test_write_gif_keeps_every_distinct_frame(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (12, 16, 3), dtype=np.uint8) for _ in range(5)]
    assert A.write_gif(frames + frames[-1:], tmp_path / "a.gif", 5.0) == 5  # last one merged
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.size == (16, 12) and gif.info["duration"] == 200


def test_bad_arguments_exit_2_before_any_physics(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "x.gif")
    for argv in (["--object", "blob"], ["--object", "H", "--fps", "0"],
                 ["--object", "H", "--fps", "100"], ["--object", "H", "--size", "0x10"],
                 ["--object", "H", "--size", "big"]):
        assert main(["animate", *argv, "--out", out, "--no-progress"]) == 2
        assert "fourpin animate: error" in capsys.readouterr().err
    assert not Path(out).exists()


@pytest.mark.physics
@pytest.mark.slow
def test_a_real_trial_becomes_a_gif_and_runs_as_unfilmed(tmp_path: Path) -> None:
    """~25 s: the cube, planner, 2 fps at 64x48, then the same trial unfilmed."""
    a = A.animate("cube", tmp_path / "cube.gif", fps=2.0, size=(64, 48), progress=False)
    assert a.frames >= 30 and a.duration_s == a.frames / 2.0   # the trial is ~18 s
    assert a.bytes == (tmp_path / "cube.gif").stat().st_size
    with Image.open(tmp_path / "cube.gif") as gif:
        assert gif.n_frames == a.gif_frames > 10
        frames = []
        for k in range(gif.n_frames):
            gif.seek(k)
            assert gif.size == (64, 48)
            frames.append(np.asarray(gif.convert("RGB")))
    assert all(not np.array_equal(f, g) for f, g in zip(frames[:-1], frames[1:], strict=True))
    assert len({f.tobytes() for f in frames}) > 10
    assert a.trial.held and a.trial.certified, a.trial.message
    # filming only reads the world: the same outcome, to the bit, but the planning time
    plain = Runner("planner").trial(shapes.get("cube"), shapes.NAMES.index("cube"), 0, 0, 5.0)
    assert dataclasses.replace(a.trial, planning_time_s=0.0) == dataclasses.replace(
        plain, planning_time_s=0.0)
