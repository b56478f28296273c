"""ROS lint: copyright headers; skipped where ament_copyright has no wheel (PyPI has none)."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LINTED = ['skirt_ros', 'test', 'tools', 'setup.py']


@pytest.mark.copyright
@pytest.mark.linter
def test_copyright(monkeypatch):
    main = pytest.importorskip(
        'ament_copyright.main', reason='ament_copyright is not installed (no PyPI wheel)').main
    monkeypatch.chdir(REPO)
    rc = main(argv=[p for p in LINTED if (REPO / p).exists()])
    assert rc == 0, 'Found errors'
