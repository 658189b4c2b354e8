"""
Two complete cells side by side in one ROS domain, and a client that starts with its nodes.

Both run the real executables as processes.  A namespace keeps a cell's topics apart: a goal
to one moves only that one, and each monitor records only its own cell.  The start-up clients
are examples/send_goal.py and examples/cycle_client.py, run as a user runs them.
"""

import os
from pathlib import Path
import re
import subprocess
import sys

from delta_balance import protocol
from delta_balance.analysis.bags import read_bag
from delta_balance.demo.processes import NodeProcesses, NODES
from delta_balance.demo.scenario import CellMove, paper_scenario
from delta_balance.nodes import support
from delta_balance.nodes.cell_controller import CellController
from delta_balance.planning.paper import BALANCED, PAPER_MOVE
from diagnostic_msgs.msg import DiagnosticArray
import pytest
import rclpy
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.integration

EXAMPLES = Path(__file__).resolve().parent.parent / 'examples'
CELLS = ('cell_a', 'cell_b')
STARTUP_RUNS = 20
CLIENT_TIMEOUT = 120.0  # s for the example client to see its first move measured


@pytest.fixture
def two_cells(ros_env, tmp_path):
    """Both cells' nodes as processes, each monitor recording to tmp_path/<cell>."""
    nodes = NodeProcesses(ros_env, tmp_path)
    try:
        for cell in CELLS:
            for name in NODES:
                nodes.start(name, [f'bag_path:={tmp_path / cell}'] if name == 'monitor_node'
                            else [], namespace=cell)
        yield nodes
    finally:
        nodes.stop_all()


def controller_in(cell, nodes):
    context = rclpy.Context()
    rclpy.init(context=context, args=['--ros-args', '-r', f'__ns:=/{cell}'])
    return CellController(context=context, watch=nodes.check_running)


def test_a_goal_to_one_cell_moves_only_that_cell_and_each_monitor_records_its_own(
        two_cells, tmp_path):
    cell_a = controller_in('cell_a', two_cells)
    other = cell_a.create_subscription(JointState, '/cell_b/joint_states', lambda _: None, 10)
    monitor_b = []
    cell_a.create_subscription(DiagnosticArray, f'/cell_b/{protocol.MONITOR_STATUS}',
                               monitor_b.append, support.LATCHED)
    try:
        home = paper_scenario()[0]
        move = CellMove(BALANCED, 0.0, PAPER_MOVE.goal, PAPER_MOVE.duration, 'out')
        results = cell_a.play([home, move])
        assert results[-1].peak_force == pytest.approx(results[-1].predicted_peak_force,
                                                       rel=0.01)
        # cell_b's sim is up, on its own topics
        cell_a.spin_until(lambda: other.get_publisher_count() == 1, "cell_b's joint states", 30)
        # and cell_b's monitor records them (on a cold start it comes up last)
        cell_a.spin_until(lambda: monitor_b and protocol.status_values(
            monitor_b[-1].status[0]).get(protocol.Key.MEASURING) == protocol.TRUE,
            "cell_b's monitor to measure", 60)
        statuses = cell_a.statuses['sim/status']
        assert statuses and all(array.status[0].name == 'delta_balance/sim'
                                for array in statuses)
    finally:
        cell_a.destroy_node()
        cell_a.context.try_shutdown()
    for cell in CELLS:
        assert two_cells.stop(f'{cell}/monitor_node') == 0
    bags = {cell: read_bag(tmp_path / cell, ('joint_1', 'joint_2', 'joint_3'))
            for cell in CELLS}
    for cell, contents in bags.items():
        assert contents.counts and all(topic.startswith(f'/{cell}/') or topic == '/clock'
                                       for topic in contents.counts), contents.counts
    executed = {cell: [status.message for status in contents.statuses
                       if status.message in ('executing', 'done')]
                for cell, contents in bags.items()}
    # the homing move (sent again if the chain did not answer it yet) and the move
    assert len(executed['cell_a']) >= 4
    assert executed['cell_a'] == ['executing', 'done'] * (len(executed['cell_a']) // 2)
    assert executed['cell_b'] == []
    positions = bags['cell_b'].joints.positions
    assert positions.max(axis=0) - positions.min(axis=0) == pytest.approx([0, 0, 0], abs=1e-9)
    with Reader(tmp_path / 'cell_b') as reader:
        assert '/cell_b/goal' not in {connection.topic for connection in reader.connections
                                      if connection.msgcount}


def run_with_the_nodes(example, environment, folder):
    """Start examples/``example`` and the nodes at the same moment; return its status, output."""
    client = subprocess.Popen([sys.executable, str(EXAMPLES / example)], env=environment,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              cwd=folder)
    nodes = NodeProcesses(dict(os.environ, **environment), folder)
    try:
        for name in NODES:
            nodes.start(name, [f'bag_path:={folder / "bag"}'] if name == 'monitor_node'
                        else [])
        output, _ = client.communicate(timeout=CLIENT_TIMEOUT)
    finally:
        client.kill()
        nodes.stop_all()
    return client.returncode, output


@pytest.mark.parametrize('run', range(STARTUP_RUNS))
def test_a_client_that_starts_with_the_nodes_measures_its_first_move(run, ros_env, tmp_path):
    returncode, output = run_with_the_nodes('send_goal.py', ros_env, tmp_path)
    assert returncode == 0, output
    assert 'planned 4.0 kg' in output, output
    metrics = re.search(r"^\{'trajectory_id'.*\}$", output, re.M)
    assert metrics is not None and "'interrupted': 'false'" in metrics.group(0), output


def test_the_cycle_client_example_gets_three_cycles_queued_back_to_back(ros_env, tmp_path):
    returncode, output = run_with_the_nodes('cycle_client.py', ros_env, tmp_path)
    assert returncode == 0, output
    answers = [line.split() for line in output.splitlines() if line.startswith('queued ')]
    # consecutive requests (the planner counts the transient refusals before them too)
    first = int(answers[0][1])
    assert [int(answer[1]) for answer in answers] == [first, first + 1, first + 2], output
    starts, durations = ([float(answer[index]) for answer in answers] for index in (2, 3))
    # each starts when the one before ends: planned ahead, no gap
    assert starts[2] - starts[1] == pytest.approx(durations[1], abs=1e-6)
