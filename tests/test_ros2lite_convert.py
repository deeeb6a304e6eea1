"""ros2lite's YAML <-> message conversion and interface lookup (in-process, no DDS)."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("fourpin_msgs", reason="fourpin_msgs not built: run `make setup; . ./env.sh`")

import yaml  # noqa: E402
from fourpin_msgs.msg import Grasp, GraspResult  # noqa: E402
from fourpin_msgs.srv import EvaluateGrasp, SpawnObject  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from std_msgs.msg import String, UInt8MultiArray  # noqa: E402

from ros2lite.convert import parse_yaml, set_fields, to_yaml  # noqa: E402
from ros2lite.interfaces import get_type, show, split_type  # noqa: E402


def test_nested_messages_fixed_arrays_and_sequences() -> None:
    """Nested mappings, a fixed array of messages and a sequence fill the message."""
    request = set_fields(EvaluateGrasp.Request(), parse_yaml(
        "{shape: '', polygon: {points: [{x: 1, y: 2}, {x: 3}]}, p1: 0.02, q: 1, gamma: -0.5}"
    ))
    assert [(p.x, p.y) for p in request.polygon.points] == [(1.0, 2.0), (3.0, 0.0)]
    assert request.q == 1.0 and isinstance(request.q, float)
    assert request.p1 == 0.02 and request.gamma == -0.5
    grasp = set_fields(Grasp(), {"pins": [{"x": float(i)} for i in range(4)]})
    assert [p.x for p in grasp.pins] == [0.0, 1.0, 2.0, 3.0]


def test_unknown_field_names_the_field_and_the_valid_ones() -> None:
    """An unknown key is refused with its full path and the valid field names."""
    with pytest.raises(ValueError, match=r"no field 'grasp\.pinz'.*valid fields: p1, p2, q"):
        set_fields(GraspResult(), {"grasp": {"pinz": []}})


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
        set_fields(EvaluateGrasp.Request(), values)


def test_fixed_array_length_and_integer_range() -> None:
    """A fixed array needs exactly its size; integers must fit their type."""
    with pytest.raises(ValueError, match=r"'pins' needs exactly 4 items, got 3"):
        set_fields(Grasp(), {"pins": [{}, {}, {}]})
    with pytest.raises(ValueError, match=r"'seed': 2147483648 is out of range for int32"):
        set_fields(SpawnObject.Request(), {"seed": 2**31})
    with pytest.raises(ValueError, match=r"'seed' needs an integer"):
        set_fields(SpawnObject.Request(), {"seed": 1.5})


def test_parse_yaml_needs_a_mapping() -> None:
    """Empty input is an empty request; a non-mapping or broken YAML is refused."""
    assert parse_yaml("") == {} and parse_yaml("{}") == {}
    with pytest.raises(ValueError, match="dictionary"):
        parse_yaml("[1, 2]")
    with pytest.raises(ValueError, match="invalid YAML"):
        parse_yaml("{a: [1, 2}")


@settings(max_examples=30, deadline=None)
@given(
    values=st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=4,
                    max_size=4),
    text=st.text(max_size=20),
    flag=st.booleans(),
)
def test_yaml_round_trip(values: list[float], text: str, flag: bool) -> None:
    """A message printed by to_yaml and read back by set_fields is the same message."""
    result = GraspResult(object_name=text, held=flag, disturbance_n=values[0])
    for pin, v in zip(result.grasp.pins, values, strict=True):
        pin.x = v
    back = set_fields(GraspResult(), yaml.safe_load(to_yaml(result)))
    assert back == result


def test_to_yaml_truncates_long_sequences_and_strings() -> None:
    """Sequences and strings longer than truncate_length end in '...' (as ros2cli)."""
    plain = yaml.safe_load(to_yaml(UInt8MultiArray(data=list(range(10))), truncate_length=3))
    assert plain["data"] == [0, 1, 2, "..."]
    assert to_yaml(String(data="abcdef"), truncate_length=2) == "data: ab...\n"
    summary = yaml.safe_load(to_yaml(UInt8MultiArray(data=[1, 2]), no_arr=True))
    assert summary["data"] == "<sequence type: uint8, length: 2>"


def test_interface_lookup() -> None:
    """Type names with or without the kind resolve; bad ones give a clear error."""
    assert get_type("std_msgs/String", "msg") is String
    assert split_type("fourpin_msgs/srv/PlanGrasp") == ("fourpin_msgs", "srv", "PlanGrasp")
    with pytest.raises(ValueError, match="expected 'pkg/msg/Name'"):
        get_type("String", "msg")
    with pytest.raises(ValueError, match="is not a srv type"):
        get_type("std_msgs/msg/String", "srv")
    with pytest.raises(ValueError, match=r"fourpin_msgs/msg has .*GripperCommand"):
        get_type("fourpin_msgs/msg/Nope", "msg")
    assert "\tgeometry_msgs/Point[4] pins" in show("fourpin_msgs/msg/GraspResult").splitlines()
