"""Find interface types and their definition files (``pkg/msg/Name``, ``pkg/srv/Name``)."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory


def split_type(type_name: str, kind: str | None = None) -> tuple[str, str, str]:
    """Split ``pkg/kind/Name`` (or ``pkg/Name`` when ``kind`` is given) into its parts.

    Raises ValueError for a malformed name or a kind other than the expected one.
    """
    parts = type_name.strip("/").split("/")
    if len(parts) == 2 and kind is not None:
        parts.insert(1, kind)
    if len(parts) != 3 or not all(parts) or parts[1] not in ("msg", "srv", "action"):
        form = f"'pkg/{kind}/Name'" if kind else "'pkg/msg/Name' or 'pkg/srv/Name'"
        raise ValueError(f"invalid interface type '{type_name}': expected {form}")
    if kind is not None and parts[1] != kind:
        raise ValueError(f"'{type_name}' is not a {kind} type")
    return parts[0], parts[1], parts[2]


def get_type(type_name: str, kind: str) -> type:
    """Import the class of a ``msg``, ``srv`` or ``action`` type, e.g. ``std_msgs/msg/String``.

    Raises ValueError naming the type when its package or class cannot be imported.
    """
    pkg, kind, name = split_type(type_name, kind)
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
    except ImportError as exc:
        raise ValueError(
            f"unknown {kind} type '{type_name}': cannot import {pkg}.{kind} ({exc})"
        ) from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        # interface names have no "_": leave out Name_Request, Name_Goal, Name_Feedback ...
        known = sorted(n for n in dir(module) if n[:1].isupper() and "_" not in n)
        raise ValueError(
            f"unknown {kind} type '{type_name}': {pkg}/{kind} has {', '.join(known) or 'none'}"
        )
    return cls


def definition_path(type_name: str) -> Path:
    """Path of the ``.msg``/``.srv``/``.action`` file of a type in its package's share dir.

    Raises ValueError when the package or the file is not found on AMENT_PREFIX_PATH.
    """
    pkg, kind, name = split_type(type_name)
    try:
        share = Path(get_package_share_directory(pkg))
    except PackageNotFoundError:
        raise ValueError(f"unknown package '{pkg}' (not on AMENT_PREFIX_PATH)") from None
    path = share / kind / f"{name}.{kind}"
    if not path.is_file():
        known = sorted(p.stem for p in (share / kind).glob(f"*.{kind}"))
        raise ValueError(
            f"unknown interface '{type_name}': {pkg}/{kind} has {', '.join(known) or 'none'}"
        )
    return path


_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring", "time", "duration",
}


def _field_type(line: str) -> str | None:
    """The message type named by a definition line; None for primitives, comments, ``---``.

    Constants (``TYPE NAME=VALUE``) are always of primitive type, so need no case.
    """
    tokens = line.split("#", 1)[0].split()
    if len(tokens) < 2:
        return None
    base = re.split(r"\[|<=", tokens[0], maxsplit=1)[0]
    return None if base in _PRIMITIVES else base


def _resolve(base: str, pkg: str) -> str:
    """``Name`` -> ``pkg/msg/Name`` (same package), ``other/Name`` -> ``other/msg/Name``."""
    if base == "Header":
        return "std_msgs/msg/Header"
    if "/" not in base:
        return f"{pkg}/msg/{base}"
    parts = base.split("/")
    return f"{parts[0]}/msg/{parts[-1]}"


def show(type_name: str, expand: bool = True, comments: bool = True) -> str:
    """The text of an interface definition, like ``ros2 interface show``.

    The file is printed as written; with ``expand`` every field of a message type is
    followed by that type's fields, tab-indented and without comments (as ros2cli does).
    """
    path = definition_path(type_name)
    pkg = split_type(type_name)[0]
    return "\n".join(_lines(path.read_text().splitlines(), pkg, 0, expand, comments))


def _lines(text: list[str], pkg: str, depth: int, expand: bool, comments: bool) -> list[str]:
    """Definition lines at nesting ``depth``, nested types expanded below their field."""
    out: list[str] = []
    for line in text:
        code = line.split("#", 1)[0].rstrip()
        if depth or not comments:
            if not code.strip():
                continue  # nested definitions and --no-comments drop comment-only lines
            line = code
        out.append("\t" * depth + line)
        base = _field_type(line)
        if expand and base is not None:
            nested = definition_path(_resolve(base, pkg))
            out += _lines(nested.read_text().splitlines(), nested.parent.parent.name,
                          depth + 1, expand, comments)
    return out
