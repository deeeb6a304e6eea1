"""Tests of the message <-> numpy conversions shared by the fourpin nodes (no DDS)."""

import math

import numpy as np
import pytest
from fourpin_ros.conversions import (
    camera_info_msg,
    depth_to_msg,
    goal_to_trial,
    grasp_to_msg,
    image_to_msg,
    msg_to_depth,
    msg_to_grasp,
    msg_to_image,
    msg_to_polygon,
    msgs_to_points,
    polygon_to_msg,
    result_to_trial,
    seconds,
    to_duration,
    to_time,
    transform_to_msg,
    trial_to_result,
)
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image

from fourpin import polygon as fp_polygon
from fourpin import shapes
from fourpin.frames import rot_z, top_down
from fourpin.gripper import pins_from_params
from fourpin.planner import plan
from fourpin.sequence import Trial
from fourpin.vision.camera import CameraModel
from fourpin_msgs.action import ExecuteGrasp


def test_image_round_trip_through_serialisation():
    """An RGB array survives message creation, CDR serialisation and the zero-copy view."""
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (32, 48, 3), dtype=np.uint8)
    msg = image_to_msg(rgb, frame_id='camera_link')
    assert (msg.height, msg.width, msg.step, msg.encoding) == (32, 48, 144, 'rgb8')
    back = msg_to_image(deserialize_message(serialize_message(msg), Image))
    np.testing.assert_array_equal(back, rgb)


def test_image_view_honours_row_padding():
    """Rows padded beyond 3 * width bytes are cropped, not mis-read."""
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = image_to_msg(rgb)
    padded = np.zeros((2, 12), np.uint8)
    padded[:, :9] = rgb.reshape(2, 9)
    msg.step = 12
    msg.data = padded.tobytes()
    np.testing.assert_array_equal(msg_to_image(msg), rgb)


@pytest.mark.parametrize('bad', [np.zeros((4, 4), np.uint8), np.zeros((4, 4, 3), np.float32),
                                 np.zeros((4, 4, 4), np.uint8)])
def test_image_to_msg_refuses_non_rgb8(bad):
    """Only (H, W, 3) uint8 arrays become rgb8 images."""
    with pytest.raises(ValueError, match='uint8'):
        image_to_msg(bad)


def test_msg_to_image_refuses_wrong_encoding_and_size():
    """Another encoding or a truncated buffer is a clear ValueError."""
    msg = image_to_msg(np.zeros((4, 4, 3), np.uint8))
    msg.encoding = 'bgr8'
    with pytest.raises(ValueError, match='rgb8'):
        msg_to_image(msg)
    msg.encoding = 'rgb8'
    msg.data = msg.data[:-1]
    with pytest.raises(ValueError, match='does not match'):
        msg_to_image(msg)


def test_polygon_round_trip_within_float32():
    """Polygon messages carry float32 points: the round trip is exact to 1e-8 m."""
    poly = shapes.get('star')
    back = msg_to_polygon(polygon_to_msg(poly))
    np.testing.assert_allclose(back, poly, atol=1e-8)
    assert msg_to_polygon(polygon_to_msg(np.zeros((0, 2)))).shape == (0, 2)


def test_camera_info_carries_k_and_projection():
    """The CameraInfo k is the camera matrix K and p = [K | 0]."""
    cam = CameraModel.from_config()
    info = camera_info_msg(cam.K, cam.width, cam.height)
    np.testing.assert_allclose(np.reshape(info.k, (3, 3)), cam.K)
    np.testing.assert_allclose(np.reshape(info.p, (3, 4))[:, :3], cam.K)
    assert (info.width, info.height) == (cam.width, cam.height)


def test_grasp_round_trip():
    """A planned grasp survives Grasp msg conversion (params, pose, pins, quality)."""
    best = plan(shapes.get('cube'))
    back = msg_to_grasp(grasp_to_msg(best))
    np.testing.assert_allclose(back.params.as_array(), best.params.as_array())
    np.testing.assert_allclose(back.pose, best.pose)
    np.testing.assert_allclose(back.pins, best.pins)
    assert back.form_closure == best.form_closure and back.gqs == pytest.approx(best.gqs)


def test_transform_message_carries_the_pose():
    """A 4x4 pose becomes a TransformStamped whose quaternion rotates vectors the same way."""
    t = top_down(0.4, -0.1, 0.25, yaw=0.7) @ rot_z(0.2)
    msg = transform_to_msg('world', 'gripper_frame', t)
    assert (msg.header.frame_id, msg.child_frame_id) == ('world', 'gripper_frame')
    tr, q = msg.transform.translation, msg.transform.rotation
    assert (tr.x, tr.y, tr.z) == pytest.approx(tuple(t[:3, 3]))
    w, v = q.w, np.array([q.x, q.y, q.z])
    assert w * w + v @ v == pytest.approx(1.0)
    x = np.array([0.3, -0.2, 0.5])      # x' = x + 2w (v x x) + 2 v x (v x x)
    rotated = x + 2 * w * np.cross(v, x) + 2 * np.cross(v, np.cross(v, x))
    assert rotated == pytest.approx(t[:3, :3] @ x)


def test_times_round_to_the_nearest_nanosecond_across_whole_seconds():
    """Simulated time a hair below a whole second (2 ms steps) is that second, not 1 s early."""
    t = 0.0
    for _ in range(250):
        t += 10 * 0.002     # sim_node's chunks of 10 steps: 4.999999999999981 s
    assert t < 5.0
    stamp = to_time(t)
    assert (stamp.sec, stamp.nanosec) == (5, 0)
    assert seconds(to_time(12.3456789)) == pytest.approx(12.3456789, abs=1e-9)
    d = to_duration(1.5)
    assert (d.sec, d.nanosec) == (1, 500_000_000) and seconds(d) == 1.5


def _trial(**fields):
    """Return a Trial of object 3, trial 1: held under the force, certified, unless told."""
    values = dict(object=3, trial=1, planned=True, grasped=True, held=True, held_5n=True,
                  held_beyond=(), held_any=True, held_5n_any=True, attempts=1,
                  planning_time_s=0.012, drift=((1e-4, 2e-3), (3e-4, 1e-3)), failure='',
                  message='held', certified=True, reached_closure=True,
                  params=(0.03, 0.02, 0.041, 0.004), pose=(0.002, -0.001, 0.3),
                  contacts=(True, True, False, True), object_pose=(0.001, 0.002, 0.05))
    return Trial(**{**values, **fields})


def test_trial_survives_the_grasp_result_round_trip():
    """Trial -> GraspResult -> Trial keeps what the message carries, field by field."""
    t = _trial()
    r = trial_to_result(t, 5.0, 0.002)
    assert r.disturbance_n == 5.0 and r.held_under_disturbance and r.grasp.pin_radius == 0.002
    assert r.grasp.planning_time_s == r.planning_time_s == pytest.approx(0.012)
    back = result_to_trial(r, t.object, t.trial, t.message)
    carried = ('object', 'trial', 'planned', 'grasped', 'held', 'held_5n', 'held_any',
               'held_5n_any', 'failure', 'message', 'certified', 'reached_closure', 'contacts')
    assert {f: getattr(back, f) for f in carried} == {f: getattr(t, f) for f in carried}
    for f in ('params', 'pose', 'object_pose', 'planning_time_s'):
        np.testing.assert_allclose(getattr(back, f), getattr(t, f), err_msg=f)
    assert back.drift == () and back.attempts == 1     # not in the message


def test_grasp_result_pins_are_the_closed_pins_in_the_view_frame():
    """The result's pins are f1..f4 of the closed params, moved from {G} into {V}."""
    t = _trial()
    r = trial_to_result(t, 5.0, 0.002)
    pins_g = fp_polygon.transform(msgs_to_points(r.grasp.pins), *t.pose)   # {V} -> {G}
    np.testing.assert_allclose(pins_g, pins_from_params(np.array(t.params)), atol=1e-12)


def test_grasp_result_without_disturbance_or_close():
    """No force: not held under it, force 0; no close: no grasp filled in, no plan: NaN."""
    r = trial_to_result(_trial(), None, 0.002)
    assert not r.held_under_disturbance and not r.held_under_disturbance_any
    assert r.disturbance_n == 0.0 and r.held
    unplanned = _trial(planned=False, grasped=False, held=False, held_5n=False,
                       held_any=False, held_5n_any=False, failure='no_grasp', contacts=(),
                       params=(), pose=(), object_pose=(), certified=False,
                       reached_closure=False)
    r = trial_to_result(unplanned, 5.0, 0.002)
    assert r.planning_time_s == 0.0 and r.grasp.q == 0.0 and not any(r.contacts)
    back = result_to_trial(r, 3, 1, 'none')
    assert not back.planned and math.isnan(back.planning_time_s) and back.failure == 'no_grasp'


def test_goal_to_trial_reads_the_seeds_and_checks_them():
    """A goal's seeds and force are the trial's arguments; bad ones are a clear ValueError."""
    goal = ExecuteGrasp.Goal(disturb=True, disturbance_n=5.0, seed=7, object_index=2, trial=1)
    assert goal_to_trial(goal) == (2, 1, 7, 5.0)
    assert goal_to_trial(ExecuteGrasp.Goal(disturbance_n=5.0))[3] is None
    for fields, reason in (({'disturb': True, 'disturbance_n': math.nan}, 'disturbance_n'),
                           ({'disturb': True, 'disturbance_n': 101.0}, 'disturbance_n'),
                           ({'seed': -3}, 'seed must be >= 0, got -3'),
                           ({'object_index': -1}, 'object_index'), ({'trial': -1}, 'trial')):
        with pytest.raises(ValueError, match=reason):
            goal_to_trial(ExecuteGrasp.Goal(**fields))


def test_depth_images_round_trip_as_32fc1_through_serialisation():
    """A depth image (m, inf where nothing is seen) survives 32FC1 and a serialisation."""
    depth = np.random.default_rng(3).uniform(0.05, 0.9, (4, 6)).astype(np.float32)
    depth[0, 0] = np.inf
    msg = depth_to_msg(depth, frame_id='camera_optical_frame')
    assert (msg.encoding, msg.step, msg.height, msg.width) == ('32FC1', 24, 4, 6)
    back = msg_to_depth(deserialize_message(serialize_message(msg), Image))
    assert back.dtype == np.float32 and np.array_equal(back, depth)
    with pytest.raises(ValueError, match='32FC1'):
        msg_to_depth(image_to_msg(np.zeros((4, 6, 3), np.uint8)))
    with pytest.raises(ValueError, match='depth image'):
        depth_to_msg(np.zeros((4, 6, 1)))
