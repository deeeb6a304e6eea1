"""fourpin.planar: planar poses match fourpin.polygon's transforms."""

from __future__ import annotations

import numpy as np
import pytest

from fourpin import planar
from fourpin import polygon as P

POSES = [(0.01, -0.02, 0.7), (-0.03, 0.005, -2.9), (0.0, 0.0, 0.0)]
PTS = np.array([[0.01, 0.0], [0.0, 0.02], [-0.015, 0.004]])


@pytest.mark.parametrize("pose", POSES)
def test_inverse_undoes_the_pose(pose: tuple[float, float, float]) -> None:
    there = P.transform(PTS, *pose)
    np.testing.assert_allclose(P.transform(there, *planar.inverse(pose)), PTS, atol=1e-15)


@pytest.mark.parametrize("a", POSES)
@pytest.mark.parametrize("b", POSES)
def test_compose_is_transform_after_transform(a, b) -> None:
    np.testing.assert_allclose(P.transform(PTS, *planar.compose(a, b)),
                               P.transform(P.transform(PTS, *b), *a), atol=1e-15)


def test_wrap_and_deviation() -> None:
    assert planar.wrap_angle(3 * np.pi) == pytest.approx(-np.pi)
    np.testing.assert_allclose(planar.wrap_angle(np.array([0.1, 2 * np.pi + 0.1])), [0.1, 0.1])
    d, g = planar.deviation((0.003, 0.004, np.pi - 0.01), (0.0, 0.0, -np.pi + 0.01))
    assert d == pytest.approx(0.005) and g == pytest.approx(0.02)


def test_uniform_pose_stays_in_its_box_and_follows_its_seed() -> None:
    area = {"x": [0.4, 0.5], "y": [-0.1, 0.0], "gamma": [-np.pi, np.pi]}
    poses = np.array([planar.uniform_pose(np.random.default_rng([3, i]), area)
                      for i in range(200)])
    for j, k in enumerate(("x", "y", "gamma")):
        assert area[k][0] <= poses[:, j].min() < poses[:, j].max() <= area[k][1]
    assert planar.uniform_pose(np.random.default_rng([3, 7]), area) == tuple(poses[7])
