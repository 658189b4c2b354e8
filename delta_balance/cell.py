"""
The demo's production cell: the moves it plays, and the table of what they shook (no ROS).

The scenario is the paper's move (method.md, "The paper's example and claims") as a cell
controller would play it over the topics: a homing move to the start first (a move of zero
length: it proves the whole chain answers), then the move with the baseline profile and
with the balanced one, empty and with 4 kg, each followed by the move back to the start, so
that every move starts from rest where the last one ended.  The table puts the planner's
predicted peaks next to those the monitor measured on the simulated force plate.
"""

from dataclasses import asdict, dataclass
import math

from delta_balance.analysis.records import finite_or_none
from delta_balance.planning.paper import BALANCED, BASELINE, PAPER_MOVE, PAPER_PAYLOADS, reduction
from delta_balance.protocol import Key, TRUE

# What the paper reports from its ADAMS simulation: peak reductions of the balanced move.
PAPER_FORCE_REDUCTION = 0.305
PAPER_MOMENT_REDUCTION = 0.272


class CellError(RuntimeError):
    """The scenario cannot go on: a move was refused, or an answer did not come."""


@dataclass(frozen=True)
class CellMove:
    """One rest-to-rest move of the cell: how it is planned and where it goes (m, s, kg)."""

    profile: str
    payload: float
    goal: tuple
    duration: float
    kind: str  # 'home', 'out' (the measured move of the table) or 'back'

    @property
    def label(self):
        return f'{self.kind} {self.profile} {self.payload:g} kg to {_point(self.goal)}'


def paper_scenario(move=PAPER_MOVE, payloads=PAPER_PAYLOADS, profiles=(BASELINE, BALANCED)):
    """Homing, then every profile and payload on ``move``, out and back."""
    home = CellMove(profiles[0], float(payloads[0]), tuple(move.start), move.duration, 'home')
    return [home] + [CellMove(profile, float(payload), tuple(goal), move.duration, kind)
                     for payload in payloads for profile in profiles
                     for goal, kind in ((move.goal, 'out'), (move.start, 'back'))]


@dataclass(frozen=True)
class MoveResult:
    """What the suite said about one move: prediction, execution and measurement."""

    move: CellMove
    trajectory_id: int
    predicted_peak_force: float
    predicted_peak_moment: float
    peak_force: float
    peak_moment: float
    rms_force: float
    rms_moment: float
    max_tracking_error: float
    saturated: bool
    late_steps: int
    interrupted: bool

    @classmethod
    def from_statuses(cls, move, planned, done, metrics):
        """Read the key/values of the planner's, the sim's and the monitor's statuses."""
        def figure(key):  # left out of the status when it has no value
            return float(metrics.get(key, math.nan))

        return cls(move=move, trajectory_id=int(done[Key.TRAJECTORY_ID]),
                   predicted_peak_force=float(planned[Key.PREDICTED_PEAK_FORCE]),
                   predicted_peak_moment=float(planned[Key.PREDICTED_PEAK_MOMENT]),
                   peak_force=figure(Key.PEAK_FORCE), peak_moment=figure(Key.PEAK_MOMENT),
                   rms_force=figure(Key.RMS_FORCE), rms_moment=figure(Key.RMS_MOMENT),
                   max_tracking_error=float(done[Key.MAX_TRACKING_ERROR]),
                   saturated=done[Key.SATURATED] == TRUE, late_steps=int(done[Key.LATE_STEPS]),
                   interrupted=metrics.get(Key.INTERRUPTED) == TRUE)

    def as_dict(self):
        """JSON-ready, NaN as None."""
        return {key: finite_or_none(value) for key, value in asdict(self).items()}


def progress_line(index, count, result):
    """One line per finished move, as the demo prints them."""
    flags = ''.join((', SATURATED' if result.saturated else '',
                     ', INTERRUPTED' if result.interrupted else ''))
    return (f'move {index}/{count} {result.move.label}: peak force {result.peak_force:.1f} N '
            f'(predicted {result.predicted_peak_force:.1f}), peak moment '
            f'{result.peak_moment:.1f} N m (predicted {result.predicted_peak_moment:.1f}), '
            f'tracking error {result.max_tracking_error:.4f} rad{flags}')


def move_names(results):
    """
    Name each result's trajectory id as the progress lines number its move: 'move 6, out'.

    The sim counts every trajectory it is sent (a homing goal sent again, too), the cell
    its scenario's moves: figures labelled by trajectory id would not match the lines.
    """
    return {str(result.trajectory_id): f'move {index}, {result.move.kind}'
            for index, result in enumerate(results, start=1)}


def results_table(results, balanced=BALANCED, baseline=BASELINE):
    """
    Lines of the predicted and measured peaks per payload, and the reductions.

    Only the outward moves count; a payload whose moves lack a profile gets no reduction.
    """
    lines = [f'{"":22s}{"peak shaking force N":>24s}{"peak shaking moment N m":>26s}',
             f'{"payload, profile":22s}{"predicted":>12s}{"measured":>12s}'
             f'{"predicted":>13s}{"measured":>13s}']
    outward = [result for result in results if result.move.kind == 'out']
    for payload in sorted({result.move.payload for result in outward}):
        rows = {result.move.profile: result for result in outward
                if result.move.payload == payload}
        for profile, result in rows.items():
            lines.append(f'{payload:4g} kg {profile:16s}{result.predicted_peak_force:12.1f}'
                         f'{result.peak_force:12.1f}{result.predicted_peak_moment:13.1f}'
                         f'{result.peak_moment:13.1f}')
        if balanced in rows and baseline in rows:
            ours, theirs = rows[balanced], rows[baseline]
            figures = [reduction(getattr(ours, key), getattr(theirs, key)) for key in
                       ('predicted_peak_force', 'peak_force', 'predicted_peak_moment',
                        'peak_moment')]
            lines.append(f'{payload:4g} kg {"reduction":16s}{100 * figures[0]:11.1f}%'
                         f'{100 * figures[1]:11.1f}%{100 * figures[2]:12.1f}%'
                         f'{100 * figures[3]:12.1f}%')
    lines.append(f'paper (ADAMS): {100 * PAPER_FORCE_REDUCTION:.1f}% force, '
                 f'{100 * PAPER_MOMENT_REDUCTION:.1f}% moment ({balanced} against {baseline})')
    return lines


def _point(values):
    return '(' + ', '.join(f'{value:g}' for value in values) + ')'
