"""The demo's figures name the moves as its progress lines number them, not by trajectory id."""

import re

from delta_balance.analysis.records import ExecutedMove
from delta_balance.analysis.shaking import MoveMetrics, Tare
from delta_balance.commands.analyze import plot_moves
from delta_balance.demo.scenario import move_names, MoveResult, paper_scenario, progress_line
from matplotlib.figure import Figure
import numpy as np

HOMING_ATTEMPTS = 2  # the homing goal was sent twice: trajectory ids run one ahead


def results():
    """Play the paper's scenario on paper: trajectory ids offset by the homing."""
    return [MoveResult(move=move, trajectory_id=index + HOMING_ATTEMPTS - 1,
                       predicted_peak_force=1.0, predicted_peak_moment=1.0, peak_force=1.0,
                       peak_moment=1.0, rms_force=1.0, rms_moment=1.0, max_tracking_error=0.0,
                       saturated=False, late_steps=0, interrupted=False)
            for index, move in enumerate(paper_scenario(), start=1)]


def measured(result):
    move = ExecutedMove(trajectory_id=str(result.trajectory_id), start=0.0, end=0.1,
                        profile=result.move.profile, payload=result.move.payload)
    time = np.linspace(0.0, 0.1, 5)
    return MoveMetrics(move=move, tare=Tare(np.zeros(3), np.zeros(3), 0), time=time,
                       force=np.ones((5, 3)), moment=np.ones((5, 3)))


def test_the_legends_number_the_moves_as_the_progress_lines(monkeypatch, tmp_path):
    played = results()
    lines = [progress_line(index, len(played), result)
             for index, result in enumerate(played, start=1)]
    legends = {}

    def keep_legend(figure, path, **options):
        legend = figure.axes[0].get_legend()
        legends[path.name] = [text.get_text() for text in legend.get_texts()]

    monkeypatch.setattr(Figure, 'savefig', keep_legend)
    outward_and_back = [measured(result) for result in played if result.move.kind != 'home']
    plot_moves(outward_and_back, tmp_path, names=move_names(played))
    numbers = {}
    for line in lines:
        index, kind, profile, payload = re.match(r'move (\d+)/\d+ (\w+) (\w+) (\S+) kg',
                                                 line).groups()
        numbers.setdefault(f'shaking_payload_{payload}kg.png', []).append(
            f'{profile} (move {index}, {kind})')
    assert legends == {name: labels[1:] if name.startswith('shaking_payload_0kg') else labels
                       for name, labels in numbers.items()}  # the homing move is not drawn
    assert legends['shaking_payload_4kg.png'][0] == 'platform_quintic (move 8, out)'
    # Without the names, the trajectory ids, one ahead: what the demo drew before.
    plot_moves(outward_and_back, tmp_path)
    assert legends['shaking_payload_4kg.png'][0] == 'platform_quintic (move 9)'
