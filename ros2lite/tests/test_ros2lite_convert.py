"""ros2lite's YAML <-> message conversion and interface lookup (in-process, no DDS)."""

from __future__ import annotations

import pytest
import yaml
from hypothesis import example, given, settings
from hypothesis import strategies as st

_BUILD = "fourpin_msgs not built: run `make setup; . ./env.sh`"
msg = pytest.importorskip("fourpin_msgs.msg", reason=_BUILD)
srv = pytest.importorskip("fourpin_msgs.srv", reason=_BUILD)
std_msgs = pytest.importorskip("std_msgs.msg")
convert = pytest.importorskip("ros2lite.convert")
interfaces = pytest.importorskip("ros2lite.interfaces")


def test_nested_messages_fixed_arrays_and_sequences() -> None:
    """Nested mappings, a fixed array of messages and a sequence fill the message."""
    request = convert.set_fields(srv.EvaluateGrasp.Request(), convert.parse_yaml(
        "{shape: '', polygon: {points: [{x: 1, y: 2}, {x: 3}]}, p1: 0.02, q: 1, gamma: -0.5}"
    ))
    assert [(p.x, p.y) for p in request.polygon.points] == [(1.0, 2.0), (3.0, 0.0)]
    assert request.q == 1.0 and isinstance(request.q, float)
    assert request.p1 == 0.02 and request.gamma == -0.5
    grasp = convert.set_fields(msg.Grasp(), {"pins": [{"x": float(i)} for i in range(4)]})
    assert [p.x for p in grasp.pins] == [0.0, 1.0, 2.0, 3.0]


def test_unknown_field_names_the_field_and_the_valid_ones() -> None:
    """An unknown key is refused with its full path and the valid field names."""
    with pytest.raises(ValueError, match=r"no field 'grasp\.pinz'.*valid fields: p1, p2, q"):
        convert.set_fields(msg.GraspResult(), {"grasp": {"pinz": []}})


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"p1": "abc"}, r"'p1' needs a number"),
        ({"p1": True}, r"'p1' needs a number"),
        ({"use_camera": 1}, r"'use_camera' needs a bool"),
        ({"polygon": [1, 2]}, r"'polygon' of type 'geometry_msgs/msg/Polygon' needs a mapping"),
        ({"polygon": {"points": {"x": 1}}}, r"'polygon.points' needs a list"),
        ({"polygon": {"points": [{"x": "a"}]}}, r"'polygon.points\[0\].x' needs a number"),
    ],
)
def test_bad_values_are_refused_with_the_field_path(values: dict, message: str) -> None:
    """Wrong value types raise ValueError naming where they are."""
    with pytest.raises(ValueError, match=message):
        convert.set_fields(srv.EvaluateGrasp.Request(), values)


def test_fixed_array_length_and_integer_range() -> None:
    """A fixed array needs exactly its size; integers must fit their type."""
    with pytest.raises(ValueError, match=r"'pins' needs exactly 4 items, got 3"):
        convert.set_fields(msg.Grasp(), {"pins": [{}, {}, {}]})
    with pytest.raises(ValueError, match=r"'seed': 2147483648 is out of range for int32"):
        convert.set_fields(srv.SpawnObject.Request(), {"seed": 2**31})
    with pytest.raises(ValueError, match=r"'seed' needs an integer"):
        convert.set_fields(srv.SpawnObject.Request(), {"seed": 1.5})


def test_header_auto_and_stamp_now_are_left_to_stamp() -> None:
    """``header: auto`` / ``stamp: now`` give setters stamping the message later (ros2cli)."""
    geometry = pytest.importorskip("geometry_msgs.msg")
    builtin = pytest.importorskip("builtin_interfaces.msg")
    stamps: list = []
    auto = convert.set_fields(geometry.PointStamped(), {"header": "auto", "point": {"x": 1}},
                              stamps=stamps)
    now = convert.set_fields(geometry.PointStamped(),
                             {"header": {"stamp": "now", "frame_id": "map"}}, stamps=stamps)
    assert len(stamps) == 2 and auto.header.stamp.sec == 0
    for stamp in stamps:
        stamp(builtin.Time(sec=12, nanosec=34))
    assert (auto.header.stamp.sec, auto.header.stamp.nanosec) == (12, 34)
    assert (now.header.stamp.sec, now.header.stamp.nanosec, now.header.frame_id) == (12, 34, "map")
    with pytest.raises(ValueError, match="'header' of type 'std_msgs/msg/Header' needs a mapping"):
        convert.set_fields(geometry.PointStamped(), {"header": "auto"})  # not without stamps
    with pytest.raises(ValueError, match="'header.stamp' of type"):
        convert.set_fields(geometry.PointStamped(), {"header": {"stamp": "later"}}, stamps=[])


def test_parse_yaml_needs_a_mapping() -> None:
    """Empty input is an empty request; a non-mapping or broken YAML is refused."""
    assert convert.parse_yaml("") == {} and convert.parse_yaml("{}") == {}
    with pytest.raises(ValueError, match="dictionary"):
        convert.parse_yaml("[1, 2]")
    with pytest.raises(ValueError, match="invalid YAML"):
        convert.parse_yaml("{a: [1, 2}")


@settings(max_examples=30, deadline=None)
@given(
    values=st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=4,
                    max_size=4),
    text=st.text(max_size=20),
    flag=st.booleans(),
)
@example(values=[0.0] * 4, text="a\x85b\u2028c\u2029", flag=False)  # YAML line breaks
def test_yaml_round_trip(values: list[float], text: str, flag: bool) -> None:
    """A message printed by to_yaml and read back by set_fields is the same message."""
    result = msg.GraspResult(object_name=text, held=flag, disturbance_n=values[0])
    for pin, v in zip(result.grasp.pins, values, strict=True):
        pin.x = v
    back = convert.set_fields(msg.GraspResult(), yaml.safe_load(convert.to_yaml(result)))
    assert back == result


def test_to_yaml_truncates_long_sequences_and_strings() -> None:
    """Sequences and strings longer than truncate_length end in '...' (as ros2cli)."""
    ten = std_msgs.UInt8MultiArray(data=list(range(10)))
    plain = yaml.safe_load(convert.to_yaml(ten, truncate_length=3))
    assert plain["data"] == [0, 1, 2, "..."]
    assert convert.to_yaml(std_msgs.String(data="abcdef"), truncate_length=2) == "data: ab...\n"
    summary = yaml.safe_load(convert.to_yaml(std_msgs.UInt8MultiArray(data=[1, 2]), no_arr=True))
    assert summary["data"] == "<sequence type: uint8, length: 2>"


def test_interface_lookup() -> None:
    """Type names with or without the kind resolve; bad ones give a clear error."""
    assert interfaces.get_type("std_msgs/String", "msg") is std_msgs.String
    parts = interfaces.split_type("fourpin_msgs/srv/PlanGrasp")
    assert parts == ("fourpin_msgs", "srv", "PlanGrasp")
    with pytest.raises(ValueError, match="expected 'pkg/msg/Name'"):
        interfaces.get_type("String", "msg")
    with pytest.raises(ValueError, match="is not a srv type"):
        interfaces.get_type("std_msgs/msg/String", "srv")
    with pytest.raises(ValueError, match=r"fourpin_msgs/msg has .*GripperCommand"):
        interfaces.get_type("fourpin_msgs/msg/Nope", "msg")
    action = interfaces.get_type("fourpin_msgs/action/ExecuteGrasp", "action")
    assert action.Goal().get_fields_and_field_types()["method"] == "string"
    with pytest.raises(ValueError, match=r"fourpin_msgs/action has ExecuteGrasp$"):
        interfaces.get_type("fourpin_msgs/action/Nope", "action")
    shown = interfaces.show("fourpin_msgs/msg/GraspResult").splitlines()
    assert "\tgeometry_msgs/Point[4] pins" in shown
