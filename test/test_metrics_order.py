"""
ErrorTracker against bad stamps and bad quaternions: nothing is counted twice, nothing poisons.

Shared by truth_monitor and quat_ref evaluate. The expected accepted stamps are written out by
hand for each sequence; errors are checked against scipy, truth against the paper's formula at
30 digits (test/reference.py).
"""

import numpy
import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.motion.ticks import MODEL_TIME_LIMIT_NS
from quat_ref_node.core.scoring.tracker import (DEFAULT_HORIZON_NS, ErrorTracker,
                                                JUMP_CONFIRMATIONS, REJECTIONS, summary_lines)
from quat_ref_node.core.scoring.truth import truth_from_model
from reference import ThreeFrequencyReference, tick_time
from scipy.spatial.transform import Rotation

S = 1_000_000_000  # ns
MS = 1_000_000
IDENTITY = [1.0, 0.0, 0.0, 0.0]
#: One estimate stamped sec = 2**31 - 1 (2038), the largest a ROS 2 stamp holds.
FAR = (2**31 - 1) * S
T0 = 5 * S


def identity_truth(stamps_ns):
    """Return the identity at every stamp (the order rules do not depend on the truth)."""
    return numpy.tile(IDENTITY, (len(stamps_ns), 1))


def feed(tracker, stamps, one_by_one=True):
    """Add identity estimates at ``stamps``; return the accepted stamps."""
    batches = [[stamp] for stamp in stamps] if one_by_one else [stamps]
    return [stamp for batch in batches
            for stamp in tracker.add(batch, [IDENTITY] * len(batch)).stamps_ns.tolist()]


def nonzero(tracker):
    """Return the nonzero rejection counts."""
    return {reason: count for reason, count in tracker.rejected.items() if count}


@pytest.mark.parametrize('one_by_one', [True, False])
def test_a_duplicate_stamp_is_rejected_not_counted_twice(one_by_one):
    """An estimate with the stamp of the last accepted one is 'duplicate'; the count is right."""
    tracker = ErrorTracker(identity_truth, T0)
    stamps = [T0 + 10 * MS, T0 + 20 * MS, T0 + 20 * MS, T0 + 30 * MS, T0 + 30 * MS,
              T0 + 30 * MS, T0 + 20 * MS]
    accepted = feed(tracker, stamps, one_by_one)
    assert accepted == [T0 + 10 * MS, T0 + 20 * MS, T0 + 30 * MS]
    assert nonzero(tracker) == {'duplicate': 3, 'backwards': 1}
    assert tracker.statistics.count == 3
    assert 'duplicate' in REJECTIONS and 'beyond_horizon' in REJECTIONS


@pytest.mark.parametrize('one_by_one', [True, False])
def test_one_stamp_far_ahead_does_not_poison_the_later_ones(one_by_one):
    """A stamp at sec = 2**31 - 1 among good ones: rejected by reason, every later one used."""
    tracker = ErrorTracker(identity_truth, T0)
    good = [T0 + n * 10 * MS for n in range(1, 101)]
    stamps = good[:50] + [FAR] + good[50:]
    assert feed(tracker, stamps, one_by_one) == good
    assert nonzero(tracker) == {'beyond_horizon': 1}


def test_a_first_stamp_far_ahead_does_not_poison_the_later_ones():
    """The first estimate is measured from t0: one far ahead is rejected, the stream is used."""
    tracker = ErrorTracker(identity_truth, T0)
    good = [T0 + n * 10 * MS for n in range(1, 11)]
    assert feed(tracker, [FAR] + good) == good
    assert nonzero(tracker) == {'beyond_horizon': 1}


def test_a_real_jump_is_followed_after_a_few_estimates():
    """A stream that starts (or resumes) beyond the horizon is taken at its 3rd estimate."""
    tracker = ErrorTracker(identity_truth, T0)
    late = [T0 + 3600 * S + n * 10 * MS for n in range(10)]  # a monitor started 1 h late
    assert JUMP_CONFIRMATIONS == 3
    assert feed(tracker, late) == late[2:]
    resumed = [late[-1] + 2 * DEFAULT_HORIZON_NS + n * 10 * MS for n in range(5)]
    assert feed(tracker, resumed) == resumed[2:]
    assert nonzero(tracker) == {'beyond_horizon': 4}


def test_scattered_bad_stamps_never_confirm_a_jump():
    """Bad stamps ahead that do not continue each other (or are interleaved) stay rejected."""
    tracker = ErrorTracker(identity_truth, T0)
    stamps, expected = [], []
    for n in range(1, 31):
        good = T0 + n * 10 * MS
        stamps.append(good)
        expected.append(good)
        stamps.append(FAR + n * MS)  # a second, bad time base, interleaved with the good one
    far_apart = [FAR - n * 10 * DEFAULT_HORIZON_NS for n in range(5)]
    assert feed(tracker, stamps + far_apart) == expected
    assert nonzero(tracker) == {'beyond_horizon': 35}


def test_an_accepted_stamp_inside_the_horizon_costs_at_most_the_horizon():
    """A bad stamp 5 s ahead (horizon 10 s) is taken; only estimates before it are lost."""
    tracker = ErrorTracker(identity_truth, T0, horizon_ns=10 * S)
    good = [T0 + n * 100 * MS for n in range(1, 101)]  # up to T0 + 10 s
    bad = good[9] + 5 * S + 50 * MS
    accepted = feed(tracker, good[:10] + [bad] + good[10:])
    assert accepted == good[:10] + [bad] + good[60:]
    assert nonzero(tracker) == {'backwards': 50}


@pytest.mark.parametrize('horizon', [0, -1, True, 1.5, MODEL_TIME_LIMIT_NS + 1, None])
def test_a_bad_horizon_is_refused(horizon):
    """The horizon is an integer number of ns in [1, 2**62]."""
    with pytest.raises(ParameterError) as raised:
        ErrorTracker(identity_truth, T0, horizon_ns=horizon)
    assert raised.value.name == 'horizon_ns' and '4611686018427387904' in str(raised.value)


def test_stamps_beyond_the_model_time_limit_have_no_truth():
    """Truth is exact below t0 + 2**62 ns, and absent (never garbage, never a crash) beyond."""
    parameters = {'k1': 0.3, 'k2': -0.2, 'k3': 0.5}
    t0 = 1_700_000_000_000_000_000
    description = ModelDescription('three_frequency', parameters, dt_ns=10 * MS, t0_ns=t0)
    tracker = ErrorTracker(truth_from_model(description), t0, horizon_ns=MODEL_TIME_LIMIT_NS)
    last = t0 + MODEL_TIME_LIMIT_NS - 1
    stamps = [last, last + 1, last + 1000, numpy.iinfo(numpy.int64).max]
    truth = truth_from_model(description)(numpy.array(stamps, dtype=numpy.int64))
    reference = ThreeFrequencyReference(**parameters).quaternion(tick_time(last - t0, 1))
    numpy.testing.assert_allclose(truth[0], [float(x) for x in reference], rtol=0, atol=1e-15)
    assert numpy.isnan(truth[1:]).all()
    accepted = tracker.add(stamps, truth[[0, 0, 0, 0]])
    assert accepted.stamps_ns.tolist() == [last] and accepted.angles.tolist() == [0.0]
    assert nonzero(tracker) == {'no_truth': 3}


def test_huge_quaternions_give_the_right_error():
    """Components near 1e300 (their squares overflow) give scipy's error, not 0 or NaN."""
    rng = numpy.random.default_rng(5)
    truth = Rotation.random(6, random_state=rng)
    estimate = Rotation.random(6, random_state=rng)
    truth_wxyz = numpy.roll(truth.as_quat(), 1, axis=1)
    scales = numpy.array([1.0, 1e160, 1e300, 1.7e308, 3e-300, 1e-9])[:, None]

    def truth_function(stamps_ns):
        return truth_wxyz[(numpy.asarray(stamps_ns) - T0) // MS - 1]
    tracker = ErrorTracker(truth_function, T0)
    stamps = [T0 + n * MS for n in range(1, 7)]
    samples = tracker.add(stamps, numpy.roll(estimate.as_quat(), 1, axis=1) * scales)
    expected = (truth.inv() * estimate).as_rotvec()
    # 3e-300 and 1e-9 are below the norm accepted (1e-6); the others are exact.
    assert samples.stamps_ns.tolist() == stamps[:4]
    numpy.testing.assert_allclose(samples.vectors, expected[:4], rtol=0, atol=1e-14)
    assert nonzero(tracker) == {'zero_norm': 2}


def test_an_estimate_equal_to_the_truth_still_gives_exactly_zero():
    """Ordinary estimates are used as they came: the truth itself has zero error, bit for bit."""
    description = ModelDescription('three_frequency', {'k1': 0.3, 'k2': -0.2, 'k3': 0.5},
                                   dt_ns=10 * MS, t0_ns=T0)
    truth = truth_from_model(description)
    stamps = numpy.array([T0 + n * 10 * MS for n in range(1, 501)], dtype=numpy.int64)
    tracker = ErrorTracker(truth, T0)
    assert tracker.add(stamps, truth(stamps)).angles.max() == 0.0


def test_summary_reports_the_horizon_and_losses_when_known():
    """The summary carries horizon_ns; the text line names losses only when there are some."""
    tracker = ErrorTracker(identity_truth, T0, horizon_ns=7 * S)
    feed(tracker, [T0 + MS, T0 + MS])
    summary = tracker.summary()
    assert summary['horizon_ns'] == 7 * S
    assert summary_lines(summary)[0] == 'samples: 1 used, 1 rejected (1 duplicate)'
    assert summary_lines({**summary, 'lost': 12})[0].endswith(', 12 lost')
    assert summary_lines({**summary, 'lost': 0})[0].endswith('(1 duplicate)')


def test_messages_never_decoded_are_counted_like_every_rejection():
    """The damaged bag's undecodable and missing are REJECTIONS keys, counted by reject()."""
    tracker = ErrorTracker(identity_truth, T0)
    feed(tracker, [T0 + MS])
    tracker.reject('undecodable')
    tracker.reject('missing', 2)
    summary = tracker.summary()
    assert list(summary['rejected']) == list(REJECTIONS)
    assert summary['rejected_total'] == 3 and summary['count'] == 1
    assert summary_lines(summary)[0] == 'samples: 1 used, 3 rejected (1 undecodable, 2 missing)'
    with pytest.raises(KeyError):  # a misspelt reason is an error, never a new key
        tracker.reject('undecoded')
    assert list(tracker.rejected) == list(REJECTIONS)
