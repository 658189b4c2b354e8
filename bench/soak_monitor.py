"""
Soak: the monitor records the sim's 1 kHz wrench and joint states for SOAK_SECONDS (600).

Starts monitor_node, then sim_node (real time, config/ parameter files) as processes, prints
a progress line every 30 s with the monitor's resident memory (VmRSS of /proc/<pid>/status)
and the bag's size, then stops the sim and the monitor (SIGINT, which closes the bag) and
reads the bag back.  Published is counted from the sim's stamps: it publishes one wrench and
one joint state per physics step, stamped steps / rate apart, so the steps between the
first and the last one recorded are what it sent meanwhile; dropped is those missing from
the bag.  Memory is flat if the slope of the RSS over the second half of the run is ~0 MB/min
(the first minutes hold the warm-up: DDS buffers, the mcap chunk being filled).
"""

import os
from pathlib import Path
import sys
import tempfile
import time

from delta_balance.analysis.bags import read_bag
from delta_balance.demo.processes import NodeProcesses, ros_environment
from delta_balance.model.description import load_robot
import numpy as np

PROGRESS_PERIOD = 30.0  # s between progress lines and memory samples
RATE = 1000.0  # Hz, config/sim_node.yaml


def rss_mb(pid):
    """Return the resident memory of process ``pid``, MB, from /proc/<pid>/status."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f'no VmRSS for process {pid}')


def folder_mb(path):
    return sum(item.stat().st_size for item in Path(path).rglob('*') if item.is_file()) / 1e6


def wait_for_log(log, text, nodes, timeout=60.0):
    """Wait until a node's log holds ``text`` (the monitor's bag is open, say)."""
    deadline = time.monotonic() + timeout
    while text not in log.read_text(encoding='utf-8', errors='replace'):
        nodes.check_running()
        if time.monotonic() > deadline:
            raise RuntimeError(f'{log} did not say {text!r} within {timeout} s')
        time.sleep(0.2)


def soak(folder, seconds):
    """Run the two nodes for ``seconds``; return the (elapsed s, monitor RSS MB) samples."""
    nodes = NodeProcesses(os.environ, folder)
    memory = []
    try:
        nodes.start('monitor_node', [f'bag_path:={folder / "bag"}'])
        wait_for_log(folder / 'monitor_node.log', 'recording to', nodes)
        nodes.start('sim_node')
        wait_for_log(folder / 'sim_node.log', 'Hz, real time', nodes)
        monitor = nodes.processes['monitor_node'].pid
        started = time.monotonic()
        while (elapsed := time.monotonic() - started) < seconds:
            nodes.check_running()
            memory.append((elapsed, rss_mb(monitor)))
            print(f'{elapsed:6.0f} s: monitor RSS {memory[-1][1]:.1f} MB, bag '
                  f'{folder_mb(folder / "bag"):.1f} MB', flush=True)
            time.sleep(min(PROGRESS_PERIOD, max(0.0, seconds - elapsed)))
        nodes.check_running()
        memory.append((time.monotonic() - started, rss_mb(monitor)))
        nodes.stop('sim_node')  # first: the monitor gets the sim's last samples
        if nodes.stop('monitor_node') != 0:
            raise RuntimeError(f'the monitor failed; see {folder / "monitor_node.log"}')
    finally:
        nodes.stop_all()
    return np.array(memory)


def stream_line(name, series):
    """Count published (the steps from the first to the last stamp), recorded, dropped."""
    stamps = np.unique(np.round(series.stamp * RATE).astype(np.int64))
    published = int(stamps[-1] - stamps[0]) + 1
    recorded = len(series.stamp)
    foreign = '' if recorded == len(stamps) else (
        '; MORE recorded than steps: another publisher joined the domain, figures invalid')
    return (f'{name}: published {published}, recorded {recorded} '
            f'({len(stamps)} distinct steps), dropped {published - len(stamps)}{foreign}')


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else float(
        os.environ.get('SOAK_SECONDS', '600'))
    os.environ.update(ros_environment(os.environ))
    print(f'soak: {seconds:g} s, ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, '
          f'{os.cpu_count()} cores', flush=True)
    with tempfile.TemporaryDirectory(prefix='soak_monitor_') as folder:
        folder = Path(folder)
        memory = soak(folder, seconds)
        contents = read_bag(folder / 'bag', load_robot().joint_names)
    print(stream_line('wrench', contents.wrench))
    print(stream_line('joint states', contents.joints))
    print('monitor RSS, MB: ' + ', '.join(f'{t:.0f} s {mb:.1f}' for t, mb in memory))
    second_half = memory[memory[:, 0] >= memory[-1, 0] / 2.0]
    slope = np.polyfit(second_half[:, 0] / 60.0, second_half[:, 1], 1)[0] \
        if len(second_half) > 1 else float('nan')
    print(f'monitor memory: {memory[0, 1]:.1f} -> {memory[-1, 1]:.1f} MB, slope over the '
          f'second half {slope:+.3f} MB/min ({"flat" if abs(slope) < 0.1 else "NOT flat"})')


if __name__ == '__main__':
    main()
