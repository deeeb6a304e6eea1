"""Docstring check of the package's Python code with ament_pep257."""

import pytest
from ament_pep257.main import main


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    """The package's Python files pass pep257 with the ament configuration."""
    rc = main(argv=['.', 'test'])
    assert rc == 0, 'Found code style errors / warnings'
