"""ament_pep257 (pydocstyle, ament convention), as in the ROS template."""

from pathlib import Path

from ament_pep257.main import main
import pytest

REPO = Path(__file__).resolve().parent.parent
# Explicit paths, so the result does not depend on the working directory.
PATHS = [str(p) for p in (REPO / 'delta_balance', REPO / 'test', REPO / 'bench',
                          REPO / 'examples', REPO / 'setup.py') if p.exists()]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=PATHS)
    assert rc == 0, 'Found code style errors / warnings'
