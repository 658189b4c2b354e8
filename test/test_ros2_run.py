"""
Build the package with colcon and run its executables the way `ros2 run` finds them.

There is no `ros2` CLI here, so this mirrors ros2run: after sourcing the
install's setup.bash, the package prefix comes from the ament index
(ament_index_python.get_package_prefix) and the executable must be an
executable file named exactly `<exe>` under `<prefix>/lib/delta_balance`.
"""

import os
from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parent.parent
PACKAGE = 'delta_balance'
EXECUTABLES = ['planner_node', 'sim_node', 'monitor_node', 'cell_controller', 'delta-balance']
TIMEOUT = 120


@pytest.fixture(scope='module')
def install_base(tmp_path_factory):
    """Colcon-build the repository once per module and return the install folder."""
    colcon = Path(sys.executable).with_name('colcon')  # the venv's colcon
    assert colcon.exists(), f'colcon not found next to {sys.executable}'
    tmp = tmp_path_factory.mktemp('colcon')
    result = subprocess.run(
        [str(colcon), '--log-base', str(tmp / 'log'), 'build',
         '--base-paths', str(REPO),
         '--build-base', str(tmp / 'build'),
         '--install-base', str(tmp / 'install'),
         '--event-handlers', 'console_direct-'],
        cwd=tmp, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    return tmp / 'install'


def sourced_env(install_base, env):
    """Return `env` as it is after `source <install>/setup.bash`."""
    result = subprocess.run(
        ['bash', '-c', 'source "$1/setup.bash" && env -0', '_', str(install_base)],
        env=env, capture_output=True, text=True, check=True, timeout=TIMEOUT)
    return dict(item.split('=', 1) for item in result.stdout.split('\0') if item)


def package_prefix(env):
    """Ask ament_index_python for the package prefix, as `ros2 run` does."""
    result = subprocess.run(
        [sys.executable, '-c',
         'from ament_index_python import get_package_prefix; '
         f'print(get_package_prefix({PACKAGE!r}))'],
        env=env, capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 0, result.stderr
    return Path(result.stdout.strip())


def executable_path(prefix, name):
    """Find `name` the way ros2run's get_executable_path does, or fail."""
    matches = []
    for dirpath, dirnames, filenames in os.walk(prefix / 'lib' / PACKAGE):
        dirnames[:] = [d for d in dirnames if not d.startswith('.')]
        matches += [Path(dirpath, f) for f in filenames
                    if f == name and os.access(Path(dirpath, f), os.X_OK)]
    assert len(matches) == 1, f'{name}: expected one executable, found {matches}'
    return matches[0]


def test_install_layout(install_base, ros_env):
    env = sourced_env(install_base, ros_env)
    prefix = package_prefix(env)
    assert prefix == install_base / PACKAGE
    share = prefix / 'share' / PACKAGE
    assert (prefix / 'share/ament_index/resource_index/packages' / PACKAGE).is_file()
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'paper_delta.yaml').is_file()
    assert (share / 'launch' / 'delta_balance.launch.py').is_file()
    # The installed copy, not the source tree or the venv's editable install, is imported.
    result = subprocess.run(
        [sys.executable, '-c', f'import {PACKAGE}; print({PACKAGE}.__file__)'],
        cwd=install_base, env=env, capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()).is_relative_to(prefix)
    # ... and it finds its config through the ament index, in share/.
    result = subprocess.run(
        [sys.executable, '-c', f'from {PACKAGE}.model.description import config_directory; '
         'print(config_directory())'],
        cwd=install_base, env=env, capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()) == share / 'config'


@pytest.mark.parametrize('name', EXECUTABLES)
def test_ros2_run_help(install_base, ros_env, name):
    env = sourced_env(install_base, ros_env)
    path = executable_path(package_prefix(env), name)
    result = subprocess.run(
        [str(path), '--help'], env=env, capture_output=True, text=True,
        timeout=TIMEOUT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'usage:' in result.stdout.lower(), result.stdout
