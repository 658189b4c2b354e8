"""The planner's queue and chain without ROS: a fake clock, a worker run by the test."""

from types import SimpleNamespace

from delta_balance.errors import DeltaBalanceError
from delta_balance.planning.pick_place import (BUDGET, frame_force, FRAME_MARGIN, LIFT,
                                               OBJECT_MASS, pick_place_timeline,
                                               plan_pick_place, standard_cycle)
from delta_balance.planning.planner_queue import (ALLOWANCE_FACTOR, ANSWER_LAG, BELT_LEAD,
                                                  CYCLE_LEAD,
                                                  CycleChain, IN_FLIGHT_GRACE, MissedStart,
                                                  NotReady, plan_request, PLANNING_ALLOWANCE,
                                                  PLANNING_TIMES_KEPT, PlanningQueue,
                                                  RecentPlans, REST_RESOLUTION, ringing_key,
                                                  SAME_POINT)
import numpy as np
import pytest

NS = 1_000_000_000
LEAD_NS = round(CYCLE_LEAD * NS)


class FakeClock:
    """The sim's time and the monotonic clock, advanced by the test."""

    def __init__(self, now_ns=100 * NS):
        self.ns = now_ns
        self.seconds = 50.0

    def now_ns(self):
        return self.ns

    def monotonic(self):
        return self.seconds

    def advance(self, seconds):
        self.ns += round(seconds * NS)
        self.seconds += seconds


class Worker:
    """Runs the planning queue's worker when the test says."""

    def __init__(self):
        self.works = []
        self.notified = 0

    def run(self, work):
        self.works.append(work)

    def notify(self):
        self.notified += 1

    def finish(self):
        self.works.pop(0)()


def fake_request(duration, end, frame_force=1.0):
    """Make a planned pick and place as the chain reads it: its duration and where it ends."""
    plan = SimpleNamespace(platform_positions=[np.zeros(3), np.array(end, dtype=float)])
    return SimpleNamespace(duration=duration, to_place=SimpleNamespace(plan=plan),
                           frame_force=frame_force, ringing=None, grip=None)


@pytest.fixture
def clock():
    return FakeClock()


@pytest.fixture
def chain(clock):
    """Make a chain for a robot without a frame: no ringing."""
    return CycleChain(SimpleNamespace(frame=None), clock.now_ns, clock.monotonic)


@pytest.fixture
def worker():
    return Worker()


@pytest.fixture
def queue(worker):
    return PlanningQueue(worker.notify, worker.run)


def test_goals_wait_their_turn_while_one_is_planned(queue, worker):
    handled, plans = [], RecentPlans(4)

    def on_goal(name):
        handled.append(name)
        queue.plan_then(plans, lambda x: x * 2, (len(name),), handled.append, None)

    queue.in_turn(on_goal, 'a')  # idle: handled at once, planned in the worker
    queue.in_turn(on_goal, 'bb')
    queue.in_turn(on_goal, 'ccc')
    assert handled == ['a'] and len(worker.works) == 1
    worker.finish()
    assert worker.notified == 1 and handled == ['a']  # answered in the caller's thread only
    queue.planned()
    # a's plan, then bb is taken and planned; ccc waits for it
    assert handled == ['a', 2, 'bb'] and len(worker.works) == 1
    worker.finish()
    queue.planned()
    assert handled == ['a', 2, 'bb', 4, 'ccc']
    worker.finish()
    queue.planned()
    assert handled == ['a', 2, 'bb', 4, 'ccc', 6]
    assert plans.get((2,)) == 4


def test_a_kept_plan_is_answered_at_once(queue, worker):
    plans, answers = RecentPlans(4), []
    plans.put(('key',), 'kept')
    queue.plan_then(plans, None, ('key',), answers.append, None)
    queue.in_turn(answers.append, 'next')
    assert answers == ['kept', 'next'] and worker.works == []


def test_recent_plans_forget_the_least_recently_used():
    plans = RecentPlans(2)
    plans.put('a', 1)
    plans.put('b', 2)
    assert plans.get('a') == 1  # now the most recent
    plans.put('c', 3)
    assert (plans.get('a'), plans.get('b'), plans.get('c')) == (1, None, 3)


def test_a_refused_plan_is_refused_and_not_kept(queue, worker):
    plans, answers, refusals = RecentPlans(4), [], []

    def refuse(_):
        raise DeltaBalanceError('too fast')

    queue.plan_then(plans, refuse, (1,), answers.append, refusals.append)
    worker.finish()
    queue.planned()
    assert answers == [] and [str(error) for error in refusals] == ['too fast']
    assert plans.get((1,)) is None


def test_a_bug_in_the_planning_is_raised_in_the_callers_thread(queue, worker):
    queue.plan_then(RecentPlans(4), lambda: 1 / 0, (), None, None)
    worker.finish()
    with pytest.raises(ZeroDivisionError):
        queue.planned()


def test_a_stop_hands_over_the_planning_and_drops_its_result(queue, worker):
    answers = []
    queue.plan_then(RecentPlans(4), lambda: 'plan', (), answers.append, None)
    queue.in_turn(answers.append, 'waiting')
    planning = queue.stop()
    assert planning.key == () and planning.then == answers.append
    worker.finish()  # the worker ends after the stop: nobody is told
    assert worker.notified == 0 and queue.stop() is None
    queue.planned()
    assert answers == []


def test_of_a_burst_the_oldest_waiting_are_dropped(worker):
    queue = PlanningQueue(worker.notify, worker.run, waiting=3)
    handled = []
    queue.plan_then(RecentPlans(4), lambda: 'plan', (), handled.append, None)
    for number in range(5):
        queue.in_turn(handled.append, number)
    worker.finish()
    queue.planned()
    assert handled == ['plan', 2, 3, 4]


def test_cycles_chain_from_where_the_queued_ones_end(chain, clock):
    now = clock.ns
    start_ns, key = chain.request_key((0.0, 0.0, -0.9), 'pick', 'place', 0.02, 0.1, 40.0,
                                      'com_bangbang', 0.5, 0.1, 1000.0)
    assert start_ns == now + LEAD_NS and key[0] == (0.0, 0.0, -0.9) and key[-1] is None
    assert key[1:-1] == ('pick', 'place', 0.02, 0.1, 40.0, 'com_bangbang', 0.5, 0.1, 1000.0,
                         None)  # at rest, not on a belt
    assert chain.queue(fake_request(2.0, (0.1, 0.0, -0.9)), start_ns, 40.0, 0.5) \
        == (start_ns, 1.0)
    first_end = start_ns + 2 * NS
    assert chain.cycle_end[0] == first_end
    # the next is planned from the first's end, to start when it ends
    clock.advance(0.5)
    assert list(chain.request_start(lambda: pytest.fail('not idle'))) == [0.1, 0.0, -0.9]
    second_ns, _ = chain.request_key((0.1, 0.0, -0.9), 'place', 'pick', 0.02, 0.1, 40.0,
                                     'com_bangbang', 0.5, 0.1, 1000.0)
    assert second_ns == first_end
    assert chain.queue(fake_request(3.0, (0.0, 0.0, -0.9)), second_ns, 40.0, 0.5)[0] \
        == first_end
    assert chain.cycle_end[0] == first_end + 3 * NS
    # one planned for an earlier start still goes after the queued ones
    assert chain.queue(fake_request(1.0, (0.0, 0.0, -0.9)), first_end, 40.0, 0.5)[0] \
        == first_end + 3 * NS
    with pytest.raises(NotReady, match='cycles are queued until'):
        chain.check_idle()


def test_a_request_whose_planning_did_not_keep_up_starts_late(chain, clock):
    planned_ns, _ = chain.request_key((0.0, 0.0, -0.9), 'pick', 'place', 0.02, 0.1, 40.0,
                                      'com_bangbang', 0.0, 0.1, 1000.0)
    clock.advance(1.0)  # the planning took a second
    start_ns, _ = chain.queue(fake_request(2.0, (0.1, 0.0, -0.9)), planned_ns, 40.0, 0.0)
    assert start_ns == clock.ns + LEAD_NS > planned_ns


def test_cycles_that_ended_are_forgotten(chain, clock):
    start_ns = clock.ns + LEAD_NS
    chain.queue(fake_request(2.0, (0.1, 0.0, -0.9)), start_ns, 40.0, 0.0)
    clock.ns = start_ns + 2 * NS - 1
    chain.forget_ended()
    assert chain.cycle_end is not None
    clock.ns += 1
    chain.forget_ended()
    assert chain.cycle_end is None
    chain.check_idle()
    # an idle robot within SAME_POINT of the last end starts there; farther, where it is
    near = (0.1 + SAME_POINT / 2, 0.0, -0.9)
    assert list(chain.request_start(lambda: np.array(near))) == [0.1, 0.0, -0.9]
    far = (0.1 + 2 * SAME_POINT, 0.0, -0.9)
    assert list(chain.request_start(lambda: np.array(far))) == list(far)
    assert chain.request_key(far, 'pick', 'place', 0.02, 0.1, 40.0, 'com_bangbang', 0.0, 0.1,
                             1000.0)[0] == clock.ns + LEAD_NS


def test_a_rejected_move_aborts_the_queued_cycles(chain, clock):
    assert chain.follow_sim('rejected', '4', 'jump') is None  # nothing queued
    chain.queue(fake_request(2.0, (0.1, 0.0, -0.9)), clock.ns + LEAD_NS, 40.0, 0.0)
    assert chain.follow_sim('done', '5', '') is None and chain.cycle_end is not None
    assert chain.follow_sim('rejected', '6', 'jump') == 'the sim rejected trajectory 6: jump'
    assert chain.cycle_end is None
    assert chain.request_start(lambda: (0.2, 0.0, -0.9)) == (0.2, 0.0, -0.9)


def test_one_goal_in_flight_at_a_time(chain, clock):
    chain.check_idle()
    chain.goal_sent(0.3)
    with pytest.raises(NotReady, match='one move at a time'):
        chain.check_idle()
    chain.follow_sim('accepted', '7', '')
    chain.follow_sim('done', '6', '')  # not the move sent
    with pytest.raises(NotReady):
        chain.check_idle()
    chain.follow_sim('done', '7', '')
    chain.check_idle()
    # a move rejected before it was accepted frees the next too
    chain.goal_sent(0.3)
    chain.follow_sim('rejected', '8', 'jump')
    chain.check_idle()


def test_a_sim_that_never_answers_is_given_up_on(chain, clock):
    chain.goal_sent(0.3)
    clock.advance(0.3 + IN_FLIGHT_GRACE - 0.01)
    with pytest.raises(NotReady):
        chain.check_idle()
    clock.advance(0.02)
    chain.check_idle()
    chain.follow_sim('accepted', '9', '')  # late: the move given up on is not followed
    chain.check_idle()


def test_a_request_is_planned_on_the_ringing_at_its_start(robot, clock):
    chain = CycleChain(robot, clock.now_ns, clock.monotonic)
    start, pick, place = robot.home, (0.05, 0.0, -1.05), (-0.05, 0.0, -1.05)
    request = plan_pick_place(robot, start, pick, place, 0.02, 0.1, 40.0)
    planned_ns = clock.ns + LEAD_NS
    chain.queue(request, planned_ns, 40.0, 0.0)
    end_ns = planned_ns + round(request.duration * NS)
    assert chain.ringing_at(end_ns, 40.0, 0.0) is not None
    clock.ns = end_ns
    chain.forget_ended()
    # the frame rings: a frame-aware request starts after the planning allowance, on the
    # ringing then; the others start at once and are planned as from rest
    shaped_ns, shaped = chain.request_key(place, pick, place, 0.02, 0.1, 40.0, 'com_shaped',
                                          0.0, 0.1, 1000.0)
    assert shaped_ns == end_ns + LEAD_NS + round(PLANNING_ALLOWANCE * NS)
    assert shaped[-1] == ringing_key(chain.ringing_at(shaped_ns, 40.0, 0.0)) is not None
    rigid_ns, rigid = chain.request_key(place, pick, place, 0.02, 0.1, 40.0, 'com_bangbang',
                                        0.0, 0.1, 1000.0)
    assert rigid_ns == end_ns + LEAD_NS and rigid[-1] is None
    # long after, the frame is at rest: no allowance, no ringing
    clock.advance(600.0)
    rest_ns, rest = chain.request_key(place, pick, place, 0.02, 0.1, 40.0, 'com_shaped',
                                      0.0, 0.1, 1000.0)
    assert rest_ns == clock.ns + LEAD_NS and rest[-1] is None


def test_a_chain_s_first_request_leaves_the_next_one_its_planning_allowance(robot, clock):
    """A request from an idle robot ends late enough for the next to follow, planned in time."""
    chain = CycleChain(robot, clock.now_ns, clock.monotonic)
    start, pick, place = robot.home, (0.05, 0.0, -1.05), (-0.05, 0.0, -1.05)
    request = plan_pick_place(robot, start, pick, place, 0.02, 0.1, 40.0)
    chain.took('com_arch', 4.0)  # a cold first plan: the next is allowed 6 s
    allowance = chain.allowance('com_arch')
    assert allowance > request.duration
    ready_ns = clock.ns + LEAD_NS
    start_ns, _ = chain.queue(request, ready_ns, 40.0, 0.0, 'com_arch')
    end_ns = chain.cycle_end[0]
    assert start_ns > ready_ns
    assert end_ns == pytest.approx(ready_ns + (allowance + ANSWER_LAG) * NS, abs=1)
    assert chain.ringing_at(end_ns, 40.0, 0.0) is not None
    # the next request, sent on its answer, is planned on the ringing at its end: no gap
    clock.advance(ANSWER_LAG / 2)
    next_ns, key = chain.request_key(place, pick, place, 0.02, 0.1, 40.0, 'com_arch', 0.0,
                                     0.1, 1000.0)
    assert next_ns == end_ns and key[-1] is not None
    assert chain.queue(request, next_ns, 40.0, 0.0, 'com_arch')[0] == end_ns  # not idle
    # a profile not planned on the ringing (so not allowed its planning) starts at once
    rigid = CycleChain(robot, clock.now_ns, clock.monotonic)
    rigid.took('com_bangbang', 4.0)
    assert rigid.queue(request, clock.ns + LEAD_NS, 40.0, 0.0, 'com_bangbang')[0] \
        == clock.ns + LEAD_NS


def test_the_planning_allowance_is_the_quickest_recent_plan_s_of_its_profile(chain):
    assert chain.allowance('com_arch') == PLANNING_ALLOWANCE  # none planned yet
    for seconds in (110.0, 6.0, 9.0):  # the first, its caches cold, is the slowest
        chain.took('com_arch', seconds)
    assert chain.allowance('com_arch') == ALLOWANCE_FACTOR * 6.0
    for _ in range(PLANNING_TIMES_KEPT - 1):
        chain.took('com_arch', 8.0)
    assert chain.allowance('com_arch') == ALLOWANCE_FACTOR * 8.0  # 6 s is forgotten
    chain.took('com_shaped', 0.08)
    assert chain.allowance('com_shaped') == PLANNING_ALLOWANCE


def test_a_request_slow_to_plan_is_planned_from_rest_and_starts_once_the_frame_is(robot,
                                                                                  clock):
    """Planned on the ringing at the queued request's end, it would meet another ringing."""
    chain = CycleChain(robot, clock.now_ns, clock.monotonic)
    start, pick, place = robot.home, (0.05, 0.0, -1.05), (-0.05, 0.0, -1.05)
    request = plan_pick_place(robot, start, pick, place, 0.02, 0.1, 40.0)
    chain.took('com_arch', 7.0)
    chain.queue(request, clock.ns + LEAD_NS, 40.0, 0.0)
    end_ns = chain.cycle_end[0]
    assert chain.ringing_at(end_ns, 40.0, 0.0) is not None
    planned_ns, key = chain.request_key(place, pick, place, 0.02, 0.1, 40.0, 'com_arch', 0.0,
                                        0.1, 1000.0)
    assert planned_ns == clock.ns + LEAD_NS + round(ALLOWANCE_FACTOR * 7.0 * NS) > end_ns
    assert key[-1] is None  # the frame is at rest by then
    # planned in 5 s: it starts at once, the frame at rest, not at the allowance's end
    clock.advance(5.0)
    rested = plan_pick_place(robot, place, pick, place, 0.02, 0.1, 40.0)
    assert chain.queue(rested, planned_ns, 40.0, 0.0)[0] == clock.ns + LEAD_NS < planned_ns
    # one planned from rest for a later start, the frame ringing before it: it starts as
    # soon as the frame is at rest
    end_ns = chain.cycle_end[0]
    rest_ns = chain.rest_ns(end_ns, 40.0, 0.0)
    assert_first_at_rest(chain, end_ns, rest_ns)
    assert end_ns < rest_ns < end_ns + 10 * NS
    assert chain.queue(rested, end_ns + 10 * NS, 40.0, 0.0)[0] == rest_ns


def assert_first_at_rest(chain, stamp_ns, rest_ns):
    """Check that the frame rings at ``stamp_ns`` and until ``rest_ns``, then rests."""
    assert chain.ringing_at(stamp_ns, 40.0, 0.0) is not None
    assert chain.ringing_at(rest_ns - round(REST_RESOLUTION * NS), 40.0, 0.0) is not None
    assert chain.ringing_at(rest_ns, 40.0, 0.0) is None
    assert chain.rest_ns(rest_ns, 40.0, 0.0) == rest_ns


def test_a_request_that_missed_its_ringing_is_planned_again_from_rest(robot, clock):
    """Planned on the ringing at its start, it would push on the frame by more if late."""
    chain = CycleChain(robot, clock.now_ns, clock.monotonic)
    start, pick, place = robot.home, (0.05, 0.0, -1.05), (-0.05, 0.0, -1.05)
    chain.queue(plan_pick_place(robot, start, pick, place, 0.02, 0.1, 40.0),
                clock.ns + LEAD_NS, 40.0, 0.0)
    queued_end = chain.cycle_end
    arguments = (place, pick, place, 0.02, 0.1, 40.0, 'com_shaped', 0.0, 0.1, 1000.0)
    planned_ns, key = chain.request_key(*arguments)
    assert key[-1] is not None  # planned on the ringing at its start
    request = plan_request(robot, *key)
    assert request.frame_force <= 40.0 * (1.0 + FRAME_MARGIN)
    # the planning took 8 ms longer than allowed: the ringing then pushes it over the budget
    late_ns = planned_ns + 8_000_000
    clock.ns = late_ns - LEAD_NS
    late = frame_force(robot.frame, *pick_place_timeline(request, 1),
                       chain.ringing_at(late_ns, 40.0, 0.0))
    assert late > 40.0 * (1.0 + FRAME_MARGIN)
    with pytest.raises(MissedStart, match=f'pushing on the frame by {late:.1f} N') as missed:
        chain.queue(request, planned_ns, 40.0, 0.0)
    assert missed.value.from_rest
    assert chain.cycle_end == queued_end  # nothing queued
    rest_ns, key = chain.request_key(*arguments, from_rest=True)
    assert_first_at_rest(chain, late_ns, rest_ns)
    assert key[-1] is None
    rested = plan_request(robot, *key)
    assert chain.queue(rested, rest_ns, 40.0, 0.0) == (rest_ns, rested.frame_force)
    assert rested.frame_force <= 40.0 * (1.0 + FRAME_MARGIN)


def test_a_belt_request_that_missed_its_start_is_planned_again_from_a_later_start(robot,
                                                                                  clock):
    """
    Its object moves on: not from rest, seconds later, but on the ringing at a new start.

    That start is BELT_LEAD and the warm allowance from now, after the queued moves.
    """
    chain = CycleChain(robot, clock.now_ns, clock.monotonic)
    pick, place = standard_cycle(robot)
    velocity = np.array([0.0, 0.3, 0.0])
    chain.queue(plan_pick_place(robot, place, pick, place, LIFT, OBJECT_MASS, BUDGET,
                                row='com_arch'), clock.ns + LEAD_NS, BUDGET, 0.0)
    seen_ns = clock.ns  # where the camera saw the object
    arguments = (place, pick, place, LIFT, OBJECT_MASS, BUDGET, 'com_arch', 0.0, 0.05, 1000.0,
                 (velocity, seen_ns))
    planned_ns, key = chain.request_key(*arguments)
    request = plan_request(robot, *key)
    clock.ns = planned_ns  # the planning took all the lead
    with pytest.raises(MissedStart, match='meet its object on the belt') as missed:
        chain.queue(request, planned_ns, BUDGET, 0.0)
    assert not missed.value.from_rest
    again_ns, again = chain.request_key(*arguments, from_rest=missed.value.from_rest)
    assert again_ns >= clock.ns + round(BELT_LEAD * NS)
    assert again[-1] == ringing_key(chain.ringing_at(again_ns, BUDGET, 0.0))
    assert again[-1] is not None  # on the frame's ringing, as a chain plans
    assert again[1] == pytest.approx(pick + velocity * (again_ns - seen_ns) / NS, abs=1e-9)


def test_a_frame_at_rest_or_absent_is_at_rest_at_once(robot, clock, chain):
    rigid = chain.rest_ns(clock.ns, 40.0, 0.0)
    assert rigid == clock.ns  # no frame
    framed = CycleChain(robot, clock.now_ns, clock.monotonic)
    assert framed.rest_ns(clock.ns, 40.0, 0.0) == clock.ns  # nothing has moved it
