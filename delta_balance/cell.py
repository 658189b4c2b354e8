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

from delta_balance.paper import BALANCED, BASELINE, PAPER_MOVE, PAPER_PAYLOADS, reduction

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
        return cls(move=move, trajectory_id=int(done['trajectory_id']),
                   predicted_peak_force=float(planned['predicted_peak_force']),
                   predicted_peak_moment=float(planned['predicted_peak_moment']),
                   peak_force=float(metrics['peak_force']),
                   peak_moment=float(metrics['peak_moment']),
                   rms_force=float(metrics['rms_force']),
                   rms_moment=float(metrics['rms_moment']),
                   max_tracking_error=float(done['max_tracking_error']),
                   saturated=done['saturated'] == 'true', late_steps=int(done['late_steps']),
                   interrupted=metrics.get('interrupted') == 'true')

    def as_dict(self):
        """JSON-ready, NaN as None."""
        values = asdict(self)
        return {key: None if isinstance(value, float) and not math.isfinite(value) else value
                for key, value in values.items()}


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
