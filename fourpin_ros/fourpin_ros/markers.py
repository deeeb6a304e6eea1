"""
The planned grasp as a ``visualization_msgs/MarkerArray`` (RViz, Foxglove).

All markers are in the gripper frame {G} (``frame_locked``: they ride with the gripper, where
the grasp is planned): the object's outline as the camera saw it (a line strip on its top
face), the four pins (cylinders of the pin radius and length), the two palms (boxes through
their pin pairs) and a text with the GQS, the closure and the trial's outcome.
:func:`plan_markers` draws a plan as the camera saw it, :func:`add_outcome` adds the trial's
outcome to its text, :func:`clear_markers` removes them (RViz's DELETEALL of the namespace).
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from fourpin import polygon as fp_polygon
from fourpin.gqs import GraspScorer
from fourpin.gripper import GripperSpec, pins_from_params
from fourpin.sequence import Plan
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import polygon_from_image
from fourpin_ros.conversions import pose_to_msg

NAMESPACE = 'fourpin_grasp'
OUTLINE = ColorRGBA(r=0.95, g=0.55, b=0.1, a=1.0)
PIN = ColorRGBA(r=0.75, g=0.75, b=0.8, a=1.0)
PALM = ColorRGBA(r=0.3, g=0.3, b=0.35, a=0.8)
TEXT = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
PALM_SIZE = (0.004, 0.008)   # m, palm bar width (y) and thickness (z) drawn


def _marker(kind: int, index: int, frame: str, stamp: Time, color: ColorRGBA) -> Marker:
    m = Marker(type=kind, id=index, ns=NAMESPACE, action=Marker.ADD, color=color,
               frame_locked=True)
    m.header.frame_id, m.header.stamp = frame, stamp
    m.pose.orientation.w = 1.0
    return m


def _at(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def clear_markers() -> MarkerArray:
    """Build the MarkerArray that deletes every grasp marker shown."""
    return MarkerArray(markers=[Marker(ns=NAMESPACE, action=Marker.DELETEALL)])


def grasp_markers(frame: str, stamp: Time, outline: np.ndarray, depth: float,
                  pins: np.ndarray, pin_radius: float, pin_length: float,
                  text: str) -> MarkerArray:
    """
    Build the markers of a grasp in ``frame`` ({G}; every length in m).

    ``outline`` (N, 2): the object's cross-section in {G} at ``depth`` along z_G (its top
    face); ``pins`` (4, 2): f1..f4 in {G} (palm 1 holds f1 f2, palm 2 f3 f4).
    """
    out = MarkerArray()
    line = _marker(Marker.LINE_STRIP, 0, frame, stamp, OUTLINE)
    line.scale.x = 0.001
    loop = np.vstack([outline, outline[:1]])
    line.points = [Point(x=float(x), y=float(y), z=float(depth)) for x, y in loop]
    out.markers.append(line)
    for k, (x, y) in enumerate(np.asarray(pins, float)):
        pin = _marker(Marker.CYLINDER, 1 + k, frame, stamp, PIN)
        pin.pose = pose_to_msg(_at(x, y, pin_length / 2))
        pin.scale.x = pin.scale.y = 2 * pin_radius
        pin.scale.z = pin_length
        out.markers.append(pin)
    for k, (a, b) in enumerate(((pins[0], pins[1]), (pins[2], pins[3]))):
        palm = _marker(Marker.CUBE, 5 + k, frame, stamp, PALM)
        mid = (np.asarray(a) + np.asarray(b)) / 2
        palm.pose = pose_to_msg(_at(mid[0], mid[1], -PALM_SIZE[1] / 2))
        palm.scale.x = abs(a[0] - b[0]) + 2 * pin_radius
        palm.scale.y, palm.scale.z = PALM_SIZE
        out.markers.append(palm)
    label = _marker(Marker.TEXT_VIEW_FACING, 7, frame, stamp, TEXT)
    label.pose = pose_to_msg(_at(0.0, 0.0, -0.03))
    label.scale.z = 0.012
    label.text = text
    out.markers.append(label)
    return out


def plan_markers(frame: str, stamp: Time, rgb: np.ndarray, camera: CameraModel, plan: Plan,
                 depth: float, spec: GripperSpec) -> tuple[MarkerArray, str]:
    """
    Build the markers of a plan made on the view image ``rgb`` (H, W, 3) uint8.

    The outline is the one recovered from the image with ``camera``, placed in {G} by the
    plan's pose of {V}, at ``depth`` (m) along z_G; the text gives its GQS (Eq. 5 on that
    outline, the score the plan is judged by, ~25 ms) and closure. Returns (markers, why
    there is no GQS: '' when there is one); an outline that cannot be recovered or scored
    shows no outline.
    """
    params, pose, source, why = plan.params, plan.pose, plan.source, ''
    try:
        seen = polygon_from_image(rgb, camera)    # in the view frame {V}
        ev = GraspScorer(seen).evaluate(params, pose)
        outline = fp_polygon.transform(seen, *pose)
        text = (f'{source}: GQS {ev.gqs:.3f}, '
                f"{'form closure' if ev.form_closure else 'no closure'}")
    except ValueError as e:
        why = str(e)
        outline, text = np.zeros((1, 2)), f'{source}: no GQS ({e})'
    return grasp_markers(frame, stamp, outline, depth, pins_from_params(params.as_array()),
                         spec.pin_radius, spec.pin_length, text), why


def add_outcome(markers: MarkerArray, held: bool, certified: bool) -> MarkerArray:
    """Add a trial's outcome to the text of its plan's markers (in place); return them."""
    markers.markers[-1].text += (f"\nheld {'yes' if held else 'no'}, "
                                 f"certified {'yes' if certified else 'no'}")
    return markers
