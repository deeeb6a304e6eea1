"""Tests of fourpin.closure: Trinkle's LP and the closed form agree; known cases."""

import numpy as np
import pytest

from fourpin.closure import (
    closure_margin_exact,
    form_closure_exact,
    form_closure_lp,
    is_form_closure,
    lp_margin,
    null_cofactors,
    wrench_matrix,
)

# A square |x|, |y| <= 1 held by one pin per side (pushing inwards), offset so that the
# torques of the vertical pair (+0.3) and of the horizontal pair (-0.9) can balance.
SQUARE_PTS = np.array([[-0.5, 1.0], [-1.0, 0.3], [-0.2, -1.0], [1.0, -0.6]])
SQUARE_NRM = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])


def _random_sets(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 4, 2))
    th = rng.uniform(0, 2 * np.pi, size=(n, 4))
    return pts, np.stack([np.cos(th), np.sin(th)], axis=-1)


def _degenerate_sets() -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(7)
    out = []
    for _ in range(100):
        p, n = _random_sets(1, int(rng.integers(1 << 30)))
        p, n = p[0], n[0]
        kind = rng.integers(5)
        if kind == 0:                       # all normals through one point: no torque
            c = rng.normal(size=2)
            n = c - p
        elif kind == 1:                     # a duplicated contact
            p[3], n[3] = p[0], n[0]
        elif kind == 2:                     # all normals parallel (+-)
            n = np.outer(rng.choice([-1.0, 1.0], 4), n[0])
        elif kind == 3:                     # two opposite pairs on one line (a pinch)
            p = np.array([[0, 0], [1, 0], [0, 0], [1, 0.0]]) + rng.normal(size=2)
            n = np.array([[1, 0], [-1, 0], [1, 0], [-1, 0.0]])
        else:                               # the square, one pin flipped to pull
            p, n = SQUARE_PTS.copy(), SQUARE_NRM.copy()
            n[int(rng.integers(4))] *= -1
        out.append((p, n))
    return out


def test_known_square_grasp_is_form_closure():
    assert form_closure_exact(SQUARE_PTS, SQUARE_NRM)
    assert form_closure_lp(SQUARE_PTS, SQUARE_NRM)
    assert is_form_closure(SQUARE_PTS, SQUARE_NRM, "lp")
    # pins at the side centres: no torque resistance
    centred = np.array([[0, 1.0], [-1.0, 0], [0, -1.0], [1.0, 0]])
    assert not form_closure_exact(centred, SQUARE_NRM)
    assert not form_closure_lp(centred, SQUARE_NRM)
    # offsets that make every torque positive: the square turns away
    same_sign = np.array([[-0.5, 1.0], [-1.0, -0.3], [0.5, -1.0], [1.0, 0.3]])
    assert not form_closure_exact(same_sign, SQUARE_NRM)
    assert not form_closure_lp(same_sign, SQUARE_NRM)


def test_lp_and_closed_form_agree_on_thousands_of_random_sets():
    pts, nrm = _random_sets(3000, 0)
    exact = form_closure_exact(pts, nrm)
    lp = np.array([form_closure_lp(p, n) for p, n in zip(pts, nrm, strict=True)])
    assert 0.03 < exact.mean() < 0.5                       # both outcomes well represented
    np.testing.assert_array_equal(exact, lp)
    # the closed-form margin is the LP optimum for a 1-D null space
    g = wrench_matrix(pts[:300], nrm[:300])
    m_exact = closure_margin_exact(g)
    m_lp = np.array([lp_margin(gi) for gi in g])
    pos = m_exact > 0
    np.testing.assert_allclose(m_exact[pos], m_lp[pos], atol=1e-9)


def test_lp_and_closed_form_agree_on_degenerate_sets():
    sets = _degenerate_sets()
    for p, n in sets:
        assert form_closure_exact(p, n) == form_closure_lp(p, n)
        assert not form_closure_exact(p, n)


def test_closure_is_invariant_under_rigid_motion_and_scale():
    pts, nrm = _random_sets(500, 3)
    base = form_closure_exact(pts, nrm)
    a = 0.7
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = form_closure_exact(3.5 * pts @ rot.T + [2.0, -1.0], 0.2 * nrm @ rot.T)
    np.testing.assert_array_equal(base, moved)


def test_null_cofactors_span_the_null_space():
    pts, nrm = _random_sets(50, 4)
    g = wrench_matrix(pts, nrm)
    c = null_cofactors(g)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", g, c), 0.0, atol=1e-12)


def test_more_contacts_by_lp_and_bad_input():
    five_p = np.vstack([SQUARE_PTS, [[0.9, 1.0]]])
    five_n = np.vstack([SQUARE_NRM, [[0.0, -1.0]]])
    assert form_closure_lp(five_p, five_n)
    with pytest.raises(ValueError, match="exactly 4"):
        form_closure_exact(five_p, five_n)
    with pytest.raises(ValueError, match="shape"):
        wrench_matrix(np.zeros((4, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="nonzero"):
        wrench_matrix(SQUARE_PTS, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="method"):
        is_form_closure(SQUARE_PTS, SQUARE_NRM, "magic")


def test_pins_at_reported_contacts():
    """pins_form_closure: disc normals at the boundary points nearest the reported ones."""
    from fourpin import shapes
    from fourpin.closure import pins_form_closure
    from fourpin.planner import plan

    cube = shapes.get("cube")                                  # 40 mm square
    rho = 0.003
    parallel = np.array([[-0.01, 0.02 + rho], [0.01, 0.02 + rho],
                         [-0.01, -0.02 - rho], [0.01, -0.02 - rho]])
    # touching reported slightly inside and off the faces (penetration, noise): no closure
    assert not pins_form_closure(cube, parallel, parallel * [1.0, 0.86] + [1e-5, 0.0])
    g = plan(cube)
    touches = g.pins + 1e-5
    assert pins_form_closure(cube, g.pins, touches)
    assert not pins_form_closure(cube, g.pins, touches[:3])    # three contacts never close
    # pins in the four inner corners of the H's notches touch two edges each: reported
    # on the notch floors only they cannot stop a slide along x, on the walls too they can
    h = shapes.get("H")
    pins = np.array([[sx * (0.011 - rho), sy * (0.006 + rho)] for sx in (-1, 1) for sy in (-1, 1)])
    floors = pins * [1.0, 0.006 / (0.006 + rho)]
    walls = pins * [0.011 / (0.011 - rho), 1.0]
    assert not pins_form_closure(h, pins, floors)
    assert pins_form_closure(h, pins, np.vstack([floors, walls]))
