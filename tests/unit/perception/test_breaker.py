"""The per-worker circuit breaker, on a fake clock: closed → open → half-open → closed or open again."""

from __future__ import annotations

import pytest

from services.perception.breaker import Breaker, BreakerPolicy, BreakerState


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


def _breaker(clock: FakeClock, threshold: int = 3) -> Breaker:
    return Breaker(BreakerPolicy(threshold=threshold, backoff_s=1.0, max_backoff_s=4.0), clock)


def test_opens_after_threshold_consecutive_failures_and_a_success_resets_the_count(clock):
    b = _breaker(clock)
    assert not b.failure(1) and not b.failure(2)
    b.success()  # the streak is broken: two more failures do not open it
    assert not b.failure(3) and not b.failure(4)
    assert b.state is BreakerState.CLOSED and b.allows() and not b.quarantined
    assert b.failure(5)  # the third in a row trips
    assert b.state is BreakerState.OPEN and b.quarantined and not b.allows()
    assert b.trips == 1 and b.consecutive == 3 and b.retry_in() == pytest.approx(1.0)


def test_half_open_after_the_backoff_admits_exactly_one_trial(clock):
    b = _breaker(clock, threshold=1)
    b.failure(1)
    clock.now += 0.999
    assert b.state is BreakerState.OPEN and not b.allows()
    clock.now += 0.001
    assert b.state is BreakerState.HALF_OPEN and b.allows() and b.quarantined and b.retry_in() == 0.0
    b.dispatched(7)
    assert b.trial == 7 and not b.allows()  # one trial at a time
    b.success()
    assert b.state is BreakerState.CLOSED and b.allows() and b.consecutive == 0 and b.trial is None


def test_a_failed_trial_reopens_with_a_doubling_backoff_up_to_the_cap(clock):
    b = _breaker(clock, threshold=1)
    b.failure(1)
    waits = []
    for job in range(10, 14):
        clock.now += b.retry_in()
        assert b.state is BreakerState.HALF_OPEN
        b.dispatched(job)
        assert b.failure(job)  # a failed trial is a trip too
        waits.append(b.retry_in())
    assert waits == [2.0, 4.0, 4.0, 4.0] and b.trips == 5
    clock.now += 4.0
    b.dispatched(20)
    b.success()
    b.failure(21)  # after a success the back-off starts over
    assert b.retry_in() == 1.0


def test_late_failures_of_jobs_sent_before_the_trip_neither_extend_nor_consume_the_trial(clock):
    b = _breaker(clock, threshold=2)
    b.failure(1)
    assert b.failure(2)
    assert not b.failure(3)  # in flight when it tripped: no second trip, no longer back-off
    assert b.trips == 1 and b.retry_in() == 1.0
    clock.now += 1.0
    b.dispatched(4)
    assert not b.failure(3) and b.trial == 4  # still not the trial's verdict


def test_an_abandoned_trial_frees_the_slot(clock):
    b = _breaker(clock, threshold=1)
    b.failure(1)
    clock.now += 1.0
    b.dispatched(2)
    b.abandoned(99)
    assert not b.allows()
    b.abandoned(2)  # the worker left while the trial was out
    assert b.allows() and b.state is BreakerState.HALF_OPEN


def test_a_job_sent_while_closed_is_no_trial(clock):
    b = _breaker(clock)
    b.dispatched(1)
    assert b.trial is None


@pytest.mark.parametrize(
    ("threshold", "backoff", "cap", "factor"),
    [(0, 1.0, 2.0, 2.0), (1, 0.0, 2.0, 2.0), (1, 3.0, 2.0, 2.0), (1, 1, 2, 0.5)],
)
def test_nonsense_policies_are_refused(threshold, backoff, cap, factor):
    with pytest.raises(AssertionError):
        BreakerPolicy(threshold=threshold, backoff_s=backoff, max_backoff_s=cap, factor=factor)
