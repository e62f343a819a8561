"""
The sensor's faults against an independent computation: each sample, each fault, in Python.

The drawn onsets and spike signs are regenerated here from the documented layout of their
streams, and every fault is run sample by sample in plain Python over lists; the onset counts
are checked against the configured rate (normal scores of sums of Bernoulli draws, one family
at the false-alarm rate of statistics_bounds.py, with its base seed + ``seed_offset``).
"""

import json
import math
import subprocess
import sys

import numpy
import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.imu.clock import SensorClock
from quat_ref_node.core.imu.faults import (
    axis_bit, BIAS_STEP, DEAD_NAN, DEAD_ZERO, Faults, FaultSpec, KIND_BITS, parse_fault,
    parse_faults, SATURATION, SPIKE, STUCK)
from statistics_bounds import check_confidence, normal_quantile

DT_NS = 10_000_000
MS = 1_000_000


def clock_intervals(count: int, seed: int = 4):
    """
    Return tau_1 ... tau_count and the intervals' lengths of a jittery, fast sensor clock.

    :param count: the number of samples.
    :param seed: the clock's seed.
    """
    clock = SensorClock(DT_NS, offset_ns=1_234, frequency_error_ppm=250.0, jitter_ns=50_000.0,
                        seed=seed)
    starts, ends, _ = clock.intervals(1, count, clock.initial_state())
    return ends, ends - starts


def measurements(count: int, seed: int = 8):
    """
    Return made-up measured rates and specific forces, (count, 3) each.

    :param count: the number of samples.
    :param seed: the generator's seed.
    """
    random = numpy.random.default_rng(seed)
    return random.normal(0.0, 0.5, (count, 3)), random.normal([0, 0, 9.8], 2.0, (count, 3))


def stream_uniforms(seed: int, term: int, index: int, count: int) -> list:
    """
    Return the uniforms of words 0 ... count-1 of a fault's stream, from the layout.

    Philox4x64-10 keyed by (seed, 6 << 32 | term << 16 | index), sample n owning word n, the
    word w mapped to ((w >> 12) + 1/2) 2**-52.

    :param seed: the faults' seed.
    :param term: 16 (onset) or 17 (spike sign).
    :param index: the fault's position in its list.
    :param count: the number of words.
    """
    key = numpy.array([seed, 6 << 32 | term << 16 | index], dtype=numpy.uint64)
    return [((int(word) >> 12) + 0.5) / 2**52
            for word in numpy.random.Philox(key=key).random_raw(count)]


def expected(faults: Faults, ends, lengths, rates, force):
    """
    Return the faulted rates and forces and the kinds and axes masks, sample by sample.

    Each fault in the order listed, over plain lists: the window rule, the drawn onsets
    ``u_n < 1 - exp(-rate length_n)`` and episodes ``[tau_n, tau_n + duration)``, the stuck
    value the input of the sample before the window (sample 1: its own).

    :param faults: the faults.
    :param ends: tau_1 ... tau_N.
    :param lengths: the intervals' lengths.
    :param rates: the measured rates.
    :param force: the measured forces.
    """
    count = len(ends)
    values = {'gyro': rates.tolist(), 'accel': force.tolist()}
    kinds, axes = [0] * count, [0] * count
    for index, fault in enumerate(faults.faults):
        onset_u = stream_uniforms(faults.seed, 16, index, count + 1)
        sign_u = stream_uniforms(faults.seed, 17, index, count + 1)
        column = 'xyz'.index(fault.axis)
        rows = values[fault.sensor]
        until = held = previous = last_end = None
        for i in range(count):
            n, tau, x = i + 1, int(ends[i]), rows[i][column]
            if fault.start_ns is not None and fault.kind == 'spike':
                active = tau >= fault.start_ns and (last_end is None
                                                    or last_end < fault.start_ns)
            elif fault.start_ns is not None:
                active = tau >= fault.start_ns and (
                    fault.duration_ns == 0 or tau < fault.start_ns + fault.duration_ns)
            else:
                onset = onset_u[n] < 1.0 - math.exp(-fault.rate * int(lengths[i]) * 1e-9)
                if fault.kind == 'spike':
                    active = onset
                else:
                    if onset:
                        until = tau + fault.duration_ns
                    active = until is not None and tau < until
            if active:
                if fault.kind == 'stuck':
                    if held is None:
                        held = x if previous is None else previous
                    rows[i][column] = held
                elif fault.kind == 'bias_step':
                    rows[i][column] = x + fault.value
                elif fault.kind == 'saturation':
                    rows[i][column] = x if math.isnan(x) else min(max(x, -fault.value),
                                                                  fault.value)
                elif fault.kind == 'dead_zero':
                    rows[i][column] = 0.0
                elif fault.kind == 'dead_nan':
                    rows[i][column] = math.nan
                else:
                    rows[i][column] = x + (fault.value if sign_u[n] < 0.5 else -fault.value)
                kinds[i] |= {'stuck': 1, 'bias_step': 2, 'saturation': 4, 'dead_zero': 8,
                             'dead_nan': 16, 'spike': 32}[fault.kind]
                axes[i] |= 1 << (3 * ('gyro', 'accel').index(fault.sensor) + column)
            else:
                held = None
            previous, last_end = x, tau
    return numpy.array(values['gyro']), numpy.array(values['accel']), kinds, axes


def applied(faults: Faults, ends, lengths, rates, force, block_sizes=None):
    """
    Return the blocks' rates, forces, kinds and axes joined, and the state after each block.

    :param faults: the faults.
    :param ends: tau_1 ... tau_N.
    :param lengths: the intervals' lengths.
    :param rates: the measured rates.
    :param force: the measured forces.
    :param block_sizes: sizes summing to N (zeros allowed), or None for one block.
    """
    state = faults.initial_state()
    parts, states = [], []
    first = 1
    for size in block_sizes or [ends.size]:
        part = slice(first - 1, first - 1 + size)
        block, state = faults.apply(first, ends[part], lengths[part], rates[part], force[part],
                                    state)
        assert block.first == first and block.count == size
        assert block.kinds.dtype == block.axes.dtype == numpy.uint8
        parts.append((block.rates, block.force, block.kinds, block.axes))
        states.append(state)
        first += size
    return [numpy.concatenate(arrays) for arrays in zip(*parts)], states


def same(found, wanted) -> bool:
    """Return whether two arrays hold the same values, NaN where the other has NaN."""
    return numpy.array_equal(found, wanted, equal_nan=True)


def states_equal(first, second) -> bool:
    """Return whether two states are equal, a NaN held value equal to a NaN."""
    return repr(first) == repr(second)


def test_the_ideal_returns_the_very_same_arrays():
    """No fault: the input arrays themselves, masks of zeros; untouched sensors likewise."""
    ends, lengths = clock_intervals(300)
    rates, force = measurements(300)
    for faults in (Faults(), Faults(seed=5)):
        assert faults.ideal
        state = faults.initial_state()
        for first, size in ((1, 100), (101, 0), (101, 200)):
            part = slice(first - 1, first - 1 + size)
            rates_part, force_part = rates[part], force[part]
            block, state = faults.apply(first, ends[part], lengths[part], rates_part,
                                        force_part, state)
            assert block.rates is rates_part and block.force is force_part
            assert not block.kinds.any() and not block.axes.any() and block.count == size
        assert state.next_sample == 301 and state.last_end_ns == int(ends[-1])
    rates_part = rates[:50]
    block, _ = Faults().apply(1, ends[:50], lengths[:50], rates_part, None,
                              Faults().initial_state())
    assert block.rates is rates_part and block.force is None
    gyro_only = Faults((FaultSpec('dead_zero', 'gyro', 'y', start_ns=0),))
    force_part = force[:50]
    block, _ = gyro_only.apply(1, ends[:50], lengths[:50], rates_part, force_part,
                               gyro_only.initial_state())
    assert block.force is force_part and block.rates is not rates_part
    assert not gyro_only.ideal


def test_each_scheduled_kind_by_hand():
    """Each kind on the tick grid, its window [start, start + duration) of the true instants."""
    count = 10
    ends = DT_NS * numpy.arange(1, count + 1, dtype=numpy.int64)
    lengths = numpy.full(count, DT_NS, dtype=numpy.int64)
    rates = numpy.zeros((count, 3))
    rates[:, 1] = numpy.arange(1.0, count + 1)  # sample n reads n on y
    force = -rates
    window = [False] * 3 + [True] * 4 + [False] * 3  # samples 4 ... 7: [40, 80) ms
    cases = {
        'stuck': [1, 2, 3, 3, 3, 3, 3, 8, 9, 10],
        'bias_step': [1, 2, 3, 8.25, 9.25, 10.25, 11.25, 8, 9, 10],
        'saturation': [1, 2, 3, 4, 4.25, 4.25, 4.25, 8, 9, 10],
        'dead_zero': [1, 2, 3, 0, 0, 0, 0, 8, 9, 10],
        'dead_nan': [1, 2, 3, math.nan, math.nan, math.nan, math.nan, 8, 9, 10],
    }
    for kind, wanted in cases.items():
        for sensor, data, sign in (('gyro', rates, 1), ('accel', force, -1)):
            # the accelerometer's readings are the gyro's negated, and so is its bias
            value = {'bias_step': sign * 4.25, 'saturation': 4.25}.get(kind, 0.0)
            faults = Faults((FaultSpec(kind, sensor, 'y', start_ns=40 * MS, duration_ns=40 * MS,
                                       value=value),))
            (found_rates, found_force, kinds, axes), _ = applied(faults, ends, lengths, rates,
                                                                 force, [2, 3, 1, 4])
            found = found_rates if sensor == 'gyro' else found_force
            other = force if sensor == 'gyro' else rates
            assert same(found[:, 1], sign * numpy.array(wanted))
            assert same(found[:, [0, 2]], data[:, [0, 2]])
            assert same(found_force if sensor == 'gyro' else found_rates, other)
            assert kinds.tolist() == [KIND_BITS[kind] * w for w in window]
            assert axes.tolist() == [axis_bit(sensor, 'y') * w for w in window]
    (found, _, _, _), _ = applied(Faults((FaultSpec('saturation', 'accel', 'y', start_ns=0,
                                                    value=4.25),)), ends, lengths, rates, force)
    assert same(found, rates)
    (_, clamped, _, _), _ = applied(Faults((FaultSpec('saturation', 'accel', 'y', start_ns=0,
                                                      value=4.25),)), ends, lengths, rates,
                                    force)
    assert clamped[:, 1].tolist() == [-1, -2, -3, -4] + [-4.25] * 6


def test_windows_from_sample_one_to_the_end_and_spikes_by_hand():
    """A stuck window from sample 1 holds sample 1; duration 0 lasts; a spike fires once."""
    count = 6
    ends = DT_NS * numpy.arange(1, count + 1, dtype=numpy.int64)
    lengths = numpy.full(count, DT_NS, dtype=numpy.int64)
    rates = numpy.outer(numpy.arange(1.0, count + 1), [1.0, 10.0, 100.0])
    faults = Faults((FaultSpec('stuck', 'gyro', 'x', start_ns=0, duration_ns=25 * MS),
                     FaultSpec('bias_step', 'gyro', 'z', start_ns=35 * MS, value=-0.5),
                     FaultSpec('spike', 'gyro', 'y', start_ns=35 * MS, value=3.0),
                     FaultSpec('stuck', 'gyro', 'x', start_ns=50 * MS)), seed=12)
    for sizes in ([count], [1] * count, [3, 3]):
        (found, _, kinds, _), states = applied(faults, ends, lengths, rates, rates, sizes)
        assert found[:, 0].tolist() == [1, 1, 3, 4, 4, 4]
        assert found[:, 2].tolist() == [100, 200, 300, 399.5, 499.5, 599.5]
        sign = 1.0 if stream_uniforms(12, 17, 2, 5)[4] < 0.5 else -1.0
        assert found[:, 1].tolist() == [10, 20, 30, 40 + 3 * sign, 50, 60]
        assert kinds.tolist() == [STUCK, STUCK, 0, BIAS_STEP | SPIKE, STUCK | BIAS_STEP,
                                  STUCK | BIAS_STEP]
        assert states[-1].tracks[3].held == 4.0 and states[-1].tracks[0].held is None


def mixed_faults(seed: int = 7) -> Faults:
    """Return scheduled and drawn faults of every kind, some on the same axis, in an order."""
    return Faults((
        FaultSpec('spike', 'gyro', 'y', rate=8.0, value=2.0),
        FaultSpec('stuck', 'gyro', 'x', rate=0.7, duration_ns=230 * MS),
        FaultSpec('bias_step', 'gyro', 'x', start_ns=1_500 * MS, duration_ns=4_000 * MS,
                  value=0.125),
        FaultSpec('dead_nan', 'gyro', 'z', rate=0.3, duration_ns=410 * MS),
        FaultSpec('saturation', 'gyro', 'z', start_ns=0, value=0.3),
        FaultSpec('stuck', 'gyro', 'z', start_ns=2_000 * MS, duration_ns=3_000 * MS),
        FaultSpec('dead_zero', 'accel', 'x', rate=0.5, duration_ns=150 * MS),
        FaultSpec('bias_step', 'accel', 'z', rate=0.4, duration_ns=700 * MS, value=-0.75),
        FaultSpec('spike', 'accel', 'y', start_ns=3_333 * MS, value=50.0),
        FaultSpec('stuck', 'accel', 'y', rate=0.0, duration_ns=1),
        FaultSpec('saturation', 'accel', 'z', rate=1.1, duration_ns=90 * MS, value=9.0),
    ), seed)


@pytest.mark.parametrize('jittered', [True, False])
def test_scheduled_and_drawn_faults_match_the_sample_by_sample_computation(jittered):
    """
    Every kind, scheduled and drawn, several on one axis: the values, masks; inputs kept.

    On the tick grid every window's end is some sample's instant: it is outside the window.
    """
    count = 1500
    if jittered:
        ends, lengths = clock_intervals(count)
    else:
        ends = DT_NS * numpy.arange(1, count + 1, dtype=numpy.int64)
        lengths = numpy.full(count, DT_NS, dtype=numpy.int64)
    rates, force = measurements(count)
    rates_copy, force_copy = rates.copy(), force.copy()
    faults = mixed_faults()
    (found_rates, found_force, kinds, axes), _ = applied(faults, ends, lengths, rates, force)
    wanted_rates, wanted_force, wanted_kinds, wanted_axes = expected(faults, ends, lengths,
                                                                     rates, force)
    assert same(found_rates, wanted_rates) and same(found_force, wanted_force)
    assert kinds.tolist() == wanted_kinds and axes.tolist() == wanted_axes
    assert same(rates, rates_copy) and same(force, force_copy)
    for bit in (STUCK, BIAS_STEP, SATURATION, DEAD_ZERO, DEAD_NAN, SPIKE):
        assert (kinds & bit).any()  # every kind happened


def test_any_block_partition_gives_the_same_bits():
    """Random partitions (empty and 1-sample blocks too): the same arrays and final state."""
    count = 3000
    ends, lengths = clock_intervals(count)
    rates, force = measurements(count)
    faults = mixed_faults(seed=31)
    reference, (final,) = applied(faults, ends, lengths, rates, force)
    random = numpy.random.default_rng(22)
    spanned = 0
    for _ in range(4):
        cuts = numpy.sort(random.choice(numpy.arange(0, count + 1), 40))
        sizes = numpy.diff(numpy.concatenate(([0], cuts, [count]))).tolist()
        found, states = applied(faults, ends, lengths, rates, force, sizes)
        assert all(same(a, b) for a, b in zip(found, reference))
        assert states_equal(states[-1], final)
        # drawn episodes that go on into the next block
        spanned += sum(1 for state in states[:-1] for track in state.tracks
                       if state.next_sample <= count and track.until_ns is not None
                       and track.until_ns > ends[state.next_sample - 1])
    assert spanned > 10
    short = [array[:400] for array in (ends, lengths, rates, force)]
    whole, (whole_state,) = applied(faults, *short)
    found, states = applied(faults, *short, [1] * 400)
    assert all(same(a, b) for a, b in zip(found, whole)) and states_equal(states[-1], whole_state)


RATE_CASES = [(0.5, 2.0), (40.0, 0.25)]


def test_drawn_onsets_have_the_configured_rate(seed_offset):
    """
    Drawn spikes over 200 000 jittered samples: their count, and their signs, are as drawn.

    Each sample fires with p_n = 1 - exp(-rate length_n), independently: the count's normal
    score against the sum of p_n, variance the sum of p_n (1 - p_n), per rate (a Poisson count
    of mean rate T when p_n is small); the signs of all the spikes Binomial(1/2). 3 checks.
    """
    count = 200_000
    ends, lengths = clock_intervals(count, seed=61 + seed_offset)
    rates = numpy.zeros((count, 3))
    z_bound = normal_quantile(check_confidence(3))
    positives = spikes = 0
    for case, (rate, amplitude) in enumerate(RATE_CASES):
        faults = Faults((FaultSpec('spike', 'gyro', 'x', rate=rate, value=amplitude),),
                        seed=71 + case + seed_offset)
        block, _ = faults.apply(1, ends, lengths, rates, None, faults.initial_state())
        fired = block.kinds == SPIKE
        chances = -numpy.expm1(-rate * lengths * 1e-9)
        z = (fired.sum() - chances.sum()) / math.sqrt(numpy.sum(chances * (1 - chances)))
        assert abs(z) < z_bound, (rate, z)
        assert numpy.array_equal(numpy.abs(block.rates[:, 0]), amplitude * fired)
        positives += int(numpy.count_nonzero(block.rates[:, 0] > 0))
        spikes += int(fired.sum())
    z = (positives - spikes / 2) / math.sqrt(spikes / 4)
    assert abs(z) < z_bound, (positives, spikes)


def test_the_description_round_trips_through_json_and_regenerates_the_run():
    """description() to JSON and back: equal faults, the same bits."""
    faults = mixed_faults(seed=2**63 - 1)
    data = json.loads(json.dumps(faults.description()))
    rebuilt = Faults.from_description(data)
    assert rebuilt == faults and rebuilt.description() == faults.description()
    ends, lengths = clock_intervals(500)
    rates, force = measurements(500)
    first, _ = applied(faults, ends, lengths, rates, force)
    second, _ = applied(rebuilt, ends, lengths, rates, force)
    assert all(same(a, b) for a, b in zip(first, second))
    assert Faults.from_description(Faults().description()) == Faults()
    for bad, name in (({'seed': 1}, 'faults description'),
                      ({'seed': 1, 'faults': {}}, 'faults'),
                      ({'seed': 1, 'faults': [{'kind': 'stuck', 'colour': 'red'}]}, 'faults[0]'),
                      ({'seed': -1, 'faults': []}, 'seed')):
        with pytest.raises(ParameterError, match=rf"^parameter '{re_escape(name)}' = "):
            Faults.from_description(bad)


def re_escape(text: str) -> str:
    """Return ``text`` with the regular expression's brackets escaped."""
    return text.replace('[', r'\[').replace(']', r'\]')


def test_parameter_strings_give_their_faults():
    """The examples of the grammar, seconds to ns exactly (halves up), in order."""
    assert parse_fault('stuck gyro.x at 10.0 for 5.0') == FaultSpec(
        'stuck', 'gyro', 'x', start_ns=10 * 10**9, duration_ns=5 * 10**9)
    assert parse_fault('bias_step accel.z at 20 for 0 value 0.1') == FaultSpec(
        'bias_step', 'accel', 'z', start_ns=20 * 10**9, value=0.1)
    assert parse_fault('bias_step accel.z at 20 for inf value 0.1').duration_ns == 0
    assert parse_fault('spike gyro.y rate 0.5 value 2.0') == FaultSpec(
        'spike', 'gyro', 'y', rate=0.5, value=2.0)
    assert parse_fault('  dead_nan   gyro.z rate 0.01 for 0.2 ') == FaultSpec(
        'dead_nan', 'gyro', 'z', rate=0.01, duration_ns=200 * MS)
    assert parse_fault('dead_zero accel.y at 0.0000000015 for 1.0000000005') == FaultSpec(
        'dead_zero', 'accel', 'y', start_ns=2, duration_ns=1_000_000_001)
    assert parse_fault('saturation gyro.x at 1e1 value 3').start_ns == 10**10
    faults = parse_faults(['spike gyro.y rate 0.5 value 2.0', 'stuck accel.x at 1'], seed=9)
    assert faults == Faults((FaultSpec('spike', 'gyro', 'y', rate=0.5, value=2.0),
                             FaultSpec('stuck', 'accel', 'x', start_ns=10**9)), 9)


@pytest.mark.parametrize('text, why', [
    ('stuck gyro.x', r"KIND SENSOR.AXIS then 'at' or 'rate' and a number"),
    ('stuck gyro.x when 10', r"KIND SENSOR.AXIS then 'at' or 'rate' and a number"),
    ('jammed gyro.x at 10', 'kind: one of stuck, bias_step, saturation, dead_zero, dead_nan, '
                            'spike'),
    ('stuck mag.x at 10', 'sensor: one of gyro, accel'),
    ('stuck gyro.w at 10', 'axis: one of x, y, z'),
    ('stuck gyro at 10', 'axis: one of x, y, z'),
    ('stuck gyro.x at -1', r'numbers, seconds in \[0, 4.6e9\] after at and for'),
    ('stuck gyro.x at 1e10', r'numbers, seconds in \[0, 4.6e9\] after at and for'),
    ('stuck gyro.x at nan', r'numbers, seconds in \[0, 4.6e9\] after at and for'),
    ('stuck gyro.x at inf', r'numbers, seconds in \[0, 4.6e9\] after at and for'),
    ('stuck gyro.x at 1 for -2', r'numbers, seconds in \[0, 4.6e9\] after at and for'),
    ('stuck gyro.x at 1 for soon', r'numbers, seconds in \[0, 4.6e9\] after at and for'),
    ('spike gyro.x rate 1e7 value 1', r'rate: a finite real number in \[0.0, 1000000.0\] '
                                      'events/s'),
    ('spike gyro.x rate -0.1 value 1', r'rate: a finite real number in \[0.0, 1000000.0\]'),
    ('spike gyro.x rate nan value 1', r'rate: a finite real number in \[0.0, 1000000.0\]'),
    ('spike gyro.x rate 1 value inf', r'value: a finite real number in \[0.0, 1000000.0\]'),
    ('spike gyro.x rate 1 value -2', r'value: a finite real number in \[0.0, 1000000.0\]'),
    ('spike gyro.x rate 1', 'a value for spike'),
    ('spike gyro.x at 1 for 2 value 1', r'duration_ns: an integer in \[0, 0\] ns \(a spike is '
                                        r'one sample\)'),
    ('saturation gyro.x at 1 value -1', r'value: a finite real number in \[0.0, 1000000.0\]'),
    ('bias_step gyro.x at 1 value 2e6', r'value: a finite real number in \[-1000000.0, '
                                        r'1000000.0\]'),
    ('stuck gyro.x at 1 value 2', 'no value for stuck'),
    ('dead_zero gyro.x rate 1', r'duration_ns: an integer in \[1, 4611686018427387904\] ns '
                                r'\(each drawn episode\)'),
    ('dead_zero gyro.x rate 1 for 0', r'duration_ns: an integer in \[1, '),
    ('stuck gyro.x at 1 for 2 for 3', "'for' and 'value', each once and in that order"),
    ('bias_step gyro.x at 1 value 2 for 3', "'for' and 'value', each once and in that order"),
    ('stuck gyro.x at 1 for', "'for' and 'value', each once and in that order"),
])
def test_bad_parameter_strings_are_refused_by_name_and_range(text, why):
    """One line naming the parameter, quoting the string, saying why and the grammar."""
    with pytest.raises(ParameterError, match=rf"^parameter 'faults.schedule\[2\]' = "
                       rf'{re_escape(repr(text))} is invalid; expected .*{why}.*; a fault is '
                       r"'KIND SENSOR.AXIS \(at START_S \| rate PER_S\) \[for DURATION_S\] "
                       r"\[value VALUE\]', KIND one of .* in \[0, 1e6\] events/s"):
        parse_faults(['stuck gyro.x at 1', 'stuck gyro.y at 2', text])
    with pytest.raises(ParameterError, match=r"^parameter 'faults.schedule' = "):
        parse_fault(text)
    with pytest.raises(ParameterError, match=r"^parameter 'gyro_faults' = "):
        parse_fault(text, 'gyro_faults')


@pytest.mark.parametrize('fields, name, allowed', [
    ({'kind': 'spike', 'sensor': 'gyro', 'axis': 'x'}, 'start_ns',
     'exactly one of start_ns and rate'),
    ({'kind': 'spike', 'sensor': 'gyro', 'axis': 'x', 'start_ns': 0, 'rate': 1.0}, 'start_ns',
     'exactly one of start_ns and rate'),
    ({'kind': 'stuck', 'sensor': 'gyro', 'axis': 'x', 'start_ns': 1.0}, 'start_ns',
     r'an integer in \[0, 4611686018427387903\] ns'),
    ({'kind': 'stuck', 'sensor': 'gyro', 'axis': 'x', 'start_ns': 2**62}, 'start_ns',
     r'an integer in \[0, 4611686018427387903\] ns'),
    ({'kind': 'stuck', 'sensor': 'gyro', 'axis': 'x', 'start_ns': 0, 'duration_ns': -1},
     'duration_ns', r'an integer in \[0, 4611686018427387904\] ns \(0: to the end\)'),
    ({'kind': 'stuck', 'sensor': 'gyro', 'axis': 'x', 'rate': True, 'duration_ns': 1},
     'rate', r'a finite real number in \[0.0, 1000000.0\] events/s'),
    ({'kind': 'dead_nan', 'sensor': 'gyro', 'axis': 'x', 'start_ns': 0, 'value': math.nan},
     'value', r'a finite real number in \[0.0, 0.0\] \(unused by dead_nan\)'),
])
def test_bad_fault_fields_are_refused_by_name_and_range(fields, name, allowed):
    """Each field's bad value: one line naming it, quoting the value, stating the range."""
    with pytest.raises(ParameterError, match=rf"^parameter '{name}' = .* is invalid; "
                       rf'expected {allowed}'):
        FaultSpec(**fields)
    with pytest.raises(ParameterError, match=r"^parameter 'faults' = "):
        Faults(({'kind': 'stuck'},))
    with pytest.raises(ParameterError, match=r"^parameter 'seed' = "):
        Faults((), seed=2**63)


def test_bad_blocks_are_refused():
    """A block off the state, arrays of the wrong shape or type, or forces missing."""
    ends, lengths = clock_intervals(20)
    rates, force = measurements(20)
    faults = mixed_faults()
    state = faults.initial_state()
    with pytest.raises(ParameterError, match=r"^parameter 'first sample' = 2 is invalid; "
                       'expected 1: the sample after the last block$'):
        faults.apply(2, ends, lengths, rates, force, state)
    with pytest.raises(ParameterError, match=r"^parameter 'force' = None is invalid; "
                       r'expected a \(count, 3\) float64 array: an accel fault is listed$'):
        faults.apply(1, ends, lengths, rates, None, state)
    for bad in (ends.astype(float), ends[::-1].copy()):
        with pytest.raises(ParameterError, match=r"(?s)^parameter 'ends_ns' = "):
            faults.apply(1, bad, lengths, rates, force, state)
    for bad in (lengths[:-1], -lengths, lengths.astype(float)):
        with pytest.raises(ParameterError, match=r"(?s)^parameter 'lengths_ns' = .*expected "
                           r'a \(20,\) int64 array of positive ns$'):
            faults.apply(1, ends, bad, rates, force, state)
    for name, bad in (('rates', rates[:, :2]), ('force', force.astype(numpy.float32)),
                      ('rates', rates.tolist())):
        arrays = {'rates': rates, 'force': force, name: bad}
        with pytest.raises(ParameterError, match=rf"(?s)^parameter '{name}' = .*expected "
                           r'a \(20, 3\) float64 array$'):
            faults.apply(1, ends, lengths, arrays['rates'], arrays['force'], state)
    _, state = faults.apply(1, ends[:10], lengths[:10], rates[:10], force[:10], state)
    with pytest.raises(ParameterError, match=r"(?s)^parameter 'ends_ns' = .*expected "
                       r"increasing instants, after the last block's last one \([0-9]+ ns\)$"):
        faults.apply(11, ends[:10], lengths[:10], rates[:10], force[:10], state)
    with pytest.raises(ParameterError, match=r"^parameter 'first sample' = 1 is invalid"):
        Faults().apply(1, ends, lengths, rates, force, state)


def test_importing_the_module_does_not_import_rclpy():
    """The core module stays pure numpy and scipy: no rclpy, no message packages."""
    code = ('import sys; import quat_ref_node.core.imu.faults; '
            "print(sorted(m for m in sys.modules if m == 'rclpy' or m.endswith('_msgs')))")
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == '[]'
