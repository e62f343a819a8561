"""
The IMU error model's pipeline, against plain-Python references (fractions, loops).

Exact deterministic terms, quantizers, saturation, the ideal chain, bit-identity across block
partitions and runs, stream independence, parameters and the JSON description.
"""

from fractions import Fraction
import hashlib
import json
import math
import os
import subprocess
import sys

import numpy
import pytest
from quat_ref_node.core import compute_block, make_model, ParameterError, TickBlock, Timebase
from quat_ref_node.core.imu.error_model import (AccelSpec, error_model_spec, ErrorModelDescription,
                                                ErrorModelSpec, GyroSpec, ImuErrorModel,
                                                MeasuredBlock, preset, register_stage, STAGES,
                                                white_covariance)
from scipy import stats
from scipy.special import ndtri
from statistics_bounds import check_confidence, correlation_bound, normal_quantile

DT_NS = 10_000_000
DT = 0.01
GRAVITY = 9.80665
TIMEBASE = Timebase(DT_NS, 1_700_000_000_000_000_000)
MODEL = make_model('three_frequency', {'k1': 0.15, 'k2': 0.25, 'k3': 0.3, 'eta': 0.6,
                                       'xi': 0.8})
OUTPUTS = ('measured_increments', 'measured_rates', 'gyro_bias_mean_rate',
           'gyro_bias_rate_at_end', 'gyro_saturated', 'measured_velocity_increments',
           'measured_specific_force', 'accel_bias_mean_force', 'accel_bias_force_at_end',
           'accel_saturated')
#: Every term on, both sensors, all quantizer and random kinds.
EVERYTHING = preset('tactical', seed=5).with_terms(
    gyro={'markov': [(1e-4, 0.5), (2e-5, 30.0)], 'rate_ramp': (1e-7, -2e-7, 3e-7),
          'bias': 1e-3, 'turn_on_bias_sigma': 1e-3, 'scale_factor': (1e-3, -1e-3, 2e-3),
          'scale_factor_sigma': 1e-4, 'g_sensitivity_sigma': 1e-4,
          'g_sensitivity': [[1e-4, 0, 0], [0, -1e-4, 0], [0, 0, 2e-4]]},
    accel={'random_walk': 1e-5, 'markov': [(1e-3, 2.0)], 'turn_on_bias_sigma': 0.01,
           'quantization': 'rate', 'quantum': 1e-3, 'range': 9.7})


def run(spec: ErrorModelSpec, sizes, truth=None):
    """
    Return the model's outputs for consecutive truth blocks of the given sizes from tick 1.

    :param spec: the error model.
    :param sizes: the block sizes, in order.
    :param truth: (first, count) -> TickBlock; default: MODEL's ticks with gravity.
    """
    truth = truth or (lambda first, count: compute_block(MODEL, TIMEBASE, first, count,
                                                         GRAVITY))
    model = ImuErrorModel(spec, TIMEBASE)
    state = model.initial_state()
    outputs = []
    first = 1
    for size in sizes:
        measured, state = model.apply(truth(first, size), state)
        outputs.append(measured)
        first += size
    return outputs


def joined(outputs, name):
    """
    Return one output field concatenated over blocks.

    :param outputs: MeasuredBlocks in order.
    :param name: the field.
    """
    return numpy.concatenate([getattr(block, name) for block in outputs])


def constant_block(first, count, increment, force=None):
    """
    Return ticks whose every increment is ``increment`` (and force ``force``).

    :param first: the first tick.
    :param count: the number of ticks.
    :param increment: the angle increment of every tick and axis, rad.
    :param force: the specific force of every tick, or None.
    """
    increments = numpy.full((count, 3), increment)
    return TickBlock(first=first, stamps_ns=TIMEBASE.stamps_ns(first, count),
                     increments=increments, rates=increments / TIMEBASE.dt,
                     quaternions=numpy.tile([1.0, 0.0, 0.0, 0.0], (count, 1)),
                     specific_force=None if force is None else numpy.full((count, 3), force))


def test_ideal_chain_returns_the_exact_values_unchanged():
    """error_model 'none': no stage; the measurement is the truth bit for bit, no bias."""
    model = ImuErrorModel(error_model_spec('none'), TIMEBASE)
    assert model.stages == ()
    block = compute_block(MODEL, TIMEBASE, 1, 500, GRAVITY)
    measured, state = model.apply(block, model.initial_state())
    assert state.next_tick == 501
    for name, truth in (('measured_increments', block.increments),
                        ('measured_rates', block.rates), ('true_rates', block.rates),
                        ('measured_specific_force', block.specific_force),
                        ('true_specific_force', block.specific_force)):
        assert numpy.array_equal(getattr(measured, name), truth), name
    assert numpy.array_equal(measured.stamps_ns, block.stamps_ns)
    for name in ('gyro_bias_mean_rate', 'gyro_bias_rate_at_end', 'accel_bias_mean_force',
                 'gyro_saturated', 'accel_saturated'):
        assert not numpy.any(getattr(measured, name)), name
    assert model.covariance_diagonals() == {'gyro': (0.0, 0.0, 0.0), 'accel': (0.0, 0.0, 0.0),
                                            'mag': (0.0, 0.0, 0.0)}
    no_force, _ = model.apply(compute_block(MODEL, TIMEBASE, 501, 10), state)
    assert no_force.measured_specific_force is None and no_force.accel_saturated is None


def test_deterministic_terms_are_exact_to_a_few_ulp():
    """With noise off: y = T u + G Δv + Δt (b0 + turn-on) + R Δt t_mid, bias truth too."""
    spec = error_model_spec('custom', 3, gyro={
        'scale_factor': (1e-3, -2e-3, 5e-4), 'scale_factor_sigma': 1e-3,
        'misalignment': [[0, 1e-3, -2e-3], [3e-3, 0, 1e-3], [-1e-3, 2e-3, 0]],
        'misalignment_sigma': 1e-3, 'g_sensitivity': 1e-4, 'g_sensitivity_sigma': 1e-4,
        'bias': (1e-3, -2e-3, 3e-3), 'turn_on_bias_sigma': 1e-2,
        'rate_ramp': (1e-4, -1e-4, 2e-4)},
        accel={'scale_factor_sigma': 1e-2, 'misalignment_sigma': 1e-2, 'bias': 0.1,
               'turn_on_bias_sigma': 0.05, 'rate_ramp': 1e-3})
    first, count = 1, 300
    outputs = run(spec, [17, 1, 282])
    realised = json.loads(ImuErrorModel(spec, TIMEBASE).description().to_json())['realised']
    dt = Fraction(DT_NS, 10**9)
    eps = 2.0**-52
    truth = compute_block(MODEL, TIMEBASE, first, count, GRAVITY)
    for sensor, field, bias_field, end_field in (
            ('gyro', 'measured_increments', 'gyro_bias_mean_rate', 'gyro_bias_rate_at_end'),
            ('accel', 'measured_velocity_increments', 'accel_bias_mean_force',
             'accel_bias_force_at_end')):
        terms = getattr(spec, sensor)
        constants = realised[sensor]
        measured, bias_mean, bias_end = (joined(outputs, name)
                                         for name in (field, bias_field, end_field))
        for row in range(count):
            n = first + row
            velocity = [Fraction(f) * dt for f in truth.specific_force[row]]
            u = [Fraction(x) for x in truth.increments[row]] if sensor == 'gyro' else velocity
            t_mid = Fraction((2 * n - 1) * DT_NS, 2 * 10**9)
            for i in range(3):
                b = Fraction(terms.bias[i]) + Fraction(constants['turn_on_bias'][i])
                ramp = Fraction(terms.rate_ramp[i])
                parts = [u[i], Fraction(constants['scale_factor'][i]) * u[i], dt * b,
                         ramp * dt * t_mid]
                parts += [Fraction(constants['misalignment'][i][j]) * u[j] for j in range(3)]
                parts += [Fraction(constants['g_sensitivity'][i][j]) * velocity[j]
                          for j in range(3)]
                size = sum(abs(float(part)) for part in parts)
                assert abs(measured[row, i] - float(sum(parts))) <= 4 * eps * size
                for value, exact, t in ((bias_mean[row, i], b + ramp * t_mid, t_mid),
                                        (bias_end[row, i], b + ramp * n * dt, n * dt)):
                    assert abs(value - float(exact)) <= 4 * eps * float(abs(b) + abs(ramp * t))


def test_calibration_constants_follow_the_documented_layout():
    """Drawn constants: value + sigma ndtri(((w >> 12) + 1/2) / 2**52) of their own streams."""
    seed = 77
    spec = error_model_spec('custom', seed, gyro={
        'scale_factor_sigma': 1e-3, 'misalignment_sigma': 2e-3, 'g_sensitivity_sigma': 3e-3,
        'turn_on_bias_sigma': 4e-3, 'markov': [(5e-3, 1.0), (6e-3, 2.0)],
        'bias_instability': 1e-4, 'bias_instability_tau_min': 1.0,
        'bias_instability_tau_max': 100.0})
    realised = ImuErrorModel(spec, TIMEBASE).description().realised['gyro']

    def drawn(term_code, index, count):
        key = numpy.array([seed, 1 << 32 | term_code << 16 | index], dtype=numpy.uint64)
        words = numpy.random.Philox(key=key, counter=0).random_raw(count)
        return [float(ndtri(((int(w) >> 12) + 0.5) / 2**52)) for w in words]

    assert realised.scale_factor == tuple(1e-3 * z for z in drawn(6, 0, 3))
    off = [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]
    for (i, j), z in zip(off, drawn(7, 0, 6)):
        assert realised.misalignment[i][j] == 2e-3 * z
    assert all(realised.misalignment[i][i] == 0.0 for i in range(3))
    g = drawn(8, 0, 9)
    assert realised.g_sensitivity == tuple(tuple(3e-3 * g[3 * i + j] for j in range(3))
                                           for i in range(3))
    assert realised.turn_on_bias == tuple(4e-3 * z for z in drawn(5, 0, 3))
    for j, sigma in enumerate((5e-3, 6e-3)):
        assert realised.markov_initial[j] == tuple(sigma * z for z in drawn(3, j, 3))
    # F / 0.6643 sqrt(ln 10 / pi) per decade, tau_k = 1, 10, 100 s.
    sigma = 1e-4 / math.sqrt(2 * math.log(2) / math.pi) * math.sqrt(math.log(10) / math.pi)
    assert len(realised.bias_instability_initial) == 3
    for k in range(3):
        numpy.testing.assert_allclose(realised.bias_instability_initial[k],
                                      [sigma * z for z in drawn(4, k, 3)], rtol=1e-15)
    transfer = numpy.array(realised.transfer)
    expected = numpy.eye(3) + numpy.diag(realised.scale_factor) + numpy.array(
        realised.misalignment)
    numpy.testing.assert_allclose(transfer, expected, rtol=0, atol=1e-16)


def test_drawn_constants_have_their_distribution_over_seeds(seed_offset):
    """Turn-on biases and initial GM states over 400 seeds are N(0, sigma**2) (stationary)."""
    turn_on, initial = [], []
    for seed in range(seed_offset, seed_offset + 400):
        spec = error_model_spec('custom', seed, accel={'turn_on_bias_sigma': 0.02,
                                                       'markov': [(0.5, 3.0)]})
        realised = ImuErrorModel(spec, TIMEBASE).realised['accel']
        turn_on.extend(numpy.array(realised.turn_on_bias) / 0.02)
        initial.extend(numpy.array(realised.markov_initial[0]) / 0.5)
    confidence = check_confidence(3)
    assert stats.kstest(turn_on, 'norm').pvalue > 1 - confidence
    assert stats.kstest(initial, 'norm').pvalue > 1 - confidence
    correlation = numpy.corrcoef(turn_on, initial)[0, 1]
    assert abs(correlation) < correlation_bound(len(turn_on), confidence)


def test_bit_identical_for_any_block_partition_and_one_tick_per_block():
    """All terms on: one block, a random partition and one tick per block give equal bits."""
    count = 3000
    whole = run(EVERYTHING, [count])
    rng = numpy.random.default_rng(2024)
    cuts = numpy.sort(rng.choice(numpy.arange(1, count), size=25, replace=False))
    sizes = numpy.diff(numpy.concatenate([[0], cuts, [count]])).tolist()
    parts = run(EVERYTHING, sizes)
    singles = run(EVERYTHING, [1] * 200)
    again = run(EVERYTHING, [count])
    for name in OUTPUTS:
        reference = getattr(whole[0], name)
        assert numpy.array_equal(joined(parts, name), reference), name
        assert numpy.array_equal(joined(singles, name), reference[:200]), name
        assert numpy.array_equal(getattr(again[0], name), reference), name
    assert numpy.any(whole[0].gyro_bias_mean_rate) and numpy.any(whole[0].accel_saturated)


def output_digest(outputs) -> str:
    """
    Return a SHA-256 of every output array's bytes.

    :param outputs: MeasuredBlocks.
    """
    digest = hashlib.sha256()
    for name in OUTPUTS:
        digest.update(numpy.ascontiguousarray(joined(outputs, name)).tobytes())
    return digest.hexdigest()


def test_bit_identical_in_a_fresh_interpreter():
    """A new process regenerates the same bits (nothing is carried over between runs)."""
    code = (f'import sys; sys.path.insert(0, {os.path.dirname(__file__)!r})\n'
            'import test_sensor_errors as t\n'
            'print(t.output_digest(t.run(t.EVERYTHING, [700, 300])))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == output_digest(run(EVERYTHING, [1000]))


def test_enabling_one_term_leaves_the_other_terms_draws_unchanged():
    """Adding Gauss-Markov biases adds exactly their part; every other draw stays."""
    others = {'noise_density': 1e-3, 'random_walk': 1e-4, 'bias_instability': 1e-4,
              'turn_on_bias_sigma': 1e-2, 'scale_factor_sigma': 1e-3}
    markov = {'markov': [(1e-3, 1.0)]}
    accel = {'noise_density': 1e-2, 'turn_on_bias_sigma': 0.1}
    sizes = [1000, 1000]
    alone = joined(run(error_model_spec('custom', 9, gyro=markov), sizes),
                   'measured_increments')
    without_runs = run(error_model_spec('custom', 9, gyro=others), sizes)
    with_runs = run(error_model_spec('custom', 9, gyro={**others, **markov}, accel=accel),
                    sizes)
    truth = joined(with_runs, 'true_increments')
    added = (joined(with_runs, 'measured_increments') - truth) - (
        joined(without_runs, 'measured_increments') - truth)
    numpy.testing.assert_allclose(added, alone - truth, rtol=0, atol=1e-15)
    assert numpy.max(numpy.abs(alone - truth)) > 1e-6
    realised = ImuErrorModel(error_model_spec('custom', 9, gyro=others), TIMEBASE).realised
    realised_with = ImuErrorModel(error_model_spec('custom', 9, gyro={**others, **markov}),
                                  TIMEBASE).realised
    assert realised['gyro'].turn_on_bias == realised_with['gyro'].turn_on_bias
    assert (realised['gyro'].bias_instability_initial
            == realised_with['gyro'].bias_instability_initial)


def test_delta_quantizer_keeps_the_cumulative_error_within_half_an_lsb():
    """Delta mode: y~/q integer; |sum y~ - sum y| <= q/2 + the sub-LSB term, at every tick."""
    quantum, ticks = 1.0e-7, 20_000
    noisy = {'noise_density': 0.05 * quantum / math.sqrt(DT), 'bias': 3.3e-7}
    exact = joined(run(error_model_spec('custom', 4, gyro=noisy), [ticks]),
                   'measured_increments')
    quantized = joined(run(error_model_spec('custom', 4, gyro={
        **noisy, 'quantization': 'delta', 'quantum': quantum}), [5000, 1, 14999]),
        'measured_increments')
    counts = numpy.rint(quantized / quantum)
    assert numpy.array_equal(counts * quantum, quantized)
    q = Fraction(quantum)
    for axis in range(3):
        total_in = sub_lsb = Fraction(0)
        total_out = 0
        for n in range(ticks):
            y = Fraction(exact[n, axis])
            total_in += y
            total_out += int(counts[n, axis])
            # Per tick: the fraction rounded to 2**-40 LSB, and y / q rounded to float.
            sub_lsb += q / 2**41 + abs(y) / 2**53
            assert abs(total_out * q - total_in) <= q / 2 + sub_lsb
        assert sub_lsb < q / 1000


def test_rounding_each_sample_drifts_where_the_delta_counter_does_not():
    """0.3 q per tick with 0.05 q of noise: per-sample rounding loses 0.3 q a tick; delta not."""
    quantum, ticks = 1.0e-7, 20_000
    noisy = {'noise_density': 0.05 * quantum / math.sqrt(DT)}
    constant = lambda first, count: constant_block(first, count, 0.3 * quantum)  # noqa: E731
    sums = {}
    for mode, lsb in (('delta', quantum), ('rate', quantum / DT)):
        spec = error_model_spec('custom', 4, gyro={**noisy, 'quantization': mode,
                                                   'quantum': lsb})
        sums[mode] = numpy.sum(joined(run(spec, [ticks], constant), 'measured_increments')
                               / quantum, axis=0)
    noise = joined(run(error_model_spec('custom', 4, gyro=noisy), [ticks], constant),
                   'measured_increments') / quantum - 0.3
    expected = 0.3 * ticks + numpy.sum(noise, axis=0)
    assert numpy.all(numpy.abs(sums['delta'] - expected) <= 0.5 + 1e-6)
    assert numpy.all(numpy.abs(sums['rate'] - expected) > 0.25 * ticks)


def test_delta_quantizer_mean_of_a_constant_sub_lsb_input_is_exact():
    """0.3 q per tick: counts 0 or 1, exactly 3 in every 10 ticks, mean exactly 0.3 q."""
    quantum = 1.0
    model = ImuErrorModel(error_model_spec('custom', 0, gyro={'quantization': 'delta',
                                                              'quantum': quantum}), TIMEBASE)
    state = model.initial_state()
    counts = []
    for first in range(1, 100_001, 25_000):
        measured, state = model.apply(constant_block(first, 25_000, 0.3 * quantum), state)
        counts.append(measured.measured_increments / quantum)
    counts = numpy.concatenate(counts)
    assert set(numpy.unique(counts)) == {0.0, 1.0}
    assert numpy.all(counts.reshape(-1, 10, 3).sum(axis=1) == 3.0)
    assert numpy.sum(counts[:, 0]) / len(counts) == 0.3


def test_rate_quantizer_rounds_each_sample_to_the_rate_lsb():
    """Rate mode: every published rate is an integer multiple of q_r."""
    quantum = 1.065e-3
    outputs = run(error_model_spec('custom', 1, gyro={'quantization': 'rate',
                                                      'quantum': quantum}), [1000])
    step = quantum * DT
    measured = outputs[0].measured_increments
    assert numpy.array_equal(numpy.rint(measured / step) * step, measured)
    deviation = outputs[0].measured_rates - outputs[0].true_rates
    assert numpy.max(numpy.abs(deviation)) <= quantum / 2 * (1 + 1e-9)


def test_saturation_clamps_to_the_range_and_flags_the_tick():
    """|y| > range dt is clamped to +-range dt and flagged; an axis with range 0 is free."""
    limits = (0.3, 0.0, 0.25)
    spec = error_model_spec('custom', 0, gyro={'range': limits}, accel={'range': 9.0})
    outputs = run(spec, [400, 600])
    true, measured = joined(outputs, 'true_increments'), joined(outputs, 'measured_increments')
    flags = joined(outputs, 'gyro_saturated')
    for axis, limit in enumerate(limits):
        if limit == 0.0:
            assert numpy.array_equal(measured[:, axis], true[:, axis])
            assert not numpy.any(flags[:, axis])
            continue
        bound = limit * DT
        over = numpy.abs(true[:, axis]) > bound
        assert 0 < numpy.sum(over) < len(over)
        assert numpy.array_equal(flags[:, axis], over)
        assert numpy.array_equal(measured[over, axis], numpy.sign(true[over, axis]) * bound)
        assert numpy.array_equal(measured[~over, axis], true[~over, axis])
    force = joined(outputs, 'measured_specific_force')
    assert numpy.max(numpy.abs(force)) <= 9.0 * (1 + 1e-15)
    assert numpy.array_equal(joined(outputs, 'accel_saturated'),
                             numpy.abs(joined(outputs, 'true_specific_force')) * DT > 9.0 * DT)
    assert not numpy.any(joined(outputs, 'gyro_bias_mean_rate'))


def test_covariance_diagonals_are_the_white_variance_and_match_the_data(seed_offset):
    """N**2/dt + q**2/(6 dt**2) (delta) or + q_r**2/12 (rate), and the sample variance agrees."""
    quantum = 1e-6
    density = quantum / math.sqrt(DT)  # white noise of one LSB per tick
    for mode, lsb, extra in (('delta', quantum, quantum**2 / (6 * DT**2)),
                             ('rate', quantum / DT, (quantum / DT)**2 / 12)):
        spec = error_model_spec('custom', 6 + seed_offset, gyro={
            'noise_density': density, 'quantization': mode, 'quantum': lsb})
        expected = density**2 / DT + extra
        model = ImuErrorModel(spec, TIMEBASE)
        assert model.covariance_diagonals()['gyro'] == pytest.approx((expected,) * 3,
                                                                     rel=1e-15)
        assert white_covariance(spec.gyro, DT) == model.covariance_diagonals()['gyro']
        measured, _ = model.apply(constant_block(1, 100_000, 0.0), model.initial_state())
        # Sample variance of 3e5 values: relative standard error sqrt(2 / 3e5) = 0.26 % (the
        # rounding's uniform part only lowers the kurtosis, so the normal's error bounds it).
        samples = measured.measured_rates.size
        assert numpy.var(measured.measured_rates) == pytest.approx(
            expected, rel=normal_quantile(check_confidence(2)) * math.sqrt(2 / samples))


def test_blocks_must_continue_the_state():
    """A block that does not start at the state's next tick is refused; empty blocks pass."""
    model = ImuErrorModel(EVERYTHING, TIMEBASE)
    state = model.initial_state()
    with pytest.raises(ParameterError) as error:
        model.apply(compute_block(MODEL, TIMEBASE, 2, 5), state)
    assert error.value.name == 'first tick' and error.value.value == 2
    empty, same = model.apply(compute_block(MODEL, TIMEBASE, 1, 0, GRAVITY), state)
    assert same is state and empty.count == 0 and isinstance(empty, MeasuredBlock)


def test_presets_start_points_and_term_overrides():
    """Presets carry their datasheet terms; with_terms overrides one term and keeps the rest."""
    tactical = preset('tactical', seed=3)
    close = lambda value: pytest.approx((value,) * 3, rel=1e-15)  # noqa: E731
    assert tactical.gyro.noise_density == close(0.09 * math.pi / 180 / 60)
    assert tactical.gyro.bias_instability == close(0.8 * math.pi / 180 / 3600)
    assert tactical.gyro.quantization == 'delta'
    assert tactical.gyro.quantum == close(720 * math.pi / 180 / 2**31)
    assert preset('consumer').gyro.quantum == close(4000 * math.pi / 180 / 65536)
    assert preset('consumer').accel.noise_density == close(175e-6 * 9.80665)
    changed = tactical.with_terms(gyro={'noise_density': [1e-5, 2e-5, 3e-5]})
    assert changed.gyro.noise_density == (1e-5, 2e-5, 3e-5)
    assert changed.gyro.bias_instability == tactical.gyro.bias_instability
    assert changed.accel == tactical.accel and changed.error_model == 'tactical'
    custom = error_model_spec('custom', 8, gyro={'noise_density': 1e-4})
    assert custom.error_model == 'custom' and custom.accel == AccelSpec()
    assert error_model_spec('none').is_ideal
    assert error_model_spec('tactical', 3, accel={'bias': 0.1}).accel.bias == (0.1,) * 3
    assert GyroSpec(markov=[{'sigma': 1, 'tau': 2}]).markov[0].tau == (2.0,) * 3


@pytest.mark.parametrize('terms, name, value, allowed', [
    ({'gyro': {'noise_density': -1e-3}}, 'gyro.noise_density', -1e-3, '[0.0, 1000.0]'),
    ({'accel': {'bias_instability': -1e-6}}, 'accel.bias_instability', -1e-6, 'm/s^2'),
    ({'gyro': {'bias_instability_tau_min': 0.0}}, 'gyro.bias_instability_tau_min', 0.0,
     '(0.0, 1000000000000.0] s'),
    ({'gyro': {'bias_instability_tau_min': 100.0, 'bias_instability_tau_max': 10.0}},
     'gyro.bias_instability_tau_max', 10.0, 'tau_min = 100.0'),
    ({'gyro': {'markov': [(1e-3, 0.0)]}}, 'gyro.markov[0].tau', 0.0, '(0.0,'),
    ({'gyro': {'markov': [(1e-3, 1.0, 2.0)]}}, 'gyro.markov[0]', (1e-3, 1.0, 2.0), 'sigma'),
    ({'gyro': {'bias': [1.0, 2.0]}}, 'gyro.bias', [1.0, 2.0], 'a list of 3'),
    ({'gyro': {'bias': float('nan')}}, 'gyro.bias', float('nan'), 'finite'),
    ({'gyro': {'bias': True}}, 'gyro.bias', True, 'finite'),
    ({'gyro': {'misalignment': [[1e-3, 0, 0], [0, 0, 0], [0, 0, 0]]}}, 'gyro.misalignment',
     [[1e-3, 0, 0], [0, 0, 0], [0, 0, 0]], 'zero diagonal'),
    ({'gyro': {'g_sensitivity': [[0, 0], [0, 0]]}}, 'gyro.g_sensitivity', [[0, 0], [0, 0]],
     '3x3'),
    ({'gyro': {'quantization': 'delta'}}, 'gyro.quantum', (0.0, 0.0, 0.0), '> 0'),
    ({'accel': {'quantization': 'rate', 'quantum': -1.0}}, 'accel.quantum', -1.0, '[0.0'),
    ({'gyro': {'quantization': 'floor'}}, 'gyro.quantization', 'floor', 'delta'),
    ({'gyro': {'nosie_density': 1e-3}}, 'gyro.nosie_density', 1e-3, 'noise_density'),
    ({'accel': {'g_sensitivity': 1e-4}}, 'accel.g_sensitivity', 1e-4, 'a term of the accel'),
    ({'gyro': {'scale_factor': 0.6}}, 'gyro.scale_factor', 0.6, '[-0.5, 0.5]'),
])
def test_bad_terms_are_refused_with_name_value_and_range(terms, name, value, allowed):
    """Each bad value raises ParameterError naming the dotted parameter, value and range."""
    with pytest.raises(ParameterError) as error:
        error_model_spec('custom', 0, **terms)
    assert error.value.name == name
    assert repr(error.value.value) == repr(value)
    assert allowed in error.value.allowed, error.value.allowed


@pytest.mark.parametrize('call, name', [
    (lambda: preset('hobby'), 'error_model preset'),
    (lambda: error_model_spec('hobby'), 'error_model'),
    (lambda: error_model_spec('none', gyro={'noise_density': 1e-3}), 'error_model'),
    (lambda: error_model_spec('custom', seed=-1), 'seed'),
    (lambda: error_model_spec('custom', seed=2**63), 'seed'),
    (lambda: ImuErrorModel(EVERYTHING, TIMEBASE, chain=['white_noise', 'wobble']), 'stage'),
    (lambda: register_stage('white_noise', STAGES['white_noise']), 'stage'),
])
def test_bad_model_names_and_seeds_are_refused(call, name):
    """Unknown presets and stages, terms with 'none', and seeds outside [0, 2**63) fail."""
    with pytest.raises(ParameterError) as error:
        call()
    assert error.value.name == name


def test_registered_stage_runs_in_a_custom_chain():
    """A stage registered under a new name runs where the chain puts it."""
    class Offset:
        name = 'test_offset'

        def __init__(self, sensor):
            self.sensor = sensor

        def initial_state(self):
            return 0

        def apply(self, block, calls):
            signal = block.signal(self.sensor)
            return block.with_signal(self.sensor, signal.plus(1.0)), calls + 1

    register_stage('test_offset', lambda context: Offset(context.sensor)
                   if context.sensor == 'gyro' else None)
    try:
        spec = error_model_spec('custom', 0, gyro={'quantization': 'delta', 'quantum': 0.5})
        model = ImuErrorModel(spec, TIMEBASE, chain=['test_offset', 'quantization'])
        measured, state = model.apply(constant_block(1, 4, 0.2), model.initial_state())
        assert state.stage_states[0] == 1
        assert numpy.sum(measured.measured_increments[:, 0]) == 5.0  # 4 x 1.2 = 9.6 q -> 10 q
    finally:
        del STAGES['test_offset']


def test_description_round_trips_and_regenerates_the_same_errors():
    """to_json / from_json: same terms, constants and bits; layout and version recorded."""
    model = ImuErrorModel(EVERYTHING, TIMEBASE)
    text = model.description().to_json()
    data = json.loads(text)
    assert data['generator_layout'] == 1 and data['dt_ns'] == DT_NS
    assert data['model']['seed'] == 5 and data['model']['error_model'] == 'tactical'
    assert len(data['realised']['gyro']['markov_initial']) == 2
    assert len(data['realised']['gyro']['bias_instability_initial']) == 4
    parsed = ErrorModelDescription.from_json(text)
    assert parsed.spec == EVERYTHING and parsed.to_json() == text
    rebuilt = parsed.build(TIMEBASE.t0_ns)
    block = compute_block(MODEL, TIMEBASE, 1, 300, GRAVITY)
    original = model.apply(block, model.initial_state())[0]
    again = rebuilt.apply(block, rebuilt.initial_state())[0]
    for name in OUTPUTS:
        assert numpy.array_equal(getattr(original, name), getattr(again, name)), name


def tampered(change) -> str:
    """
    Return the description of EVERYTHING with ``change(data)`` applied.

    :param change: edits the parsed JSON in place.
    """
    data = json.loads(ImuErrorModel(EVERYTHING, TIMEBASE).description().to_json())
    change(data)
    return json.dumps(data)


@pytest.mark.parametrize('text, name', [
    (tampered(lambda d: d['realised']['gyro']['turn_on_bias'].__setitem__(0, 1.0)),
     'realised'),
    (tampered(lambda d: d.__setitem__('generator_layout', 2)), 'generator_layout'),
    (tampered(lambda d: d.__setitem__('format_version', True)), 'format_version'),
    (tampered(lambda d: d['model']['gyro'].__setitem__('noise_density', -1)),
     'gyro.noise_density'),
    (tampered(lambda d: d['model']['accel'].__setitem__('wobble', 1)), 'accel.wobble'),
    (tampered(lambda d: d.__setitem__('extra', 1)), 'error model description'),
    (tampered(lambda d: d.__setitem__('dt_ns', 0)), 'dt_ns'),
    (tampered(lambda d: d['model'].__setitem__('seed', 2**64)), 'seed'),
    ('{"format": "quat_ref_node/imu_errors", "x": NaN}', 'error model description'),
    ('[' * 100_000, 'error model description'),
    (' ' * (64 * 1024 + 1), 'error model description'),
    ('{"format": "quat_ref_node/model"}', 'error model description'),
    (b'{}', 'error model description'),
])
def test_description_refuses_anything_else(text, name):
    """Tampered constants, other layouts, bad terms, NaN, deep, huge or foreign text fail."""
    with pytest.raises(ParameterError) as error:
        ErrorModelDescription.from_json(text)
    assert error.value.name == name
