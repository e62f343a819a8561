"""
Counter-based random draws of the IMU error model, keyed by (seed, stream, tick).

Every draw is a pure function of the seed, a stream number and a position in that stream, so a
tick's draws do not depend on the block that computes it, and any tick can be regenerated.

Layout (:data:`GENERATOR_LAYOUT_VERSION` 1):

- A stream is numpy's Philox4x64-10 bit generator with the 128-bit key ``(seed, stream)``.
  Word ``k`` of the stream is element ``k`` of ``Philox(key=[seed, stream],
  counter=0).random_raw(k + 1)``; it is reached directly by setting the counter to ``k // 4``
  and skipping ``k % 4`` words (Philox produces 4 words per counter value).
- A word ``w`` becomes the uniform ``u = ((w >> 12) + 1/2) 2**-52`` in (0, 1) (never 0 or 1)
  and the normal ``z = ndtri(u)`` (inverse normal CDF, :func:`scipy.special.ndtri`), so the
  normals are as reproducible as the words, unlike ``Generator.standard_normal``, whose
  algorithm numpy may change between versions.
- A per-tick stream gives tick ``n`` the words ``n W ... n W + W - 1``: ``W = 3`` (one normal
  per axis) or ``W = 6`` (``z1`` for x, y, z then ``z2`` for x, y, z). Ticks start at 1, so
  tick 0's words hold a process's initial state.
- A calibration stream (constants drawn once) uses its words ``0 ... k-1``.
- Stream numbers: ``sensor << 32 | term << 16 | index`` with the codes of :data:`SENSOR_CODES`
  and :data:`TERM_CODES`; ``index`` numbers the processes of one term (a Gauss-Markov list,
  the decades of bias instability). One stream per purpose, term and sensor, so enabling one
  term never changes another term's draws. The magnetometer (sensor 3) and its soft-iron and
  hard-iron terms (9, 10) only added streams: every gyro and accelerometer draw is unchanged.
  So did the sensor's clock (sensor 4, :mod:`.clock`) with its sampling jitter and frequency
  drift (terms 11, 12), whose streams are indexed by sample rather than tick, the driver's
  delivery (sensor 5, :mod:`.delivery`) with its drops and duplicates (terms 13, 14), uniforms
  indexed by sample, and the driver's arrival latency (term 15, :mod:`.stamps`: one uniform
  per sample, word ``n``). The sensor's faults (sensor 6, :mod:`.faults`) added their drawn
  onsets and spike signs (terms 16, 17: one uniform per sample, word ``n``; ``index`` the
  fault's position in its list). The white noise through a front end (term 18,
  :mod:`.band_limited_noise`) added its streams, indexed by internal step: index 0 the steps,
  index 1 the stationary start; the white noise without a front end keeps term 1.
"""

from typing import Dict

import numpy
from numpy.typing import NDArray
from scipy.special import ndtri

from ..errors import ParameterError, require_int

#: Version of the mapping from (seed, stream, tick) to draws; published with every model.
GENERATOR_LAYOUT_VERSION = 1
#: Largest seed: seeds are unsigned 63-bit integers (they fit a signed int64 parameter).
#: Stream number fields, per sensor.
SENSOR_CODES: Dict[str, int] = {'gyro': 1, 'accel': 2, 'mag': 3, 'clock': 4, 'delivery': 5,
                                'faults': 6}
#: Stream number fields, per random term.
TERM_CODES: Dict[str, int] = {
    'white_noise': 1,
    'random_walk': 2,
    'markov': 3,
    'bias_instability': 4,
    'turn_on_bias': 5,
    'scale_factor': 6,
    'misalignment': 7,
    'g_sensitivity': 8,
    'soft_iron': 9,
    'hard_iron': 10,
    'sampling_jitter': 11,
    'frequency_drift': 12,
    'drop': 13,
    'duplicate': 14,
    'arrival_latency': 15,
    'fault_onset': 16,
    'fault_sign': 17,
    'band_limited_noise': 18,
}
#: Largest process index within one term's streams.
MAX_STREAM_INDEX = 2**16 - 1
#: Words per Philox counter value.
WORDS_PER_COUNTER = 4
#: Bits of a word dropped to make a uniform: 52 remain, so ``(k + 1/2) 2**-52`` is exact.
_DROPPED_BITS = numpy.uint64(12)


def stream_number(sensor: str, term: str, index: int = 0) -> int:
    """
    Return the stream number of one term (and process) of one sensor.

    :param sensor: ``'gyro'``, ``'accel'`` or ``'mag'``.
    :param term: a key of :data:`TERM_CODES`.
    :param index: the process index within the term.
    :raises ParameterError: for an unknown sensor or term, or an index out of range.
    """
    if sensor not in SENSOR_CODES:
        raise ParameterError('sensor', sensor, 'one of ' + ', '.join(SENSOR_CODES))
    if term not in TERM_CODES:
        raise ParameterError('random term', term, 'one of ' + ', '.join(TERM_CODES))
    index = require_int('stream index', index, 0, MAX_STREAM_INDEX)
    return SENSOR_CODES[sensor] << 32 | TERM_CODES[term] << 16 | index


def raw_words(seed: int, stream: int, first_word: int, count: int) -> NDArray[numpy.uint64]:
    """
    Return words ``first_word ... first_word + count - 1`` of stream ``(seed, stream)``.

    :param seed: the seed, an integer in [0, 2**63 - 1].
    :param stream: the stream number (see :func:`stream_number`).
    :param first_word: the position of the first word in the stream.
    :param count: the number of words.
    """
    counter, skip = divmod(first_word, WORDS_PER_COUNTER)
    key = numpy.array([seed, stream], dtype=numpy.uint64)
    bits = numpy.random.Philox(key=key, counter=counter)
    return bits.random_raw(skip + count)[skip:]


def uniforms_from_words(words: NDArray[numpy.uint64]) -> NDArray[numpy.float64]:
    """
    Return uniforms in (0, 1), one per word: ``((w >> 12) + 1/2) 2**-52``, never 0 or 1.

    :param words: raw 64-bit words.
    """
    uniform = (words >> _DROPPED_BITS).astype(numpy.float64)
    uniform *= 2.0**-52
    uniform += 2.0**-53  # exact: (2k + 1) 2**-53 has 53 significant bits at most
    return uniform


def normals_from_words(words: NDArray[numpy.uint64]) -> NDArray[numpy.float64]:
    """
    Return standard normals, one per word, by the inverse CDF of their uniforms.

    :param words: raw 64-bit words.
    """
    uniform = uniforms_from_words(words)
    return ndtri(uniform, out=uniform)


def normals(seed: int, stream: int, first_word: int, count: int) -> NDArray[numpy.float64]:
    """
    Return the normals of words ``first_word ...`` of a stream, shape (count,).

    :param seed: the seed.
    :param stream: the stream number.
    :param first_word: the position of the first word.
    :param count: the number of normals.
    """
    return normals_from_words(raw_words(seed, stream, first_word, count))


def uniforms(seed: int, stream: int, first_word: int, count: int) -> NDArray[numpy.float64]:
    """
    Return the uniforms of words ``first_word ...`` of a stream, shape (count,).

    :param seed: the seed.
    :param stream: the stream number.
    :param first_word: the position of the first word.
    :param count: the number of uniforms.
    """
    return uniforms_from_words(raw_words(seed, stream, first_word, count))


def tick_normals(seed: int, stream: int, first_tick: int, count: int,
                 per_tick: int) -> NDArray[numpy.float64]:
    """
    Return the normals of ticks ``first_tick ... first_tick + count - 1``, shape (count, W).

    :param seed: the seed.
    :param stream: the stream number.
    :param first_tick: the first tick index (0 holds initial states).
    :param count: the number of ticks.
    :param per_tick: the words each tick owns, ``W``.
    """
    values = normals(seed, stream, first_tick * per_tick, count * per_tick)
    return values.reshape(count, per_tick)
