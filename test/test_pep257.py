"""ROS lint: pep257 docstring conventions (ament) over the package, tests and tools."""

from pathlib import Path

from ament_pep257.main import main
import pytest

REPO = Path(__file__).resolve().parents[1]
LINTED = ['skirt_ros', 'test', 'tools', 'setup.py']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch):
    monkeypatch.chdir(REPO)
    rc = main(argv=[p for p in LINTED if (REPO / p).exists()])
    assert rc == 0, 'Found code style errors / warnings'
