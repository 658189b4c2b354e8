"""
The demo's production cell: the moves it plays, and the table of what they shook (no ROS).

The scenario is the paper's move (doc/method.md, "The paper's example and claims") as a cell
controller would play it over the topics: a homing move to the start first (a move of zero
length: it proves the whole chain answers), then the move with the baseline profile, the
balanced one and the frame-shaped one, empty and with 4 kg, each followed by the move back
to the start, so that every move starts from rest where the last one ended.  The tables put
the planner's predictions next to what the monitor measured.
"""

from dataclasses import asdict, dataclass
import math

from delta_balance.analysis.records import finite_or_none
from delta_balance.planning.paper import (BALANCED, BASELINE, PAPER_MOVE, PAPER_PAYLOADS,
                                          reduction, SHAPED)
from delta_balance.protocol import Key, TRUE
import numpy as np

# What the paper reports from its ADAMS simulation: peak reductions of the balanced move.
PAPER_FORCE_REDUCTION = 0.305
PAPER_MOMENT_REDUCTION = 0.272
GAP = 1e-3  # s: a request that starts this much after the one before ended started late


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


def paper_scenario(move=PAPER_MOVE, payloads=PAPER_PAYLOADS,
                   profiles=(BASELINE, BALANCED, SHAPED)):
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
    # The frame's residual (worst over modes, m) and settling time (s), planned and measured
    predicted_frame_residual: float = math.nan
    frame_residual: float = math.nan
    predicted_frame_settling_time: float = math.nan
    frame_settling_time: float = math.nan

    @classmethod
    def from_statuses(cls, move, planned, done, metrics):
        """Read the key/values of the planner's, the sim's and the monitor's statuses."""
        def figure(key, values=metrics):  # left out of the status when it has no value
            return float(values.get(key, math.nan))

        return cls(move=move, trajectory_id=int(done[Key.TRAJECTORY_ID]),
                   predicted_peak_force=float(planned[Key.PREDICTED_PEAK_FORCE]),
                   predicted_peak_moment=float(planned[Key.PREDICTED_PEAK_MOMENT]),
                   peak_force=figure(Key.PEAK_FORCE), peak_moment=figure(Key.PEAK_MOMENT),
                   rms_force=figure(Key.RMS_FORCE), rms_moment=figure(Key.RMS_MOMENT),
                   max_tracking_error=float(done[Key.MAX_TRACKING_ERROR]),
                   saturated=done[Key.SATURATED] == TRUE, late_steps=int(done[Key.LATE_STEPS]),
                   interrupted=metrics.get(Key.INTERRUPTED) == TRUE,
                   predicted_frame_residual=figure(Key.PREDICTED + Key.FRAME_RESIDUAL_AMPLITUDE,
                                                   planned),
                   frame_residual=figure(Key.FRAME_RESIDUAL_AMPLITUDE),
                   predicted_frame_settling_time=figure(Key.PREDICTED + Key.FRAME_SETTLING_TIME,
                                                        planned),
                   frame_settling_time=figure(Key.FRAME_SETTLING_TIME))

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


def results_table(results, baseline=BASELINE):
    """
    Lines of the predicted and measured peaks per payload, the reductions, and the frame.

    Only the outward moves count; every profile's reductions are against ``baseline`` at
    the same payload.  The frame's table (residual left on the frame, worst over its modes,
    and the time it takes to settle) comes when the moves have frame figures.
    """
    lines = [f'{"":22s}{"peak shaking force N":>24s}{"peak shaking moment N m":>26s}',
             f'{"payload, profile":22s}{"predicted":>12s}{"measured":>12s}'
             f'{"predicted":>13s}{"measured":>13s}']
    outward = [result for result in results if result.move.kind == 'out']
    by_payload = {payload: {result.move.profile: result for result in outward
                            if result.move.payload == payload}
                  for payload in sorted({result.move.payload for result in outward})}
    for payload, rows in by_payload.items():
        for profile, result in rows.items():
            lines.append(f'{payload:4g} kg {profile:16s}{result.predicted_peak_force:12.1f}'
                         f'{result.peak_force:12.1f}{result.predicted_peak_moment:13.1f}'
                         f'{result.peak_moment:13.1f}')
        for profile, ours in rows.items():
            if profile == baseline or baseline not in rows:
                continue
            figures = [reduction(getattr(ours, key), getattr(rows[baseline], key)) for key in
                       ('predicted_peak_force', 'peak_force', 'predicted_peak_moment',
                        'peak_moment')]
            lines.append(f'{payload:4g} kg {_short(profile) + " red.":16s}'
                         f'{100 * figures[0]:11.1f}%{100 * figures[1]:11.1f}%'
                         f'{100 * figures[2]:12.1f}%{100 * figures[3]:12.1f}%')
    lines.append(f'paper (ADAMS): {100 * PAPER_FORCE_REDUCTION:.1f}% force, '
                 f'{100 * PAPER_MOMENT_REDUCTION:.1f}% moment ({BALANCED} against {baseline})')
    if any(math.isfinite(result.predicted_frame_residual) for result in outward):
        lines += ['', f'{"":22s}{"frame residual um":>24s}{"frame settling s":>26s}',
                  f'{"payload, profile":22s}{"predicted":>12s}{"measured":>12s}'
                  f'{"predicted":>13s}{"measured":>13s}']
        for payload, rows in by_payload.items():
            for profile, result in rows.items():
                lines.append(f'{payload:4g} kg {profile:16s}'
                             f'{1e6 * result.predicted_frame_residual:12.1f}'
                             f'{1e6 * result.frame_residual:12.1f}'
                             f'{result.predicted_frame_settling_time:13.3f}'
                             f'{result.frame_settling_time:13.3f}')
    return lines


def _mean(values):
    return float(np.mean(values)) if len(values) else math.nan


def _median_ms(values):
    return f'{1e3 * np.median(values):.0f}' if len(values) else '-'


def _max_ms(values):
    return f'{1e3 * np.max(values):.0f}' if len(values) else '-'


def _short(profile):
    """com_bangbang -> bangbang, the name a reduction row has room for."""
    return profile.partition('_')[2]


def _point(values):
    return '(' + ', '.join(f'{value:g}' for value in values) + ')'


@dataclass(frozen=True)
class CycleReport:
    """
    What the suite said of a run of pick-and-place requests over the topics.

    ``requests`` are the planner's ``queued`` values of each request, ``starts`` the sim's
    stamp (s) of each request's first move starting, ``moves`` the monitor's metrics of every
    move in order, ``object_changes`` (stamp s, kg) each object the sim took or let go and
    ``answer_times`` (s) how long the planner took to answer each request, sent to answered.
    The steady cycle is from the second request on: the first one comes from elsewhere.
    Picks off a belt: ``missed`` are the planner's refusals of objects it cannot reach in
    time, and the moves' metrics have the sim's pick errors.
    """

    profile: str
    requests: tuple
    starts: tuple
    moves: tuple
    object_changes: tuple
    answer_times: tuple = ()
    missed: tuple = ()

    def belt_lines(self):
        """Return the figures of picks off a belt: picks per minute, missed, pick errors."""
        attaches = [stamp for stamp, mass in self.object_changes if mass > 0.0]
        errors = [(float(row[Key.PICK_POSITION_ERROR]), float(row[Key.PICK_VELOCITY_ERROR]))
                  for row in self.moves if Key.PICK_POSITION_ERROR in row]
        missed = sum(row.get(Key.MISSED) == TRUE for row in self.moves)
        rate = 60.0 * (len(attaches) - 1) / (attaches[-1] - attaches[0]) \
            if len(attaches) > 1 else math.nan
        position, velocity = (np.array(values) for values in zip(*errors)) if errors else \
            (np.full(1, math.nan), np.full(1, math.nan))
        residual = np.array([float(row[Key.FRAME_RESIDUAL_AT_PICK]) for row in self.moves
                             if Key.FRAME_RESIDUAL_AT_PICK in row] or [math.nan])
        return [f'  picks off the belt: {len(attaches)} taken, {rate:.1f} picks/min measured '
                f'(the grippers closing); {len(self.missed)} missed by the planner (out of '
                f'reach in time), {missed} by the gripper (beside its object)',
                f'  pick errors as the gripper closed: {1e3 * np.median(position):.3f} mm '
                f'median, {1e3 * position.max():.3f} mm at most; '
                f'{1e3 * np.median(velocity):.3f} mm/s median, {1e3 * velocity.max():.3f} '
                'mm/s at most',
                "  frame residual as the tool met its object (the monitor's): "
                f'{1e6 * np.median(residual):.1f} um median, '
                f'{1e6 * residual.max():.1f} um at most']

    @property
    def periods(self):
        """Return (planned, measured) times from each request's start to the next one's, s."""
        planned = np.array([float(request[Key.DURATION]) for request in self.requests[:-1]])
        return planned, np.diff(self.starts)

    @property
    def gaps(self):
        """Return how late each request started after the one before had ended, s (> 1 ms)."""
        planned, measured = self.periods
        late = measured - planned
        return late[late > GAP]

    @property
    def idle_time(self):
        """Return the sim's idle time between one request's end and the next one's start, s."""
        planned, measured = self.periods
        return float(np.maximum(measured - planned, 0.0).sum())

    @property
    def planned_cycle_time(self):
        """Mean planned period of the steady requests (the second one on), s."""
        return _mean(self.periods[0][1:])

    @property
    def measured_cycle_time(self):
        return _mean(self.periods[1][1:])

    @property
    def worst_cycle_time_error(self):
        """Largest |measured - planned| / planned period of the steady requests."""
        planned, measured = (values[1:] for values in self.periods)
        return float(np.max(np.abs(measured - planned) / planned)) if len(planned) else math.nan

    def figure(self, key, values=None):
        """Return the largest ``key`` of the moves' metrics (or ``values``), NaN if none has it."""
        numbers = [float(row[key]) for row in (self.moves if values is None else values)
                   if key in row]
        return max(numbers) if numbers else math.nan

    def lines(self):
        """Return the cycle's figures, planned and measured, as the controller prints them."""
        residual = Key.FRAME_WORST_RESIDUAL_AMPLITUDE
        on_frame = self.figure(Key.PREDICTED + Key.FRAME_FORCE, self.requests)
        return [
            f'{self.profile}: {len(self.requests)} pick and places, {len(self.moves)} moves '
            'measured',
            f'  cycle time {self.planned_cycle_time:.4f} s planned, '
            f'{self.measured_cycle_time:.4f} s measured ({60.0 / self.planned_cycle_time:.1f} '
            f'and {60.0 / self.measured_cycle_time:.1f} cycles/min); worst cycle '
            f'{100.0 * self.worst_cycle_time_error:.2f} % off its plan; '
            + (f'{len(self.gaps)} of {len(self.requests)} requests started late (planned '
               f'after the moves before them had ended), by up to {self.gaps.max():.3f} s'
               if len(self.gaps) else
               'every request started as the one before ended'),
            f'  planner answers in {_median_ms(self.answer_times)} ms median, '
            f'{_max_ms(self.answer_times)} ms at most; the sim idle between requests '
            f'{1e3 * self.idle_time:.1f} ms in all',
            f'  peak shaking force on a rigid base '
            f'{self.figure(Key.PREDICTED_PEAK_FORCE, self.requests):.1f} N planned'
            + (f' (on the frame {on_frame:.1f} N)' if math.isfinite(on_frame) else '')
            + f', {self.figure(Key.PEAK_FORCE):.1f} N measured',
            f'  frame residual on arrival '
            f'{1e6 * self.figure(Key.PREDICTED + residual, self.requests):.1f} um '
            f'planned, {1e6 * self.figure(residual):.1f} um measured (worst over modes and moves)']
