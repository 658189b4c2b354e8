"""The sim's trajectory queue without ROS or physics: steps at times the test gives."""

from types import SimpleNamespace

from delta_balance.planning.trajectory import TrajectoryError
from delta_balance.sim.trajectory_queue import TrajectoryQueue, TrajectoryRejected
import pytest

NS = 1_000_000_000
STEP_NS = 1_000_000  # a 1 kHz sim


class Trajectories:
    """Makes stand-in trajectories, and records where each was made to start from."""

    def __init__(self):
        self.starts = []

    def make(self, duration, final):
        def make(positions):
            self.starts.append(positions)
            return SimpleNamespace(duration=duration, final_positions=final)
        return make


@pytest.fixture
def queue():
    return TrajectoryQueue(STEP_NS)


@pytest.fixture
def made():
    return Trajectories()


def run(queue, from_ns, to_ns):
    """Step from ``from_ns`` to ``to_ns`` (excluded): return (id, elapsed, first, last)."""
    steps = []
    for now_ns in range(from_ns, to_ns, STEP_NS):
        step = queue.step(now_ns)
        steps.append(None if step is None else (step.execution.trajectory_id,
                                                round(step.elapsed, 9), step.first, step.last))
    return steps


def test_an_unstamped_trajectory_runs_from_the_next_step_to_its_end(queue, made):
    execution, queued = queue.accept(0, 5 * NS, 'here', 0.2, made.make(0.002, 'there'))
    assert (execution.trajectory_id, execution.payload, queued) == (1, 0.2, False)
    assert made.starts == ['here'] and execution.chain_end_ns is None  # not started
    steps = run(queue, 5 * NS + 7, 5 * NS + 7 + 4 * STEP_NS)
    assert steps == [(1, 0.0, True, False), (1, 0.001, False, False), (1, 0.002, False, True),
                     None]
    assert execution.start_ns == 5 * NS + 7
    assert execution.chain_end_ns == 5 * NS + 7 + 2 * STEP_NS


def test_a_future_stamped_trajectory_starts_at_the_step_that_holds_its_stamp(queue, made):
    stamp = 2 * NS + STEP_NS // 2
    execution, _ = queue.accept(stamp, NS, 'here', 0.0, made.make(0.001, 'there'))
    assert execution.start_ns == stamp
    steps = run(queue, 2 * NS - STEP_NS, 2 * NS + 3 * STEP_NS)
    # 2 s - 1 ms ends before the stamp: the robot holds; the step at 2 s holds the stamp
    assert steps == [None, (1, 0.0, True, False), (1, 0.001, False, True), None]
    assert execution.start_ns == 2 * NS  # t = 0 at that step
    assert execution.chain_end_ns == stamp + STEP_NS  # by its stamp


def test_a_trajectory_stamped_between_steps_has_moved_its_last_before_its_stamped_end(queue,
                                                                                      made):
    """
    What is scheduled at its stamped end (the object at a pick) comes after its last motion.

    Stamped 0.3 ms into a step, it ran from the next one, 0.7 ms late, and its last motion
    step was the first at or after its stamped end, where the object came on: the object
    then rode on a platform still braking.
    """
    stamp, duration = 10 * STEP_NS + 3 * STEP_NS // 10, 0.0053
    queue.accept(stamp, 0, 'here', 0.0, made.make(duration, 'there'))
    steps = run(queue, 0, 20 * STEP_NS)
    moving = [index * STEP_NS for index, step in enumerate(steps)
              if step is not None and step[1] < duration]
    assert moving[0] <= stamp < moving[0] + STEP_NS
    assert moving[-1] < stamp + round(duration * NS)  # the step at the end is after it


def test_a_trajectory_stamped_in_the_past_starts_at_once(queue, made):
    execution, _ = queue.accept(NS, 3 * NS, 'here', 0.0, made.make(0.001, 'there'))
    assert execution.start_ns is None and execution.stamp_ns == NS
    assert run(queue, 3 * NS, 3 * NS + STEP_NS) == [(1, 0.0, True, False)]


def test_the_next_of_a_chain_is_queued_and_starts_from_the_last_ones_end(queue, made):
    queue.accept(NS, 0, 'here', 0.0, made.make(1.0, 'pick'))
    second, queued = queue.accept(2 * NS, 0, 'here', 0.5, made.make(0.5, 'place'))
    assert queued and second.trajectory_id == 2 and made.starts == ['here', 'pick']
    # one stamped before the last queued ends would cut into it: busy, with the next id
    with pytest.raises(TrajectoryRejected, match='busy: the trajectory before ends at '
                       '2.5000 s; this one is stamped 2.4000 s') as rejected:
        queue.accept(round(2.4 * NS), 0, 'here', 0.0, made.make(0.1, 'back'))
    assert rejected.value.trajectory_id == 3 and len(made.starts) == 2
    # one step of slack: a stamp less than a step before the end is the next of the chain
    with pytest.raises(TrajectoryRejected):
        queue.accept(round(2.5 * NS) - STEP_NS, 0, 'here', 0.0, made.make(0.1, 'back'))
    third, queued = queue.accept(round(2.5 * NS) - STEP_NS + 1, 0, 'here', 0.0,
                                 made.make(0.1, 'back'))
    assert queued and third.trajectory_id == 5 and made.starts[-1] == 'place'
    steps = run(queue, NS, 3 * NS)
    order = [step for step in steps if step is not None and (step[2] or step[3])]
    assert order == [(1, 0.0, True, False), (1, 1.0, False, True),
                     (2, 0.0, True, False), (2, 0.5, False, True),
                     (5, 0.0, True, False), (5, 0.1, False, True)]
    assert steps.index((2, 0.0, True, False)) == 1001  # the step after the first's last
    assert (second.start_ns, third.start_ns) == (2 * NS + STEP_NS, round(2.5 * NS) + 2 * STEP_NS)


def test_the_next_of_a_chain_runs_right_after_one_that_runs_late(queue, made):
    first, _ = queue.accept(NS, 0, 'here', 0.0, made.make(0.01, 'pick'))
    second, _ = queue.accept(NS + 10 * STEP_NS, 0, 'here', 0.0, made.make(0.01, 'place'))
    late = NS + 5 * STEP_NS  # the first step comes late: the first ends after the second's stamp
    steps = run(queue, late, late + 22 * STEP_NS)
    assert steps[10] == (1, 0.01, False, True) and steps[11] == (2, 0.0, True, False)
    assert second.start_ns == late + 11 * STEP_NS and steps[21] == (2, 0.01, False, True)
    # still chained by the stamps: the next is stamped at the second's planned end
    assert second.chain_end_ns == NS + 20 * STEP_NS


def test_an_unstamped_trajectory_behind_one_not_started_is_busy(queue, made):
    queue.accept(0, 0, 'here', 0.0, made.make(1.0, 'pick'))
    with pytest.raises(TrajectoryRejected, match='before has not started yet'):
        queue.accept(0, 0, 'here', 0.0, made.make(1.0, 'place'))
    run(queue, 0, STEP_NS)  # it starts: one stamped now would cut into it
    with pytest.raises(TrajectoryRejected, match='ends at 1.0000 s'):
        queue.accept(0, STEP_NS, 'here', 0.0, made.make(1.0, 'place'))


def test_a_bad_trajectory_is_rejected_with_its_id_and_leaves_the_queue_as_it_was(queue, made):
    def bad(positions):
        raise TrajectoryError('a jump')

    with pytest.raises(TrajectoryRejected, match='^a jump$') as rejected:
        queue.accept(0, 0, 'here', 0.0, bad)
    assert rejected.value.trajectory_id == 1
    assert run(queue, 0, STEP_NS) == [None]
    execution, queued = queue.accept(0, 0, 'now here', 0.0, made.make(0.001, 'there'))
    assert (execution.trajectory_id, queued, made.starts) == (2, False, ['now here'])
