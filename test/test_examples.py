"""examples/plan_move.py, run as a user runs it: its figures are the library's."""

from pathlib import Path
import re
import subprocess
import sys

from delta_balance import load_robot, plan_move
from delta_balance.planning.paper import PAPER_MOVE
import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / 'examples'


def test_plan_move_example_prints_the_model_and_simulated_peaks_of_the_4_kg_move():
    output = subprocess.run([sys.executable, str(EXAMPLES / 'plan_move.py')], check=True,
                            capture_output=True, text=True, timeout=120).stdout
    figures = dict(re.findall(r'peak shaking force, (\w+): ([\d.]+) N', output))
    plan = plan_move(load_robot(), PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration, 4.0)
    assert float(figures['model']) == pytest.approx(plan.peak_shaking_force, abs=0.05)
    # the force plate measures the same move within the bang-bang's sampled overshoot
    assert float(figures['PyBullet']) == pytest.approx(plan.peak_shaking_force, rel=0.01)
    assert f'{len(plan.t)} samples' in output, output
