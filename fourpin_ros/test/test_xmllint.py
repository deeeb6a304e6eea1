"""Check that package.xml is a valid format-3 manifest (catkin_pkg's parser)."""

from pathlib import Path

import pytest
from catkin_pkg.package import parse_package


@pytest.mark.linter
def test_package_xml():
    """package.xml parses, validates, is format 3 and names this package."""
    root = Path(__file__).resolve().parents[1]
    package = parse_package(str(root / 'package.xml'))
    package.validate()
    assert package.package_format == 3
    assert package.name == root.name
