"""
End-to-end tests of gqs_node: a real process, real DDS, service calls from this test.

The node runs on a private ROS domain (``ROS_DOMAIN_ID`` + 1) with discovery on loopback;
every wait is bounded and the node is always stopped.
"""

import math
import os
import time

import numpy as np
import pytest
import shapely
from fourpin_ros.conversions import polygon_to_msg
from fourpin_ros.processes import ClientGraph

from fourpin import gripper, shapes
from fourpin import polygon as fp_polygon
from fourpin_msgs.srv import EvaluateGrasp, PlanGrasp

pytestmark = pytest.mark.graph  # a real gqs_node process

DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 1) % 232


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    """Run gqs_node for the module's tests; stop it afterwards whatever happened."""
    with ClientGraph.private(tmp_path_factory.mktemp('gqs_node'), DOMAIN, 'test_gqs_node') as g:
        g.procs.start('fourpin_gqs', 'gqs_node')
        yield g


def evaluate(graph, grasp, **fields):
    """Score ``grasp`` (a fourpin_msgs/Grasp) with some request fields replaced."""
    req = EvaluateGrasp.Request(p1=grasp.p1, p2=grasp.p2, q=grasp.q, r=grasp.r,
                                x=grasp.x, y=grasp.y, gamma=grasp.gamma)
    for k, v in fields.items():
        setattr(req, k, v)
    return graph.call(EvaluateGrasp, '/gqs', req)


@pytest.fixture(scope='module')
def planned(graph):
    """Plan a grasp of shape H through /plan_grasp."""
    res = graph.call(PlanGrasp, '/plan_grasp', PlanGrasp.Request(shape='H'), timeout=120.0)
    assert res.success, res.message
    return res.grasp


def test_planned_grasp_is_form_closure(graph, planned):
    """/gqs on the planned grasp: all pins on the contour, form closure, reward > 1."""
    assert planned.form_closure
    res = evaluate(graph, planned, shape='H')
    assert res.success, res.message
    assert res.form_closure
    assert all(res.on_contour)
    assert res.reward > 1.0
    assert np.allclose(res.distances, 0.0, atol=1e-4)


def test_polygon_request_matches_named_shape(graph, planned):
    """The same object sent as a polygon scores (almost) the same as by its name."""
    by_name = evaluate(graph, planned, shape='H')
    by_poly = evaluate(graph, planned, polygon=polygon_to_msg(shapes.get('H')))
    assert by_poly.success, by_poly.message
    assert by_poly.form_closure == by_name.form_closure
    assert by_poly.reward == pytest.approx(by_name.reward, rel=1e-3, abs=1e-4)


def _move_one_pin(grasp, pin, dx_pin):
    """
    Params and pose that move pin ``pin`` by ``dx_pin`` along x_G, the others fixed.

    Pin x-coordinates relative to the object are linear in (p1, p2, r, object x):
    f1 = r/2 - p1/2 - x, f2 = r/2 + p1/2 - x, f3 = -r/2 - p2/2 - x, f4 = -r/2 + p2/2 - x.
    """
    m = np.array([[-.5, 0, .5, -1], [.5, 0, .5, -1], [0, -.5, -.5, -1], [0, .5, -.5, -1]])
    target = np.zeros(4)
    target[pin] = dx_pin
    dp1, dp2, dr, dx = np.linalg.solve(m, target)
    return dict(p1=grasp.p1 + dp1, p2=grasp.p2 + dp2, r=grasp.r + dr, x=grasp.x + dx)


def _gap_after_move(planned, poly, pin, step):
    """(gap m of the moved pin to the contour, request fields) for a move along x_G."""
    spec = gripper.default_spec()
    f = _move_one_pin(planned, pin, step)
    if not all(lo <= f[k] <= hi for k, (lo, hi) in spec.ranges.items() if k in f):
        return None, f
    pins_g = gripper.pins_from_params(np.array([f['p1'], f['p2'], planned.q, f['r']]))
    pins_o = fp_polygon.inverse_transform_points(pins_g, f['x'], planned.y, planned.gamma)
    shape = shapely.Polygon(poly)
    centre = shapely.Point(pins_o[pin])
    if shape.contains(centre):
        return None, f
    return shape.exterior.distance(centre) - spec.pin_radius, f


def test_pin_moved_2mm_off_costs_its_distance(graph, planned):
    """One pin moved off the contour until it is 2 mm away: reward -0.002 (Eq. 5)."""
    poly = shapes.get('H')
    found = []
    for pin in range(4):
        for sign in (1.0, -1.0):
            lo, hi = 0.0, 0.01  # m of travel along x_G, bisected to a 2 mm gap
            gap, _ = _gap_after_move(planned, poly, pin, sign * hi)
            if gap is None or gap < 0.002:
                continue
            for _ in range(40):
                mid = (lo + hi) / 2
                gap, _ = _gap_after_move(planned, poly, pin, sign * mid)
                lo, hi = (mid, hi) if gap is None or gap < 0.002 else (lo, mid)
            gap, f = _gap_after_move(planned, poly, pin, sign * hi)
            found.append((hi, gap, f))
    assert found, 'no pin of the planned grasp can be moved 2 mm off along x_G'
    _, gap, f = min(found, key=lambda c: c[0])
    assert gap == pytest.approx(0.002, abs=1e-6)
    res = evaluate(graph, planned, shape='H', **f)
    assert res.success, res.message
    assert not res.form_closure
    assert sum(res.on_contour) == 3
    assert res.reward == pytest.approx(-0.002, abs=5e-5)


@pytest.mark.parametrize('fields, reason', [
    ({'shape': 'H', 'x': math.nan}, 'not finite'),
    ({'shape': 'H', 'p1': 0.5}, 'p1'),
    ({'shape': 'H', 'q': -0.01}, 'q'),
    ({'shape': 'blob'}, 'blob'),
    ({}, 'exactly one'),
    ({'shape': 'H', 'use_camera': True}, 'exactly one'),
    ({'use_camera': True}, 'camera'),
])
def test_bad_requests_get_clear_errors(graph, planned, fields, reason):
    """Malformed requests answer success false with the reason; the node keeps serving."""
    res = evaluate(graph, planned, **fields)
    assert not res.success
    assert reason in res.message
    ok = evaluate(graph, planned, shape='H')
    assert ok.success, ok.message


@pytest.mark.parametrize('points', [
    [(0.0, 0.0), (0.01, 0.0)],
    [(0.0, 0.0), (0.02, 0.02), (0.02, 0.0), (0.0, 0.02)],
    [(0.0, 0.0), (math.nan, 0.0), (0.0, 0.01)],
])
def test_bad_polygons_get_clear_errors(graph, planned, points):
    """Degenerate, self-intersecting and NaN polygons are refused by both services."""
    poly = polygon_to_msg(np.array(points, dtype=float))
    res = evaluate(graph, planned, polygon=poly)
    assert not res.success and 'polygon' in res.message
    plan_res = graph.call(PlanGrasp, '/plan_grasp', PlanGrasp.Request(polygon=poly))
    assert not plan_res.success and 'polygon' in plan_res.message
    assert evaluate(graph, planned, shape='H').success


def test_plan_is_cached_and_repeatable(graph, planned):
    """A repeated /plan_grasp for the same object answers the same grasp."""
    again = graph.call(PlanGrasp, '/plan_grasp', PlanGrasp.Request(shape='H'))
    assert again.success
    assert (again.grasp.p1, again.grasp.q, again.grasp.gamma) == \
        (planned.p1, planned.q, planned.gamma)


def _wavy(n, lobes):
    """Return an ``n``-vertex cross-section (m): a 30 mm circle with ``lobes`` 4 mm lobes."""
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    r = 0.03 + 0.004 * np.sin(lobes * t)
    return np.c_[r * np.cos(t), r * np.sin(t)]


def test_huge_polygon_refused_while_another_client_plans(graph, planned):
    """
    A 5000-vertex polygon is refused at once by both services while plans still run.

    Another client's four valid 512-vertex plans (~0.4 s each) are in flight meanwhile;
    the refusals and a valid /gqs come back before they are all done, and they succeed.
    """
    other = graph.node.create_client(PlanGrasp, '/plan_grasp')
    assert other.wait_for_service(timeout_sec=30.0)
    busy = [other.call_async(PlanGrasp.Request(polygon=polygon_to_msg(_wavy(512, k))))
            for k in (40, 41, 43, 47)]
    huge = polygon_to_msg(_wavy(5000, 7))
    t0 = time.monotonic()
    refused = [graph.call(PlanGrasp, '/plan_grasp', PlanGrasp.Request(polygon=huge)),
               evaluate(graph, planned, polygon=huge)]
    ok = evaluate(graph, planned, shape='H')
    served = time.monotonic() - t0
    still_planning = not all(f.done() for f in busy)
    for res in refused:
        assert not res.success
        assert '5000 vertices' in res.message and 'max_vertices = 512' in res.message
    assert ok.success, ok.message
    assert still_planning, f'the refusals waited for the plans ({served:.2f} s)'
    assert graph.spin_until(lambda: all(f.done() for f in busy), 60.0)
    assert all(f.result().success for f in busy), [f.result().message for f in busy]
