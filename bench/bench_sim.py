"""Benchmark of the PyBullet cell (JSON on the last stdout line).

- ``disturbance``: one Table 1 trial (place, close, 5 s push at 1-5 N, release) per paper
  shape with its planner grasp: ``sim_s_per_wall_s`` = simulated seconds per wall second
  (target >= 20x), and per CPU second (robust to other load on the machine);
- ``camera_fps``: in-hand camera frames per second at 256 and 64 px (ER_TINY_RENDERER,
  the full cell in view);
- ``grasp``: wall seconds of one ``GraspSequence.execute`` on the cell (approach, close, lift).

Usage: ``python bench/bench_sim.py [--shapes H cube ...]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from tqdm import tqdm

from fourpin import shapes
from fourpin.planner import plan
from fourpin.sequence import GraspSequence
from fourpin.sim.cell import GraspCell
from fourpin.sim.disturbance import DisturbanceRig
from fourpin.sim.objects import frame_pose


def _clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def bench_disturbance(names: list[str]) -> dict:
    """Simulated vs wall and CPU time over one trial per shape."""
    rig = DisturbanceRig("normal")
    d = rig.cfg["disturbance"]
    sim_per_trial = 2 * float(d["settle_time"]) + float(d["duration"])
    grasps = {n: plan(shapes.get(n)) for n in names}
    rng = np.random.default_rng(0)
    w0, c0 = _clock()
    for n in tqdm(names, desc="disturbance", file=sys.stderr):
        g = grasps[n]
        rig.trial(shapes.get(n), g.params, g.pose, (1.0, 5.0), rng)
    w1, c1 = _clock()
    rig.close()
    sim = sim_per_trial * len(names)
    return {"trials": len(names), "sim_s": sim, "wall_s": w1 - w0,
            "sim_s_per_wall_s": sim / (w1 - w0), "sim_s_per_cpu_s": sim / (c1 - c0),
            "time_step_s": rig.world.time_step, "target_sim_s_per_wall_s": 20.0}


def bench_camera(cell: GraspCell, frames: int = 30) -> dict:
    """Frames per second of the in-hand camera at full and training resolution."""
    cell.reset()
    cell.spawn_object("gear", (0.5, 0.0, 0.3))
    GraspSequence(cell, lambda _rgb, _a: None).view(0.5, 0.0)
    out = {}
    for size in (256, 64):
        n = frames if size == 256 else 5 * frames
        w0, _ = _clock()
        for _ in range(n):
            cell.camera_image(None if size == 256 else size)
        out[f"fps_{size}"] = n / (time.perf_counter() - w0)
    return out


def bench_grasp(cell: GraspCell) -> dict:
    """Wall time of one physical grasp of the cube."""
    cell.reset()
    cell.spawn_object("cube", (0.47, -0.03, 0.6))
    g = plan(shapes.get("cube"))
    t0, s0 = time.perf_counter(), cell.time
    out = GraspSequence(cell, lambda _rgb, _a: None).execute(
        g.params, g.pose, frame_pose(cell.world, cell.object))
    wall = time.perf_counter() - t0
    return {"success": out.success, "wall_s": wall, "sim_s": cell.time - s0,
            "sim_s_per_wall_s": (cell.time - s0) / wall}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks and print one JSON object."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="+", default=list(shapes.NAMES))
    args = ap.parse_args(argv)
    res = {"disturbance": bench_disturbance(args.shapes)}
    cell = GraspCell()
    try:
        res["camera"] = bench_camera(cell)
        res["grasp"] = bench_grasp(cell)
    finally:
        cell.close()
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
