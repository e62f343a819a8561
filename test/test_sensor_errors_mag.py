"""
The magnetometer in the IMU error model, against computations written here.

m = S B + h + drift + noise on the exact tick-mean field B: the white noise's variance (the
chi-square test of the existing statistics tests), soft and hard iron to a few ulp of an exact
rational computation with the constants re-drawn from the documented layout, bit-identity over
block partitions, the gyro and accelerometer draws untouched by the magnetometer, presets,
parameters, options and the JSON description.
"""

import argparse
from dataclasses import replace
from fractions import Fraction
import json
import math

import numpy
import pytest
from quat_ref_node.cli.common import add_config_options, add_error_options, load_config
from quat_ref_node.core import compute_block, make_model, ParameterError, TickBlock, Timebase
from quat_ref_node.core.imu.error_model import (error_model_spec, ErrorModelDescription,
                                                ImuErrorModel, MagSpec, preset)
from quat_ref_node.parameters import ERROR_PARAMETERS, error_spec, read_params_file, resolve
from scipy import stats
from scipy.special import ndtri
from statistics_bounds import check_confidence, correlation_bound, FAMILY_FALSE_ALARM

DT_NS = 10_000_000
DT = 0.01
GRAVITY = 9.80665
TIMEBASE = Timebase(DT_NS)
MODEL = make_model('three_frequency', {'k1': 0.15, 'k2': 0.25, 'k3': 0.3, 'eta': 0.6,
                                       'xi': 0.8})
MAG_OUTPUTS = ('measured_magnetic_field', 'mag_bias_mean_field', 'mag_bias_field_at_end',
               'mag_saturated')
INERTIAL_OUTPUTS = ('measured_increments', 'measured_rates', 'gyro_bias_mean_rate',
                    'gyro_bias_rate_at_end', 'gyro_saturated', 'measured_velocity_increments',
                    'measured_specific_force', 'accel_bias_mean_force',
                    'accel_bias_force_at_end', 'accel_saturated')
#: Every magnetometer term on, beside the tactical gyro and accelerometer.
EVERY_MAG_TERM = {
    'noise_density': 2e-8, 'markov': [(1e-7, 5.0)], 'bias_instability': 5e-8,
    'bias_instability_tau_min': 1.0, 'bias_instability_tau_max': 100.0, 'random_walk': 1e-9,
    'rate_ramp': (1e-9, -2e-9, 3e-9), 'hard_iron': (3e-6, -2e-6, 1e-6),
    'hard_iron_sigma': 1e-6, 'soft_iron': [[1.02, 0.01, -0.02], [0.0, 0.98, 0.03],
                                           [0.01, 0.0, 1.01]],
    'soft_iron_sigma': 0.01, 'range': 4.5e-5, 'quantization': 'rate', 'quantum': 5e-8}


def field(first: int, count: int) -> numpy.ndarray:
    """
    Return a varying field of about 50 µT, T, for ticks ``first ...``.

    |z| exceeds 45 µT from t = 0.75 s on, for a while (sin(0.7 t) > 1/2).

    :param first: the first tick.
    :param count: the number of ticks.
    """
    t = numpy.arange(first, first + count) * DT
    return numpy.stack([2e-5 * numpy.cos(0.7 * t), 1e-5 * numpy.sin(1.3 * t),
                        -4e-5 - 1e-5 * numpy.sin(0.7 * t)], axis=1)


def run(spec, sizes, with_field=True):
    """
    Return the MeasuredBlocks of consecutive truth blocks of the given sizes from tick 1.

    :param spec: the error model.
    :param sizes: the block sizes.
    :param with_field: whether the blocks come with the magnetic field.
    """
    model = ImuErrorModel(spec, TIMEBASE)
    state = model.initial_state()
    outputs, first = [], 1
    for size in sizes:
        block = compute_block(MODEL, TIMEBASE, first, size, GRAVITY)
        measured, state = model.apply(block, state,
                                      field(first, size) if with_field else None)
        outputs.append(measured)
        first += size
    return outputs


def joined(outputs, name):
    """
    Return one output field concatenated over blocks.

    :param outputs: MeasuredBlocks.
    :param name: the field's name.
    """
    return numpy.concatenate([getattr(block, name) for block in outputs])


def at_rest(first: int, count: int) -> TickBlock:
    """
    Return ticks of a body at rest without specific force.

    :param first: the first tick.
    :param count: the number of ticks.
    """
    zeros = numpy.zeros((count, 3))
    return TickBlock(first=first, stamps_ns=TIMEBASE.stamps_ns(first, count), increments=zeros,
                     rates=zeros, quaternions=numpy.tile([1.0, 0.0, 0.0, 0.0], (count, 1)),
                     specific_force=None)


def drawn(seed: int, term_code: int, count: int):
    """
    Return the normals of a magnetometer calibration stream by the documented layout.

    Stream (seed, 3 << 32 | term << 16), words 0 ... count - 1 of Philox4x64-10, each
    z = ndtri(((w >> 12) + 1/2) / 2**52).

    :param seed: the seed.
    :param term_code: 9 (soft iron) or 10 (hard iron).
    :param count: the number of normals.
    """
    key = numpy.array([seed, 3 << 32 | term_code << 16], dtype=numpy.uint64)
    words = numpy.random.Philox(key=key, counter=0).random_raw(count)
    return [float(ndtri(((int(w) >> 12) + 0.5) / 2**52)) for w in words]


def test_white_noise_passes_the_chi_square_variance_test(seed_offset):
    """Sum of (m - B)**2 / (N**2 / dt) over 3 x 100 000 ticks is chi-square, 300 000 d.o.f."""
    density = 3e-8
    model = ImuErrorModel(error_model_spec('custom', 31 + seed_offset,
                                           mag={'noise_density': density}), TIMEBASE)
    true = numpy.full((100_000, 3), [2e-5, -5e-6, -4e-5])
    starts = range(1, 100_001, 25_000)
    state = model.initial_state()
    outputs = []
    for first in starts:
        measured, state = model.apply(at_rest(first, 25_000), state,
                                      true[first - 1:first + 24_999])
        outputs.append(measured)
    noise = numpy.concatenate([measured.measured_magnetic_field - measured.true_magnetic_field
                               for measured in outputs])
    assert noise.shape == (100_000, 3)
    statistic = numpy.sum(noise**2) / (density**2 / DT)
    p = stats.chi2.cdf(statistic, 300_000)
    assert FAMILY_FALSE_ALARM / 2 < p < 1 - FAMILY_FALSE_ALARM / 2, (statistic, p)
    assert model.covariance_diagonals()['mag'] == pytest.approx((density**2 / DT,) * 3,
                                                                rel=1e-15)


def test_covariance_diagonal_adds_the_rate_quantum():
    """With rate quantization the published field's white variance is N**2 / dt + q**2 / 12."""
    model = ImuErrorModel(preset('consumer'), TIMEBASE)
    expected = (0.3e-6 / 10.0)**2 / DT + (0.3e-6)**2 / 12.0
    assert model.covariance_diagonals()['mag'] == pytest.approx((expected,) * 3, rel=1e-14)


def test_soft_and_hard_iron_are_exact_on_a_known_field():
    """The field sensed is S B + h + turn-on to 4 ulp; S and turn-on re-drawn from the layout."""
    seed = 5
    soft = [[1.02, 0.01, -0.02], [0.0, 0.98, 0.03], [0.01, 0.0, 1.01]]
    hard = (3e-6, -2e-6, 1e-6)
    spec = error_model_spec('custom', seed, mag={'soft_iron': soft, 'soft_iron_sigma': 0.01,
                                                 'hard_iron': hard, 'hard_iron_sigma': 1e-6})
    outputs = run(spec, [40, 1, 159])
    z_soft, z_hard = drawn(seed, 9, 9), drawn(seed, 10, 3)
    matrix = [[Fraction(soft[i][j]) + Fraction(0.01 * z_soft[3 * i + j]) for j in range(3)]
              for i in range(3)]
    offset = [Fraction(hard[i]) + Fraction(1e-6 * z_hard[i]) for i in range(3)]
    measured = joined(outputs, 'measured_magnetic_field')
    bias_mean = joined(outputs, 'mag_bias_mean_field')
    bias_end = joined(outputs, 'mag_bias_field_at_end')
    true = field(1, 200)
    assert numpy.array_equal(joined(outputs, 'true_magnetic_field'), true)
    eps = 2.0**-52
    for row in range(200):
        b = [Fraction(value) for value in true[row]]
        for i in range(3):
            parts = [matrix[i][j] * b[j] for j in range(3)] + [offset[i]]
            size = sum(abs(float(part)) for part in parts)
            assert abs(measured[row, i] - float(sum(parts))) <= 4 * eps * size, (row, i)
            assert abs(bias_mean[row, i] - float(offset[i])) <= 2 * eps * abs(float(offset[i]))
            assert bias_end[row, i] == float(offset[i])
    assert not numpy.any(joined(outputs, 'mag_saturated'))
    realised = ImuErrorModel(spec, TIMEBASE).realised['mag']
    assert realised.soft_iron == tuple(tuple(float(element) for element in row)
                                       for row in matrix)


def test_saturation_and_quantization_act_on_the_field():
    """The range clamps the field (and flags it); rate quantization rounds it to the quantum."""
    spec = error_model_spec('custom', 0, mag={'range': 4.5e-5, 'quantization': 'rate',
                                              'quantum': 5e-8})
    outputs = run(spec, [300])
    measured = joined(outputs, 'measured_magnetic_field')
    true = field(1, 300)
    clamped = numpy.clip(true, -4.5e-5, 4.5e-5)
    assert numpy.array_equal(joined(outputs, 'mag_saturated'), numpy.abs(true) > 4.5e-5)
    assert numpy.any(joined(outputs, 'mag_saturated'))
    counts = measured / 5e-8
    numpy.testing.assert_allclose(counts, numpy.rint(counts), rtol=0, atol=1e-6)
    assert numpy.all(numpy.abs(measured - clamped) <= 2.5e-8 * (1 + 1e-9))


def test_bit_identical_for_any_block_partition_and_one_tick_per_block():
    """Every magnetometer term on: one block, a partition and single ticks give equal bits."""
    spec = preset('tactical', seed=8).with_terms(mag=EVERY_MAG_TERM)
    count = 2000
    whole = run(spec, [count])
    rng = numpy.random.default_rng(7)
    cuts = numpy.sort(rng.choice(numpy.arange(1, count), size=20, replace=False))
    parts = run(spec, numpy.diff(numpy.concatenate([[0], cuts, [count]])).tolist())
    singles = run(spec, [1] * 150)
    for name in MAG_OUTPUTS + INERTIAL_OUTPUTS:
        reference = getattr(whole[0], name)
        assert numpy.array_equal(joined(parts, name), reference), name
        assert numpy.array_equal(joined(singles, name), reference[:150]), name
    assert numpy.any(whole[0].mag_saturated)
    assert numpy.any(whole[0].mag_bias_mean_field != whole[0].mag_bias_mean_field[0])


def test_the_magnetometer_leaves_every_gyro_and_accelerometer_draw_unchanged():
    """The same gyro and accelerometer bits with the magnetometer off, on, or without a field."""
    base = preset('tactical', seed=8)
    sizes = [700, 300]
    reference = run(base, sizes, with_field=False)
    for spec, with_field in ((base, True), (base.with_terms(mag=EVERY_MAG_TERM), True),
                             (base.with_terms(mag=EVERY_MAG_TERM), False)):
        outputs = run(spec, sizes, with_field)
        for name in INERTIAL_OUTPUTS:
            assert numpy.array_equal(joined(outputs, name), joined(reference, name)), name


def test_without_a_field_the_magnetometer_is_not_simulated():
    """No field: the mag outputs are None and its state is kept; no mag term: the input itself."""
    spec = error_model_spec('custom', 1, mag=EVERY_MAG_TERM)
    model = ImuErrorModel(spec, TIMEBASE)
    state = model.initial_state()
    measured, after = model.apply(compute_block(MODEL, TIMEBASE, 1, 10), state)
    assert all(getattr(measured, name) is None for name in MAG_OUTPUTS + (
        'true_magnetic_field',))
    assert len(after.stage_states) == len(state.stage_states)
    for before, kept in zip(state.stage_states, after.stage_states):
        assert repr(before) == repr(kept)
    ideal = ImuErrorModel(error_model_spec('custom', 1, gyro={'noise_density': 1e-4}),
                          TIMEBASE)
    true = field(1, 10)
    measured, _ = ideal.apply(compute_block(MODEL, TIMEBASE, 1, 10), ideal.initial_state(),
                              true)
    assert measured.measured_magnetic_field is true
    assert not numpy.any(measured.mag_bias_mean_field)
    with pytest.raises(ParameterError) as error:
        ideal.apply(compute_block(MODEL, TIMEBASE, 1, 10), ideal.initial_state(), true[:9])
    assert error.value.name == 'magnetic_field'


def test_drawn_soft_and_hard_iron_have_their_distribution_over_seeds(seed_offset):
    """Over 300 seeds S - soft_iron and the turn-on offset are N(0, sigma**2), uncorrelated."""
    soft, hard = [], []
    for seed in range(seed_offset, seed_offset + 300):
        spec = error_model_spec('custom', seed, mag={'soft_iron_sigma': 0.02,
                                                     'hard_iron_sigma': 3e-6})
        realised = ImuErrorModel(spec, TIMEBASE).realised['mag']
        soft.extend(((numpy.array(realised.soft_iron) - numpy.eye(3)) / 0.02).ravel())
        hard.extend(numpy.array(realised.hard_iron_turn_on) / 3e-6)
    confidence = check_confidence(3)
    assert stats.kstest(soft, 'norm').pvalue > 1 - confidence
    assert stats.kstest(hard, 'norm').pvalue > 1 - confidence
    correlation = numpy.corrcoef(soft[::9], hard[::3])[0, 1]  # S_xx and h_x of each seed
    assert abs(correlation) < correlation_bound(len(hard[::3]), confidence)


def test_presets_carry_the_documented_magnetometer_figures():
    """Consumer: 0.3 µT RMS at 100 Hz, 0.3 µT LSB, BMM150 ranges; each grade better."""
    consumer, tactical, navigation = (preset(name).mag for name in
                                      ('consumer', 'tactical', 'navigation'))
    assert consumer.noise_density == pytest.approx((0.3e-6 / math.sqrt(100.0),) * 3, rel=1e-15)
    assert consumer.range == (1.3e-3, 1.3e-3, 2.5e-3)
    assert consumer.quantization == 'rate' and consumer.quantum == (0.3e-6,) * 3
    assert tactical.range == pytest.approx((2.5e-4,) * 3, rel=1e-15)
    assert tactical.quantum == pytest.approx((1e-8,) * 3, rel=1e-15)
    for better, worse in ((tactical, consumer), (navigation, tactical)):
        assert better.noise_density < worse.noise_density
        assert better.hard_iron_sigma < worse.hard_iron_sigma
        assert numpy.all(numpy.array(better.soft_iron_sigma)
                         < numpy.array(worse.soft_iron_sigma))
    for spec in (consumer, tactical, navigation):
        # The rate quantizer is dithered at 100 Hz: N / sqrt(dt) >= q / 2.
        assert spec.noise_density[0] / math.sqrt(DT) >= spec.quantum[0] / 2.0
        assert spec.soft_iron == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@pytest.mark.parametrize('terms, name, value, allowed', [
    ({'noise_density': -1e-8}, 'mag.noise_density', -1e-8, 'T/sqrt(Hz)'),
    ({'hard_iron': 2.0}, 'mag.hard_iron', 2.0, '[-1.0, 1.0] T'),
    ({'hard_iron_sigma': -1e-6}, 'mag.hard_iron_sigma', -1e-6, '[0.0, 1.0] T'),
    ({'soft_iron': [[1.0, 0.0], [0.0, 1.0]]}, 'mag.soft_iron', [[1.0, 0.0], [0.0, 1.0]],
     's I'),
    ({'soft_iron': float('inf')}, 'mag.soft_iron', float('inf'), 'finite'),
    ({'soft_iron_sigma': 0.6}, 'mag.soft_iron_sigma', 0.6, '[0.0, 0.5]'),
    ({'quantization': 'delta', 'quantum': 1e-8}, 'mag.quantization', 'delta', 'none, rate'),
    ({'quantization': 'rate'}, 'mag.quantum', (0.0, 0.0, 0.0), '> 0'),
    ({'bias': 1e-6}, 'mag.bias', 1e-6, 'a term of the mag'),
    ({'markov': [(1e-7, -1.0)]}, 'mag.markov[0].tau', -1.0, '(0.0,'),
])
def test_bad_terms_are_refused_with_name_value_and_range(terms, name, value, allowed):
    """Each bad magnetometer value raises ParameterError naming mag.<term>, value and range."""
    with pytest.raises(ParameterError) as error:
        error_model_spec('custom', 0, mag=terms)
    assert error.value.name == name
    assert repr(error.value.value) == repr(value)
    assert allowed in error.value.allowed, error.value.allowed


def test_soft_iron_scalar_is_a_gain_and_none_refuses_mag_terms():
    """soft_iron: s is s I; error_model none with a mag term is refused by error_model."""
    assert MagSpec(soft_iron=1.5).soft_iron == ((1.5, 0.0, 0.0), (0.0, 1.5, 0.0),
                                                (0.0, 0.0, 1.5))
    assert MagSpec(soft_iron_sigma=0.1).soft_iron_sigma == ((0.1,) * 3,) * 3
    with pytest.raises(ParameterError) as error:
        error_model_spec('none', mag={'noise_density': 1e-8})
    assert error.value.name == 'error_model'


def test_mag_rows_options_and_params_files_give_the_same_spec(tmp_path):
    """mag.<term> rows for every term; a params file and --mag-* options give the spec."""
    names = {row.name for row in ERROR_PARAMETERS}
    for term in MagSpec.term_names():
        if term == 'markov':
            assert {'mag.markov.sigma', 'mag.markov.tau'} <= names
        else:
            assert f'mag.{term}' in names
    path = tmp_path / 'params.yaml'
    path.write_text('/**:\n  ros__parameters:\n    error_model: consumer\n    mag:\n'
                    '      noise_density: 2.0e-8\n'
                    '      soft_iron: [1.01, 0.0, 0.0, 0.0, 0.99, 0.0, 0.0, 0.0, 1.0]\n'
                    '      markov:\n        sigma: [1.0e-7]\n        tau: [30.0]\n')
    expected = preset('consumer').with_terms(mag={
        'noise_density': 2e-8, 'soft_iron': [[1.01, 0, 0], [0, 0.99, 0], [0, 0, 1.0]],
        'markov': [(1e-7, 30.0)]})
    assert resolve(read_params_file(str(path)).values).errors == expected
    parser = argparse.ArgumentParser()
    add_config_options(parser)
    add_error_options(parser)
    args = parser.parse_args(['--error-model', 'consumer', '--mag-noise-density', '2e-8',
                              '--mag-soft-iron', '1.01,0,0,0,0.99,0,0,0,1',
                              '--mag-markov-sigma', '1e-7', '--mag-markov-tau', '30'])
    assert load_config(args).errors == expected
    with pytest.raises(ParameterError) as error:
        resolve({'error_model': 'custom', 'mag.quantization': 'delta'})
    assert error.value.name == 'mag.quantization'
    with pytest.raises(ParameterError) as error:
        resolve({'error_model': 'custom', 'mag.hard_iron': 'strong'})
    assert error.value.name == 'mag.hard_iron'


def test_other_mag_parameters_are_not_error_terms():
    """Parameters that share the mag. prefix (the field's, e.g. mag.intensity) are ignored."""
    spec = error_spec({'error_model': 'custom', 'mag.intensity': 5e-5,
                       'mag.declination': 0.1, 'mag.noise_density': 1e-8})
    assert spec == error_model_spec('custom', mag={'noise_density': 1e-8})


def test_description_carries_the_magnetometer_and_regenerates_its_errors():
    """to_json / from_json with mag terms: same spec, constants and bits; tampering refused."""
    spec = preset('tactical', seed=4).with_terms(mag=EVERY_MAG_TERM)
    model = ImuErrorModel(spec, TIMEBASE)
    text = model.description().to_json()
    data = json.loads(text)
    assert data['model']['mag']['hard_iron_sigma'] == [1e-6] * 3
    assert set(data['realised']['mag']) == {'soft_iron', 'hard_iron_turn_on', 'markov_initial',
                                            'bias_instability_initial'}
    parsed = ErrorModelDescription.from_json(text)
    assert parsed.spec == spec and parsed.to_json() == text
    rebuilt = parsed.build()
    block = compute_block(MODEL, TIMEBASE, 1, 300, GRAVITY)
    original = model.apply(block, model.initial_state(), field(1, 300))[0]
    again = rebuilt.apply(block, rebuilt.initial_state(), field(1, 300))[0]
    for name in MAG_OUTPUTS:
        assert numpy.array_equal(getattr(original, name), getattr(again, name)), name
    data['realised']['mag']['soft_iron'][0][0] += 1e-9
    with pytest.raises(ParameterError) as error:
        ErrorModelDescription.from_json(json.dumps(data))
    assert error.value.name == 'realised'


def test_a_description_from_before_the_magnetometer_is_read_with_it_off():
    """A description without mag (model and realised) parses, with the magnetometer off."""
    spec = preset('tactical', seed=4)
    data = json.loads(ImuErrorModel(spec, TIMEBASE).description().to_json())
    del data['model']['mag'], data['realised']['mag']
    parsed = ErrorModelDescription.from_json(json.dumps(data))
    assert parsed.spec == replace(spec, mag=MagSpec())
    data['realised']['mag'] = {}
    with pytest.raises(ParameterError) as error:
        ErrorModelDescription.from_json(json.dumps(data))
    assert error.value.name == 'realised'
