"""
The node suite's processes: each node started from its executable with its parameter file.

What a launch file does, for the demo, the tests and the benchmarks (there is no ``ros2
launch`` here): the ROS environment they share, start in order, stop with SIGINT.
"""

import ctypes
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys

from delta_balance.demo.scenario import CellError
from delta_balance.model.description import config_directory

NODES = ('planner_node', 'sim_node', 'monitor_node')
STOP_TIMEOUT = 15.0  # s for a node to exit after SIGINT before it is killed
_PR_SET_PDEATHSIG = 1


def ros_environment(environ):
    """Return the ROS variables of every process of the demo: this host, one domain."""
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'ROS_DOMAIN_ID': environ.get('ROS_DOMAIN_ID') or str(os.getpid() % 90 + 5)}


class NodeProcesses:
    """
    The demo's node processes: started from their executables, stopped in order.

    Each runs in its own process group (a Ctrl-C in the terminal reaches the demo only,
    which stops them in order) and gets SIGTERM if the demo dies without stopping it.
    """

    def __init__(self, environment, logs):
        self.environment = dict(os.environ, **environment)
        self.logs = logs
        self.config = config_directory()
        self.processes = {}

    def start(self, name, parameters=(), namespace=None):
        """
        Start executable ``name`` with its parameter file and ``-p`` ``parameters``.

        In ``namespace`` (default /delta) it is known as ``<namespace>/<name>`` here.
        """
        params_file = self.config / f'{name}.yaml'
        if not params_file.is_file():
            raise FileNotFoundError(f'{params_file}: no parameter file for {name}')
        command = [executable(name), '--ros-args', '--params-file', str(params_file)]
        for parameter in parameters:
            command += ['-p', parameter]
        key = name
        if namespace is not None:
            command += ['-r', f'__ns:=/{namespace.strip("/")}']
            key = f'{namespace.strip("/")}/{name}'
        with open(self._log(key), 'wb') as log:
            self.processes[key] = subprocess.Popen(
                command, env=self.environment, stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT, process_group=0, preexec_fn=_die_with_parent)

    def _log(self, key):
        return self.logs / f'{key.replace("/", "_")}.log'

    def stop(self, name):
        """SIGINT, then SIGKILL after STOP_TIMEOUT; the exit status, told if not 0."""
        process = self.processes.pop(name)
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        if process.returncode != 0:
            print(f'demo: {name} exited with status {process.returncode} (see '
                  f'{self._log(name)})', file=sys.stderr)
        return process.returncode

    def stop_all(self):
        """Stop the nodes still running, the last started first."""
        for name in reversed(list(self.processes)):
            self.stop(name)

    def check_running(self):
        """Raise :class:`CellError` if a node has exited: no answer will come from it."""
        for name, process in self.processes.items():
            if process.poll() is not None:
                log = self._log(name)
                tail = log.read_text(encoding='utf-8', errors='replace').splitlines()[-5:]
                raise CellError(f'{name} exited with status {process.returncode}; the end of '
                                f'{log}:\n    ' + '\n    '.join(tail))


def executable(name):
    """Find a node's executable: beside ``delta-balance``, the interpreter, or on PATH."""
    for folder in (Path(sys.argv[0]).resolve().parent, Path(sys.executable).parent):
        if os.access(folder / name, os.X_OK):
            return str(folder / name)
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(f'executable {name} not found (is delta_balance installed?)')
    return found


def _die_with_parent():
    """In the child before exec: get SIGTERM when the demo's process dies (Linux)."""
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
