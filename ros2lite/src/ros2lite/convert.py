"""YAML values <-> ROS messages through rclpy's message introspection.

``set_fields`` fills a message from a YAML mapping (nested messages, fixed arrays,
bounded and unbounded sequences); every error names the offending field path. Given a
``stamps`` list it also takes ros2cli's ``header: auto`` and ``stamp: now`` values.
``to_yaml`` renders a message like ros2cli's ``topic echo``.
"""

from __future__ import annotations

import array
from collections.abc import Callable
from typing import Any

import numpy as np
import yaml
from rosidl_parser import definition as idl

_INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1), "uint8": (0, 2**8 - 1), "octet": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1), "uint64": (0, 2**64 - 1),
    "char": (0, 2**8 - 1),
}


def parse_yaml(text: str) -> dict[str, Any]:
    """Parse a ros2cli-style YAML value string (``"{a: 1, b: {c: [1, 2]}}"``) into a dict.

    An empty string or ``{}`` gives an empty dict. Raises ValueError for invalid YAML or
    a value that is not a mapping.
    """
    try:
        values = yaml.safe_load(text) if text.strip() else {}
    except yaml.YAMLError as exc:
        raise ValueError(f"invalid YAML: {exc}") from None
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise ValueError(
            f"the passed value needs to be a dictionary in YAML format, got {values!r}"
        )
    return values


def fields_of(msg_or_cls: Any) -> dict[str, Any]:
    """Field name -> rosidl_parser type of a message (instance or class), in order."""
    names = msg_or_cls.get_fields_and_field_types().keys()
    return dict(zip(names, msg_or_cls.SLOT_TYPES, strict=True))


def message_type_name(msg_or_cls: Any) -> str:
    """``pkg/msg/Name`` of a message instance or class (``Name_Request`` for services)."""
    cls = msg_or_cls if isinstance(msg_or_cls, type) else type(msg_or_cls)
    pkg, kind = cls.__module__.split(".")[:2]
    return f"{pkg}/{kind}/{cls.__name__}"


# Called with a builtin_interfaces/msg/Time to fill a ``header: auto`` / ``stamp: now`` field.
StampSetter = Callable[[Any], None]


def set_fields(msg: Any, values: dict[str, Any], path: str = "",
               stamps: list[StampSetter] | None = None) -> Any:
    """Set the fields of ``msg`` from ``values`` (a YAML mapping), recursively; returns msg.

    With a ``stamps`` list, a std_msgs/Header given as ``auto`` and a
    builtin_interfaces/Time given as ``now`` are left to be stamped: a setter for each
    is appended to ``stamps`` (ros2cli's ``expand_header_auto``/``expand_time_now``).
    Raises ValueError naming the field path for an unknown field (listing the valid
    ones), a value of the wrong type, a wrong array length or an out-of-range integer.
    """
    if not isinstance(values, dict):
        raise ValueError(
            f"field '{path}' of type '{message_type_name(msg)}' needs a mapping, got {values!r}"
        )
    fields = fields_of(msg)
    for name, value in values.items():
        where = f"{path}.{name}" if path else str(name)
        if name not in fields:
            raise ValueError(
                f"'{message_type_name(msg)}' has no field '{where}'; "
                f"valid fields: {', '.join(fields) or '(none)'}"
            )
        converted = _convert(fields[name], value, where, getattr(msg, name), stamps)
        try:
            setattr(msg, name, converted)
        except (AssertionError, TypeError, ValueError) as exc:
            raise ValueError(f"field '{where}': {value!r} is not accepted ({exc})") from None
    return msg


def _convert(kind: Any, value: Any, where: str, current: Any,
             stamps: list[StampSetter] | None) -> Any:
    """Convert one YAML value to what the field of rosidl type ``kind`` accepts."""
    if isinstance(kind, idl.NamespacedType):
        nested = type(current)() if current is not None else _class_of(kind)()
        if (stamps is not None and isinstance(value, str)
                and (kind.namespaced_name(), value) in _STAMPED):
            # the message keeps a reference to ``nested``: stamping it later updates it
            stamps.append(_stamp_setter(nested))
            return nested
        return set_fields(nested, value, where, stamps)
    if isinstance(kind, idl.AbstractNestedType):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"field '{where}' needs a list, got {value!r}")
        if isinstance(kind, idl.Array) and len(value) != kind.size:
            raise ValueError(f"field '{where}' needs exactly {kind.size} items, got {len(value)}")
        if isinstance(kind, idl.BoundedSequence) and len(value) > kind.maximum_size:
            raise ValueError(
                f"field '{where}' takes at most {kind.maximum_size} items, got {len(value)}"
            )
        inner = kind.value_type
        return [_convert(inner, v, f"{where}[{i}]", None, stamps) for i, v in enumerate(value)]
    if isinstance(kind, idl.AbstractGenericString):
        if isinstance(value, (dict, list, tuple)) or value is None:
            raise ValueError(f"field '{where}' needs a string, got {value!r}")
        if isinstance(kind, (idl.BoundedString, idl.BoundedWString)) and (
            len(str(value)) > kind.maximum_size
        ):
            raise ValueError(f"field '{where}' takes at most {kind.maximum_size} characters")
        return str(value)
    return _basic(kind.typename, value, where)


_STAMPED = {(("std_msgs", "msg", "Header"), "auto"), (("builtin_interfaces", "msg", "Time"), "now")}


def _stamp_setter(target: Any) -> StampSetter:
    """A setter stamping ``target``: a Header's ``stamp``, or a Time itself."""
    def set_stamp(now: Any) -> None:
        time = target.stamp if hasattr(target, "stamp") else target
        time.sec, time.nanosec = now.sec, now.nanosec
    return set_stamp


def _basic(typename: str, value: Any, where: str) -> Any:
    """Convert a YAML scalar to a primitive field of rosidl type name ``typename``."""
    if typename == "boolean":
        if not isinstance(value, bool):
            raise ValueError(f"field '{where}' needs a bool (true/false), got {value!r}")
        return value
    if typename in ("float", "double", "long double"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"field '{where}' needs a number ({typename}), got {value!r}")
        return float(value)
    if typename == "char" and isinstance(value, str) and len(value) == 1:
        value = ord(value)
    if typename == "octet" and isinstance(value, bytes) and len(value) == 1:
        return value
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"field '{where}' needs an integer ({typename}), got {value!r}")
    low, high = _INT_RANGES.get(typename, (-(2**63), 2**64 - 1))
    if not low <= value <= high:
        raise ValueError(f"field '{where}': {value} is out of range for {typename}")
    return bytes([value]) if typename == "octet" else value


def _class_of(kind: Any) -> type:
    """The Python class of a rosidl NamespacedType (``pkg.msg.Name``)."""
    module = __import__(".".join(kind.namespaces), fromlist=[kind.name])
    return getattr(module, kind.name)


def to_plain(value: Any, truncate_length: int | None = None, no_arr: bool = False,
             no_str: bool = False) -> Any:
    """A message or field value as plain Python (dicts, lists, scalars) for YAML output.

    Like rosidl_runtime_py: sequences and strings longer than ``truncate_length`` are cut
    and end in ``'...'``; ``no_arr``/``no_str`` replace arrays/strings by a summary.
    """
    if hasattr(value, "get_fields_and_field_types"):
        return {
            name: _field_plain(getattr(value, name), kind, truncate_length, no_arr, no_str)
            for name, kind in fields_of(value).items()
        }
    if isinstance(value, bytes):
        value = "".join(chr(c) for c in value)
    if isinstance(value, str):
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + "..."
        return value
    if isinstance(value, (list, tuple, array.array, np.ndarray)):
        cut = truncate_length is not None and len(value) > truncate_length
        # slice before converting: an image's data would otherwise be listed whole
        items = [to_plain(v, truncate_length) for v in value[:truncate_length if cut else None]]
        return items + ["..."] if cut else items
    if isinstance(value, np.generic):
        return value.item()
    return value


def _field_plain(value: Any, kind: Any, truncate_length: int | None, no_arr: bool,
                 no_str: bool) -> Any:
    """One field as plain Python, honouring the ``no_arr``/``no_str`` summaries."""
    if no_arr and isinstance(kind, idl.AbstractNestedType):
        inner = kind.value_type
        inner_name = getattr(inner, "typename", None) or getattr(inner, "name", "?")
        return f"<sequence type: {inner_name}, length: {len(value)}>"
    if no_str and isinstance(kind, idl.AbstractGenericString):
        return f"<string length: {len(value)}>"
    return to_plain(value, truncate_length, no_arr, no_str)


class _Dumper(yaml.Dumper):
    """yaml.Dumper that keeps YAML's Unicode line breaks inside strings.

    With ``allow_unicode`` PyYAML writes NEL, LS and PS raw into a quoted scalar, where a
    YAML reader folds them into spaces (found by the round-trip test); double quotes
    make the emitter escape them (``\\N``, ``\\L``, ``\\P``).
    """


def _represent_str(dumper: yaml.Dumper, s: str) -> yaml.ScalarNode:
    style = '"' if any(c in s for c in "\x85\u2028\u2029") else None
    return dumper.represent_scalar("tag:yaml.org,2002:str", s, style=style)


_Dumper.add_representer(str, _represent_str)


def to_yaml(value: Any, truncate_length: int | None = None, no_arr: bool = False,
            no_str: bool = False, flow_style: bool = False) -> str:
    """YAML text of a message (or field value) as ``ros2 topic echo`` prints it."""
    plain = to_plain(value, truncate_length, no_arr, no_str)
    if not isinstance(plain, (dict, list)):
        return f"{plain}\n"
    return yaml.dump(plain, Dumper=_Dumper, allow_unicode=True, width=2**31 - 1,
                     sort_keys=False,
                     default_flow_style=flow_style)
