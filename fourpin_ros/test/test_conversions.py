"""Tests of the message <-> numpy conversions shared by the fourpin nodes (no DDS)."""

import numpy as np
import pytest
from fourpin_ros.conversions import (
    camera_info_msg,
    grasp_to_msg,
    image_to_msg,
    msg_to_grasp,
    msg_to_image,
    msg_to_polygon,
    polygon_to_msg,
    seconds,
    to_duration,
    to_time,
    transform_to_msg,
)
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image

from fourpin import shapes
from fourpin.frames import rot_z, top_down
from fourpin.planner import plan
from fourpin.vision.camera import CameraModel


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
