"""
EstimateFeed: the path of truth_monitor and quat_ref evaluate from estimates to an ErrorTracker.

Batches, rejections before there is a quaternion, samples held until the truth is known.
"""

import numpy
from quat_ref_node.core.scoring.feed import EstimateFeed
from quat_ref_node.core.scoring.tracker import ErrorTracker

T0 = 1_000_000_000
MS = 1_000_000
IDENTITY = numpy.array([1.0, 0.0, 0.0, 0.0])


def identity_truth(stamps_ns):
    """Return the identity at every stamp."""
    return numpy.tile(IDENTITY, (len(stamps_ns), 1))


def no_truth(stamps_ns):
    """Return no truth at any stamp."""
    return numpy.full((len(stamps_ns), 4), numpy.nan)


def sample(n):
    """Return estimate n: stamp T0 + n ms, a rotation of n mrad about x, no covariance."""
    half = 0.5e-3 * n
    return T0 + n * MS, numpy.array([numpy.cos(half), numpy.sin(half), 0.0, 0.0]), None


def nonzero(tracker):
    """Return the rejection counts that are not zero."""
    return {reason: count for reason, count in tracker.rejected.items() if count}


def test_samples_go_to_the_tracker_a_batch_at_a_time():
    """Batches of 3: one add per full batch, flush adds the rest; statistics as one by one."""
    batches = []
    tracker = ErrorTracker(identity_truth, T0)
    feed = EstimateFeed(tracker, batch_size=3, on_errors=batches.append)
    for n in range(1, 8):
        feed.add(sample(n))
    assert [len(errors.stamps_ns) for errors in batches] == [3, 3]
    assert tracker.statistics.count == 6
    feed.flush()
    feed.flush()  # nothing left: no empty add
    assert [len(errors.stamps_ns) for errors in batches] == [3, 3, 1]
    one_by_one = ErrorTracker(identity_truth, T0)
    for n in range(1, 8):
        stamp, q, _ = sample(n)
        one_by_one.add([stamp], q[None, :])
    assert tracker.summary()['count'] == one_by_one.summary()['count'] == 7
    assert tracker.summary()['max_rad'] == one_by_one.summary()['max_rad']
    assert numpy.concatenate([e.stamps_ns for e in batches]).tolist() == [
        sample(n)[0] for n in range(1, 8)]


def test_a_message_without_orientation_is_counted_at_once():
    """None is a no_orientation rejection, counted before any batch is full; reject() too."""
    tracker = ErrorTracker(identity_truth, T0)
    feed = EstimateFeed(tracker, batch_size=100)
    feed.add(sample(1))
    feed.add(None)
    feed.reject('undecodable', 2)
    assert nonzero(tracker) == {'no_orientation': 1, 'undecodable': 2}
    assert tracker.statistics.count == 0
    feed.flush()
    assert tracker.statistics.count == 1


def test_samples_are_held_until_the_truth_is_known():
    """Held up to the limit (the oldest dropped as before_model), then added in one batch."""
    batches = []
    waiting = ErrorTracker(no_truth, 0)
    feed = EstimateFeed(waiting, on_errors=batches.append, hold_limit=2)
    for n in (1, 2, 3):
        feed.add(sample(n))
    feed.add(None)
    assert feed.holding and feed.held == 2 and batches == []
    assert nonzero(waiting) == {'before_model': 1, 'no_orientation': 1}
    tracker = ErrorTracker(identity_truth, T0)
    feed.start(tracker)
    assert not feed.holding and feed.held == 0 and feed.tracker is tracker
    assert [errors.stamps_ns.tolist() for errors in batches] == [[sample(2)[0], sample(3)[0]]]
    assert nonzero(tracker) == {'before_model': 1, 'no_orientation': 1}
    feed.add(sample(4))  # batch size 1: at once
    assert len(batches) == 2 and tracker.statistics.count == 3


def test_a_new_tracker_starts_again():
    """After the truth is known, start() finishes the old tracker's batch; nothing is carried."""
    old = ErrorTracker(identity_truth, T0)
    feed = EstimateFeed(old, batch_size=10)
    feed.add(sample(1))
    feed.add(sample(1))  # a duplicate, rejected by the old tracker
    new = ErrorTracker(identity_truth, T0)
    feed.start(new)
    assert old.statistics.count == 1 and nonzero(old) == {'duplicate': 1}
    feed.add(sample(2))
    feed.flush()
    assert new.statistics.count == 1 and nonzero(new) == {}
