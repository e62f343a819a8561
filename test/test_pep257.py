"""ament_pep257 over the package, as every ROS 2 Python package runs it."""

from ament_pep257.main import main
import pytest


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    """Docstrings follow PEP 257 as ROS 2 configures it."""
    rc = main(argv=['.', 'test'])
    assert rc == 0, 'Found code style errors / warnings'
