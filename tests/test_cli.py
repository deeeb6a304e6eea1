"""Tests of fourpin.cli: the contract's sub-commands, --json output and error handling."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from fourpin import shapes
from fourpin.cli import _COMMANDS, build_parser, main
from fourpin.gripper import default_spec


def _json(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    assert len(lines) == 1, out                      # exactly one JSON object on stdout
    return code, json.loads(lines[0]), err


def test_shapes(capsys):
    code, obj, _ = _json(capsys, ["shapes", "--json"])
    assert code == 0 and obj == {"shapes": list(shapes.NAMES)}


def test_plan_then_gqs_agree(capsys, tmp_path):
    poly = tmp_path / "sq.json"
    poly.write_text(json.dumps({"vertices": (shapes.get("cube") * 1.1).tolist()}))
    code, g, _ = _json(capsys, ["plan", "--polygon", str(poly), "--json"])
    assert code == 0
    assert {"p1", "p2", "q", "r", "pose", "pins", "pin_radius", "gqs", "form_closure",
            "planning_time_s"} <= set(g)
    assert g["form_closure"] is True and g["gqs"] > 1
    argv = ["gqs", "--polygon", str(poly), "--json"]
    for k in ("p1", "p2", "q", "r"):
        argv += [f"--{k}", repr(g[k])]
    for k in ("x", "y", "gamma"):
        argv += [f"--{k}", repr(g["pose"][k])]
    code, ev, _ = _json(capsys, argv)
    assert code == 0
    assert ev["form_closure"] is True and ev["reward"] == pytest.approx(g["gqs"])
    assert ev["on_contour"] == [True] * 4 and ev["distances"] == [0.0] * 4
    np.testing.assert_allclose(ev["pins"], g["pins"], atol=1e-12)


def test_gqs_off_contour(capsys):
    code, ev, _ = _json(capsys, ["gqs", "--shape", "cube", "--p1", "0.03", "--p2", "0.03",
                                 "--q", "0.08", "--r", "0", "--x", "0", "--y", "0",
                                 "--gamma", "0", "--json"])
    gap = 0.04 - 0.020 - default_spec().pin_radius      # palm line - top face - pin radius
    assert code == 0 and ev["reward"] == pytest.approx(-4 * gap)
    assert ev["gqs"] == 0.0 and ev["on_contour"] == [False] * 4


def test_region_png_and_valleys(capsys, tmp_path):
    png = tmp_path / "region.png"
    code, obj, _ = _json(capsys, ["region", "--shape", "cube", "--p1", "0.03", "--p2", "0.03",
                                  "--r", "0", "--png", str(png), "--json"])
    assert code == 0 and png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gam = sorted(round(np.rad2deg(v["gamma"])) for v in obj["valleys"])
    assert gam == [45, 135, 225, 315]
    assert sum(v["global"] for v in obj["valleys"]) == 1


def test_no_grasp_is_reported(capsys, tmp_path):
    th = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    f = tmp_path / "disc.json"
    f.write_text(json.dumps({"vertices": (0.03 * np.c_[np.cos(th), np.sin(th)]).tolist()}))
    code, obj, _ = _json(capsys, ["plan", "--polygon", str(f), "--json"])
    assert code == 1 and obj["form_closure"] is False and "no form-closure" in obj["message"]


@pytest.mark.parametrize("argv, match", [
    (["plan", "--shape", "blob", "--json"], "unknown shape"),
    (["plan", "--polygon", "/nonexistent/p.json", "--json"], "p.json"),
    (["gqs", "--shape", "cube", "--p1", "0.5", "--p2", "0.03", "--q", "0.05", "--r", "0",
      "--x", "0", "--y", "0", "--gamma", "0", "--json"], "p1"),
    (["region", "--shape", "cube", "--p1", "0.03", "--p2", "0.03", "--r", "0.2"], "r"),
])
def test_errors_go_to_stderr_with_status_2(capsys, argv, match):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and match in err


def test_bad_polygon_file(capsys, tmp_path):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps({"vertices": [[0, 0], [0.01, 0.01], [0, 0.01], [0.01, 0]]}))
    assert main(["plan", "--polygon", str(f), "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "error" in err


def test_argparse_errors_exit_2():
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["plan"])
    assert e.value.code == 2
    assert "fourpin.cli" in _COMMANDS


def test_installed_entry_point_prints_only_json():
    exe = shutil.which("fourpin") or None
    cmd = [exe] if exe else [sys.executable, "-m", "fourpin.cli"]
    res = subprocess.run(cmd + ["shapes", "--json"], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0
    assert json.loads(res.stdout) == {"shapes": list(shapes.NAMES)}
