"""``fourpin figures``: every figure is a real PNG, and missing inputs are reported, not fatal."""

from __future__ import annotations

import copy
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib import image as mpimg

from fourpin import config
from fourpin.evaluation import figures
from fourpin.evaluation.table2 import Trial, summarise
from fourpin.learn import vae
from fourpin.learn.train import CSV_FIELDS


def _check_png(path: Path) -> None:
    """The file is a decodable PNG with a non-blank picture."""
    assert path.is_file() and path.stat().st_size > 1000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 50 and img.shape[1] > 50
    assert img[..., :3].std() > 0.01                     # not a single colour


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A learning config pointing at an (untrained) VAE and a progress.csv, and table JSONs."""
    d = tmp_path_factory.mktemp("figures")
    cfg = copy.deepcopy(config.load("learn"))
    size = int(cfg["vae"]["image_size"])
    cfg["vae"]["path"] = str(d / "vae.pt")
    cfg["ppo"].update(run_dir=str(d / "run"), out=str(d / "policy.zip"))
    vae.save(vae.ConvVAE(vae.VAEConfig(image_size=size, latent_dim=8)), d / "vae.pt")
    (d / "run").mkdir()
    with (d / "run" / "progress.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, CSV_FIELDS)
        w.writeheader()
        for k in range(1, 21):
            w.writerow({"episodes": 512 * k, "mean_reward": -0.05 + 0.05 * k,
                        "form_closure_rate": k / 20, "collision_rate": 0.1, "wall_s": 3.0 * k})
    results = d / "results"
    results.mkdir()
    rng = np.random.default_rng(0)
    for method in ("planner", "policy"):
        trials = [Trial(object=i, trial=0, planned=True, grasped=True, held=bool(h),
                        held_5n=bool(h and h5), held_beyond=(False,), held_any=True,
                        held_5n_any=bool(h5), attempts=1, planning_time_s=0.01, drift=(),
                        failure="", message="")
                  for i, (h, h5) in enumerate(rng.random((10, 2)) < 0.8)]
        res = summarise(method, trials, 10, 1, 0, 5.0, 1, 1.0, (10.0,))
        (results / f"table2_{method}.json").write_text(json.dumps(res))
    return {"cfg": cfg, "results": results, "dir": d}


def test_all_figures_are_pngs(inputs: dict[str, Any], tmp_path: Path) -> None:
    report = figures.make_figures(tmp_path, inputs["results"], inputs["cfg"])
    assert set(report) == set(figures.FIGURES)
    for name, info in report.items():
        assert "skipped" not in info, info
        assert Path(info["path"]) == tmp_path / f"{name}.png"
        _check_png(tmp_path / f"{name}.png")
    # Figure 5's cases have the semantics their titles claim (Eq. 5).
    cases = report["fig5_gqs_examples"]
    a, b, c, d = (cases[k] for k in sorted(k for k in cases if k.startswith("(")))
    assert a["reward"] < 0 and b["reward"] < 0
    assert 0 < c["reward"] <= 1 and not c["form_closure"]
    assert d["reward"] > 1 and d["form_closure"]
    assert report["fig4_region_square"]["valleys"] >= 1
    assert np.isfinite(report["vae_reconstructions"]["mse"])


def test_gqs_examples_pin_states() -> None:
    """(a) some but not all pins on the contour, (b) none, (c) and (d) all."""
    on = [c["eval"].on_contour for c in figures.gqs_examples()]
    assert 0 < on[0].sum() < 4
    assert on[1].sum() == 0
    assert on[2].all() and on[3].all()


def test_missing_inputs_are_skipped_with_reason(inputs: dict[str, Any], tmp_path: Path) -> None:
    cfg = copy.deepcopy(inputs["cfg"])
    cfg["vae"]["path"] = str(tmp_path / "no_vae.pt")
    cfg["ppo"].update(run_dir=str(tmp_path / "no_run"), out=str(tmp_path / "no_policy.zip"))
    only = ("vae_reconstructions", "ppo_learning_curve", "success_vs_disturbance")
    report = figures.make_figures(tmp_path / "out", tmp_path / "no_results", cfg, only)
    assert "train-vae" in report["vae_reconstructions"]["skipped"]
    assert "train-policy" in report["ppo_learning_curve"]["skipped"]
    assert "table2" in report["success_vs_disturbance"]["skipped"]
    assert not list((tmp_path / "out").glob("*.png"))


def test_unknown_figure_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown figures"):
        figures.make_figures(tmp_path, tmp_path, only=("fig9",))
