"""ament_flake8 with its default configuration (max line length 99), as in the ROS template."""

from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

REPO = Path(__file__).resolve().parent.parent
# Explicit paths, so the result does not depend on the working directory.
PATHS = [str(p) for p in (REPO / 'delta_balance', REPO / 'test', REPO / 'bench',
                          REPO / 'examples', REPO / 'setup.py') if p.exists()]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(argv=PATHS)
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
