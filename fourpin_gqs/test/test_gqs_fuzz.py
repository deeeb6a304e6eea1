"""
Fuzz test of the /gqs service: hypothesis-generated malformed EvaluateGrasp requests.

A real gqs_node process on a private ROS domain (``ROS_DOMAIN_ID`` + 2, loopback
discovery) gets random requests: random or valid shape names, random polygons (NaN, inf,
huge, degenerate, self-intersecting), random camera flags and random (often non-finite
or out-of-range) gripper values and poses. Every response must be either
``success: false`` with a message, or a valid answer with Eq. 5's semantics; the node
must still be serving afterwards.
"""

import math
import os

import numpy as np
import pytest
from fourpin_ros.processes import ClientGraph
from geometry_msgs.msg import Point32, Polygon
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fourpin import shapes
from fourpin.gripper import default_spec
from fourpin_msgs.srv import EvaluateGrasp

pytestmark = pytest.mark.graph  # a real gqs_node process

DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 2) % 232
FLOAT32_MAX = float(np.finfo(np.float32).max)
SPEC = default_spec()


class Client(ClientGraph):
    """The test's client node and executor, and the gqs_node process under test."""

    def call(self, request, timeout=30.0):
        """Call /gqs; fail when the node died or did not answer within ``timeout`` s."""
        return super().call(EvaluateGrasp, '/gqs', request, timeout)


@pytest.fixture(scope='module')
def client(tmp_path_factory):
    """Run gqs_node for this module; always stop it."""
    with Client.private(tmp_path_factory.mktemp('gqs_fuzz'), DOMAIN, 'test_gqs_fuzz') as g:
        g.procs.start('fourpin_gqs', 'gqs_node')
        yield g


def in_range(name):
    """Return floats inside the configured range of a gripper parameter (m)."""
    lo, hi = SPEC.ranges[name]
    return st.floats(lo, hi)


any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.floats(-0.1, 0.1), st.sampled_from([0.0, -0.0, 1e-12]))
# geometry_msgs/Point32 holds float32: anything a client can send, NaN and inf included
coord = st.one_of(st.floats(-FLOAT32_MAX, FLOAT32_MAX, width=32),
                  st.floats(-0.0625, 0.0625, width=32),
                  st.sampled_from([math.nan, math.inf, -math.inf]))
shape = st.one_of(st.just(''), st.sampled_from(shapes.NAMES), st.text(max_size=12))
polygon = st.one_of(
    st.just([]),
    st.lists(st.tuples(coord, coord, coord), max_size=12),
    st.sampled_from([list(map(tuple, np.c_[shapes.get(n), np.zeros(len(shapes.get(n)))]))
                     for n in ('H', 'cube')]),
)
param = st.one_of(any_float, in_range('p1'))
valid_params = st.tuples(in_range('p1'), in_range('p2'), in_range('q'), in_range('r'))
pose = st.tuples(any_float, any_float, any_float)
small_pose = st.tuples(st.floats(-0.03, 0.03), st.floats(-0.03, 0.03), st.floats(-7, 7))
any_params = st.tuples(param, param, st.one_of(any_float, in_range('q')),
                       st.one_of(any_float, in_range('r')))
objects = st.tuples(shape, polygon, st.booleans())
valid_object = st.one_of(
    st.tuples(st.sampled_from(shapes.NAMES), st.just([]), st.just(False)),
    st.tuples(st.just(''), polygon.filter(bool), st.just(False)))
FUZZ = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])


def request(obj, params, xyg):
    """Build an EvaluateGrasp request from (shape, points, use_camera), params and pose."""
    name, points, camera = obj
    req = EvaluateGrasp.Request(shape=name, use_camera=camera)
    req.polygon = Polygon(points=[Point32(x=x, y=y, z=z) for x, y, z in points])
    req.p1, req.p2, req.q, req.r = params
    req.x, req.y, req.gamma = xyg
    return req


def check_response(res):
    """Either a refusal with a reason, or an answer with Eq. 5's semantics."""
    if not res.success:
        assert res.message.strip(), 'a refusal must say why'
        return
    assert math.isfinite(res.reward) and math.isfinite(res.gqs)
    on = list(res.on_contour)
    dist = np.asarray(res.distances, dtype=float)
    assert len(on) == 4 and dist.shape == (4,) and len(res.pins) == 4
    assert np.all(np.isfinite(dist)) and np.all(dist >= 0)
    assert all(d == 0.0 for d, o in zip(dist, on, strict=True) if o)
    assert (res.reward <= 0) == (not all(on))
    if not all(on):
        assert res.reward == pytest.approx(-dist.sum(), abs=1e-12)
        assert not res.form_closure
    else:
        assert res.form_closure == (res.gqs > 1.0)


@FUZZ
@given(obj=objects, params=any_params, xyg=pose)
def test_random_requests_answered_or_refused(client, obj, params, xyg):
    """Every random request gets a well-formed answer; the node never dies."""
    check_response(client.call(request(obj, params, xyg)))


@FUZZ
@given(obj=objects, params=valid_params, xyg=small_pose)
def test_random_objects_with_valid_grasps(client, obj, params, xyg):
    """Random object fields (names, polygons, camera flag) with an in-range grasp."""
    check_response(client.call(request(obj, params, xyg)))


@FUZZ
@given(obj=valid_object, params=valid_params, xyg=st.one_of(pose, small_pose))
def test_valid_objects_with_random_poses(client, obj, params, xyg):
    """Valid objects, in-range grasps, any pose: answers keep Eq. 5's semantics."""
    check_response(client.call(request(obj, params, xyg)))


def test_node_still_serves_a_valid_request(client):
    """After the fuzzing, a valid request still succeeds."""
    req = EvaluateGrasp.Request(shape='cube', p1=0.02, p2=0.02, q=0.046, r=0.0,
                                x=0.0, y=0.0, gamma=0.0)
    res = client.call(req)
    assert res.success, res.message
    assert all(res.on_contour) and not res.form_closure
    check_response(res)
