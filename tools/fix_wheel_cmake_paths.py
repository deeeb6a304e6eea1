"""Rewrite the wheel builder's include paths in the venv's exported CMake files.

The ros-jazzy-* wheels hard-code /opt/python/cp3XX-cp3XX/... (Python and numpy
include dirs); CMake rejects them as non-existent. Point them at this interpreter's.
Idempotent: a fixed file no longer contains the builder's prefix.
"""

import re
import sys
import sysconfig
from pathlib import Path

import numpy

_NUMPY = re.compile(r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include")
_PYTHON = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")


def main() -> None:
    """Fix every ``share/**/*.cmake`` under the venv given as argv[1]."""
    venv = Path(sys.argv[1])
    changed = 0
    for f in (venv / "share").rglob("*.cmake"):
        text = f.read_text(errors="surrogateescape")
        if "/opt/python/" not in text:
            continue
        new = _NUMPY.sub(numpy.get_include(), text)
        new = _PYTHON.sub(sysconfig.get_paths()["include"], new)
        if new != text:
            f.write_text(new, errors="surrogateescape")
            changed += 1
    print(f"[bootstrap] fixed wheel include paths in {changed} CMake files")


if __name__ == "__main__":
    main()
