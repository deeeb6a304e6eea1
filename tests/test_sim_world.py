"""The physics wrapper applies config/sim.yaml (the one definition of the solver settings)."""

from __future__ import annotations

import copy

import numpy as np
import pybullet as pb
import pytest

from fourpin import config
from fourpin.sim.pybullet_world import World

pytestmark = pytest.mark.physics  # the PyBullet world


@pytest.mark.parametrize("iterations", [None, 7])
def test_world_applies_time_step_and_solver_iterations(iterations):
    cfg = copy.deepcopy(config.load("sim"))
    if iterations is not None:
        cfg["physics"].update(solver_iterations=iterations, time_step=0.004)
    with World(sim_config=cfg) as w:
        got = pb.getPhysicsEngineParameters(physicsClientId=w.client)
        assert got["fixedTimeStep"] == pytest.approx(cfg["physics"]["time_step"])
        assert got["numSolverIterations"] == cfg["physics"]["solver_iterations"]
        assert w.steps_for(1.0) == round(1.0 / cfg["physics"]["time_step"])


def test_on_step_hears_every_step_and_leaves_the_clock_as_it_was():
    """The observer sees each step's advanced time; time ends as without an observer."""
    with World() as plain, World() as watched:
        seen = []
        watched.on_step = lambda w: seen.append(w.time)
        for n in (1, 7, 3):
            plain.step(n)
            watched.step(n)
        assert len(seen) == 11 and watched.time == plain.time
        np.testing.assert_allclose(seen, np.arange(1, 12) * plain.time_step)
