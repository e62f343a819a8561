"""The counter-based generator of the IMU errors: pinned values, layout, distribution."""

import itertools

import numpy
from quat_ref_node.core.imu.draws import (normals, normals_from_words, raw_words, SENSOR_CODES,
                                          stream_number, TERM_CODES, tick_normals)
from scipy import stats
from statistics_bounds import check_confidence, correlation_bound

SEED = 10
#: Words 15, 16, 17 (tick 5 of a 3-word stream) of the gyro white-noise stream, seed 10.
KNOWN_WORDS = [1091442296961880661, 6967377865680156295, 17057224466296299547]
KNOWN_NORMALS = [-1.5618029741494532, -0.3115209460903984, 1.4372322307122636]
#: Tick 7 of the third accelerometer Gauss-Markov stream (6 words), largest seed.
KNOWN_MARKOV_WORDS = [11348802669186564353, 6521797857776863782, 17080242235888985339,
                      1644284424179356491, 17442263428324565996, 16072458641712053203]
KNOWN_MARKOV_NORMALS = [0.2929500273388937, -0.37576078939174723, 1.446074075614536,
                        -1.3460894379840942, 1.6031297558067727, 1.1325089058135738]


def test_known_answer_vector():
    """Raw words and normals for fixed seeds, streams and ticks stay what they were."""
    white = stream_number('gyro', 'white_noise')
    assert white == 1 << 32 | 1 << 16
    assert raw_words(SEED, white, 15, 3).tolist() == KNOWN_WORDS
    assert tick_normals(SEED, white, 5, 1, 3)[0].tolist() == KNOWN_NORMALS
    markov = stream_number('accel', 'markov', 2)
    assert markov == 2 << 32 | 3 << 16 | 2
    assert raw_words(2**63 - 1, markov, 42, 6).tolist() == KNOWN_MARKOV_WORDS
    assert tick_normals(2**63 - 1, markov, 7, 1, 6)[0].tolist() == KNOWN_MARKOV_NORMALS


def test_known_normals_are_the_inverse_cdf_of_the_words():
    """Each pinned normal is the normal quantile of its word's top 52 bits (plausible values)."""
    for word, normal in zip(KNOWN_WORDS + KNOWN_MARKOV_WORDS,
                            KNOWN_NORMALS + KNOWN_MARKOV_NORMALS):
        uniform = ((word >> 12) + 0.5) / 2**52
        assert abs(stats.norm.cdf(normal) - uniform) < 1e-14
        assert abs(normal) < 4.0


def test_words_at_any_position_are_the_streams_words():
    """Starting anywhere (counter and skip) gives the same words as reading from word 0."""
    stream = stream_number('gyro', 'bias_instability', 3)
    key = numpy.array([SEED, stream], dtype=numpy.uint64)
    everything = numpy.random.Philox(key=key, counter=0).random_raw(200)
    for first, count in [(0, 200), (1, 7), (3, 50), (4, 4), (61, 139), (199, 1)]:
        assert numpy.array_equal(raw_words(SEED, stream, first, count),
                                 everything[first:first + count])
    ticks = tick_normals(SEED, stream, 0, 33, 6)
    assert numpy.array_equal(ticks.ravel(), normals_from_words(everything[:198]))
    assert numpy.array_equal(tick_normals(SEED, stream, 11, 5, 6), ticks[11:16])


def test_extreme_words_give_finite_symmetric_normals():
    """Words 0 and 2**64 - 1 map inside (0, 1): finite normals of opposite sign."""
    extremes = normals_from_words(numpy.array([0, 2**64 - 1], dtype=numpy.uint64))
    assert numpy.all(numpy.isfinite(extremes))
    assert -8.3 < extremes[0] < -8.0 and extremes[1] == -extremes[0]


def test_streams_are_distinct_and_their_normals_standard(seed_offset):
    """Every (sensor, term, index) has its own stream; draws are N(0, 1) and uncorrelated."""
    numbers = [stream_number(sensor, term, index) for sensor, term, index
               in itertools.product(SENSOR_CODES, TERM_CODES, range(4))]
    assert len(set(numbers)) == len(numbers)
    seed = SEED + seed_offset
    a = normals(seed, numbers[0], 0, 100_000)
    b = normals(seed, numbers[1], 0, 100_000)
    confidence = check_confidence(3)
    assert stats.kstest(a, 'norm').pvalue > 1 - confidence
    assert stats.kstest(b, 'norm').pvalue > 1 - confidence
    # Correlation of independent samples: standard error 1 / sqrt(n) = 0.003.
    assert abs(numpy.corrcoef(a, b)[0, 1]) < correlation_bound(len(a), confidence)
    assert not numpy.array_equal(normals(seed + 1, numbers[0], 0, 10), a[:10])
