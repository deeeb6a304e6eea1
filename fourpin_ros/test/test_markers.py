"""The plan's markers: the outline seen, its GQS in the text, the outcome added (no DDS)."""

import numpy as np
from builtin_interfaces.msg import Time
from fourpin_ros.markers import add_outcome, clear_markers, plan_markers
from visualization_msgs.msg import Marker

from fourpin import shapes
from fourpin.gripper import default_spec
from fourpin.methods import plan_polygon
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import polygon_from_image


def test_plan_markers_show_the_outline_seen_and_its_score():
    """A planner's plan of the cube, as the camera saw it: outline, pins, palms, GQS text."""
    cam, spec = CameraModel.from_config(), default_spec()
    rgb = cam.render_polygon(shapes.get('cube'))
    plan = plan_polygon(polygon_from_image(rgb, cam))
    markers, why = plan_markers('gripper_frame', Time(sec=3), rgb, cam, plan, 0.01, spec)
    assert why == ''
    kinds = [m.type for m in markers.markers]
    assert kinds == [Marker.LINE_STRIP, *[Marker.CYLINDER] * 4, Marker.CUBE, Marker.CUBE,
                     Marker.TEXT_VIEW_FACING]
    assert all(m.header.frame_id == 'gripper_frame' for m in markers.markers)
    outline = markers.markers[0].points
    assert len(outline) > 4 and all(p.z == 0.01 for p in outline)
    assert markers.markers[-1].text.startswith('planner: GQS ')
    assert 'form closure' in markers.markers[-1].text
    add_outcome(markers, True, False)
    assert markers.markers[-1].text.endswith('\nheld yes, certified no')


def test_plan_markers_without_an_outline_say_why():
    """An image with no object: no outline and no GQS, the reason returned and shown."""
    cam, spec = CameraModel.from_config(), default_spec()
    plan = plan_polygon(shapes.get('cube'))
    blank = np.zeros((cam.height, cam.width, 3), np.uint8)
    markers, why = plan_markers('gripper_frame', Time(), blank, cam, plan, 0.01, spec)
    assert why and f'no GQS ({why})' in markers.markers[-1].text
    assert len(markers.markers[0].points) == 2     # the one point, closed
    assert clear_markers().markers[0].action == Marker.DELETEALL
