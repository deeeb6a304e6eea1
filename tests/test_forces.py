"""fourpin.forces: the one held-within-thresholds check, and seeded pushes."""

from __future__ import annotations

import numpy as np
import pytest

from fourpin import config
from fourpin.forces import held_within, random_push


def test_held_within_is_strictly_below_both_thresholds() -> None:
    d = config.load("sim")["disturbance"]
    p, a = float(d["threshold_position"]), float(d["threshold_angle"])
    assert held_within(0.0, 0.0) is True
    assert held_within(0.99 * p, 0.99 * a) is True
    assert held_within(p, 0.0) is False and held_within(0.0, a) is False   # strictly below
    assert held_within(0.5, 0.5, {"threshold_position": 1.0, "threshold_angle": 1.0})
    out = held_within(np.array([0.0, 2 * p, 0.0]), np.array([0.0, 0.0, 2 * a]))
    np.testing.assert_array_equal(out, [True, False, False])


def test_random_push_has_the_drawn_magnitude_and_no_offset_by_default() -> None:
    push = random_push(np.random.default_rng(3), (5.0, 5.0))
    assert np.linalg.norm(push.force) == pytest.approx(5.0) and push.force[2] == 0.0
    np.testing.assert_array_equal(push.offset, 0.0)
