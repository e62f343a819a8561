"""
The IMU's temperature: the profiles and the bias and scale factor they drive, against mpmath.

Each profile T(t) is written here from its formula and integrated over each tick by mpmath
quadrature at 30 digits; the model's tick means of x = T - T_ref and x**2, its tick-end values,
and the bias and scale factor in the error truth must equal them to a few ulp of their scale.
Then: any block partition gives the same bits, nothing else changes when the temperature is
off (or on: the other terms' draws), bad values are refused by name, and the description
regenerates the model.
"""

import json
import math

import mpmath
import numpy
import pytest
from quat_ref_node.core import compute_block, make_model, ParameterError, TickBlock, Timebase
from quat_ref_node.core.imu.error_model import (ErrorModelDescription, ErrorModelSpec,
                                                ImuErrorModel, preset, temperature_preset,
                                                TemperatureSpec)
from quat_ref_node.core.imu.stream import ImuStream
from quat_ref_node.parameters import check_value, error_spec, read_params_file, resolve

DT_NS = 10_000_000
TIMEBASE = Timebase(DT_NS, 1_700_000_000_000_000_000)
EPS = numpy.finfo(float).eps
#: ulp of each value's scale allowed (the closed forms round a few times; the truth divides by
#: dt once more).
ULPS = 8
PROFILES = {
    'constant': TemperatureSpec(profile='constant', start=31.5),
    'warm_up': TemperatureSpec(profile='warm_up', start=21.0, end=43.5, tau=7.3),
    'warm_up_to_reference': TemperatureSpec(profile='warm_up', start=60.0, end=25.0, tau=0.9),
    'ramp': TemperatureSpec(profile='ramp', start=-10.0, rate=0.37),
    'ramp_clamped': TemperatureSpec(profile='ramp', start=30.0, rate=-0.45, final=29.9872),
    'trig': TemperatureSpec(profile='trig', mean=33.0, amplitudes=(4.0, 0.5, 0.25),
                            frequencies=(0.013, 1.7, 3.2), phases=(0.4, -2.0, 1.1)),
}
#: Ticks checked: the start, a clamp or a fast change, and far into the run (t ~ 1.2e5 s).
TICK_RANGES = ((1, 12), (300, 4), (12_345_678, 3))
COEFFICIENTS = {'gyro_bias_k1': (1e-4, -2e-4, 3e-5), 'gyro_bias_k2': (-3e-6, 1e-6, 2e-6),
                'gyro_scale_k1': (2e-4, 1e-4, -3e-4), 'gyro_scale_k2': (1e-6, -2e-6, 5e-7),
                'accel_bias_k1': (2e-3, 1e-3, -1e-3), 'accel_bias_k2': (1e-5, -1e-5, 2e-5),
                'accel_scale_k1': (1e-4, -1e-4, 2e-4), 'accel_scale_k2': (3e-7, 1e-7, -1e-7)}


def exact_temperature(spec: TemperatureSpec, t):
    """
    Return T(t) from the profile's formula, in mpmath.

    :param spec: the profile.
    :param t: model time, s (an mpf).
    """
    mp = mpmath.mpf
    if spec.profile == 'constant':
        return mp(spec.start)
    if spec.profile == 'warm_up':
        return mp(spec.end) + (mp(spec.start) - mp(spec.end)) * mpmath.exp(-t / mp(spec.tau))
    if spec.profile == 'ramp':
        value = mp(spec.start) + mp(spec.rate) * t
        if spec.final is None:
            return value
        return max(value, mp(spec.final)) if spec.rate < 0 else min(value, mp(spec.final))
    # The documented angular frequency: 2 pi f rounded once to a double, exact from there.
    return mp(spec.mean) + sum(
        mp(a) * mpmath.sin(mp(2.0 * math.pi * f) * t + mp(phi))
        for a, f, phi in zip(spec.amplitudes, spec.frequencies, spec.phases))


def exact_offsets(spec: TemperatureSpec, first: int, count: int):
    """
    Return the tick means of x and x**2 and x at each tick's end by quadrature, x = T - T_ref.

    :param spec: the profile.
    :param first: the first tick.
    :param count: the number of ticks.
    """
    reference = mpmath.mpf(spec.reference)
    means, squares, ends = [], [], []
    with mpmath.workdps(30):
        for n in range(first, first + count):
            a = mpmath.mpf((n - 1) * DT_NS) / 10**9
            b = mpmath.mpf(n * DT_NS) / 10**9
            points = [a, b]
            if spec.profile == 'ramp' and spec.final is not None:
                corner = (mpmath.mpf(spec.final) - spec.start) / spec.rate
                if a < corner < b:
                    points = [a, corner, b]
            x = (lambda t: exact_temperature(spec, t) - reference)  # noqa: E731
            means.append(mpmath.quad(x, points) / (b - a))
            squares.append(mpmath.quad(lambda t: x(t) ** 2, points) / (b - a))
            ends.append(x(b))
    return [numpy.array(values, dtype=object) for values in (means, squares, ends)]


def scale(spec: TemperatureSpec, last_tick: int) -> float:
    """
    Return a bound of |x| over the ticks checked: the size the roundings are relative to.

    :param spec: the profile.
    :param last_tick: the last tick checked.
    """
    offset = {'constant': spec.start, 'warm_up': spec.end, 'ramp': spec.start,
              'trig': spec.mean}[spec.profile] - spec.reference
    spread = {'constant': 0.0, 'warm_up': abs(spec.start - spec.end),
              'ramp': abs(spec.rate) * last_tick * DT_NS * 1e-9,
              'trig': sum(spec.amplitudes)}[spec.profile]
    return abs(offset) + spread


def ulps(values, exact, size: float) -> float:
    """
    Return the largest |values - exact| in ulp of ``size``.

    :param values: float values.
    :param exact: mpmath values.
    :param size: the scale.
    """
    return max(float(abs(mpmath.mpf(float(v)) - e)) for v, e in zip(values, exact)) / (
        EPS * size)


@pytest.mark.parametrize('name', sorted(PROFILES))
def test_the_tick_means_and_ends_of_each_profile_equal_quadrature_of_its_formula(name):
    """<x>, <x^2> and x(t_n) within ULPS ulp of the mpmath quadrature, at any time."""
    spec = PROFILES[name]
    for first, count in TICK_RANGES:
        offsets = spec.offsets(first, count, DT_NS)
        means, squares, ends = exact_offsets(spec, first, count)
        size = scale(spec, first + count)
        assert ulps(offsets.mean, means, size) <= ULPS, (first, 'mean')
        assert ulps(offsets.mean_square, squares, size * size) <= ULPS, (first, 'square')
        assert ulps(offsets.at_end, ends, size) <= ULPS, (first, 'end')


def test_the_clamped_ramp_crosses_its_final_temperature_inside_a_tick():
    """The clamped ramp's corner (t = 0.0284 s) is inside tick 3, which the test checks."""
    spec = PROFILES['ramp_clamped']
    corner = (spec.final - spec.start) / spec.rate
    assert 2 * DT_NS * 1e-9 < corner < 3 * DT_NS * 1e-9
    offsets = spec.offsets(1, 5, DT_NS)
    assert offsets.mean[4] == offsets.at_end[4] == spec.final - spec.reference


def constant_block(first: int, count: int, increment: float, force: float) -> TickBlock:
    """
    Return ticks whose every increment is ``increment`` and specific force ``force``.

    :param first: the first tick.
    :param count: the number of ticks.
    :param increment: the angle increment of every tick and axis, rad.
    :param force: the specific force, m/s^2.
    """
    increments = numpy.full((count, 3), increment)
    return TickBlock(first=first, stamps_ns=TIMEBASE.stamps_ns(first, count),
                     increments=increments, rates=increments / TIMEBASE.dt,
                     quaternions=numpy.tile([1.0, 0.0, 0.0, 0.0], (count, 1)),
                     specific_force=numpy.full((count, 3), force))


def with_temperature(name: str, base: ErrorModelSpec = ErrorModelSpec(error_model='custom')
                     ) -> ErrorModelSpec:
    """
    Return ``base`` with a profile of :data:`PROFILES` and :data:`COEFFICIENTS`.

    :param name: the profile's key.
    :param base: the model to add them to.
    """
    return base.with_terms(temperature=PROFILES[name].with_fields(COEFFICIENTS))


@pytest.mark.parametrize('name', ['warm_up', 'ramp_clamped', 'trig'])
def test_bias_and_scale_factor_in_the_error_truth_follow_the_polynomial(name):
    """b1 <x> + b2 <x^2>, b(x(t_n)) and s1 <x> + s2 <x^2> per axis; y = u + s u + b dt."""
    spec = with_temperature(name)
    model = ImuErrorModel(spec, TIMEBASE)
    increment, force = 0.003, 9.8
    for first, count in TICK_RANGES:
        state = model.initial_state()
        state = type(state)(next_tick=first, stage_states=state.stage_states)
        measured, _ = model.apply(constant_block(first, count, increment, force), state)
        means, squares, ends = exact_offsets(PROFILES[name], first, count)
        size = scale(PROFILES[name], first + count)
        exact_mean = PROFILES[name].reference + means
        assert ulps(measured.temperature, exact_mean, float(max(abs(exact_mean)))) <= ULPS
        for sensor, bias_field, end_field, sensed_field, u in (
                ('gyro', 'gyro_bias_mean_rate', 'gyro_bias_rate_at_end', 'measured_increments',
                 increment),
                ('accel', 'accel_bias_mean_force', 'accel_bias_force_at_end',
                 'measured_velocity_increments', force * TIMEBASE.dt)):
            measured_u = getattr(measured, sensed_field)
            for axis in range(3):
                b1, b2, s1, s2 = (COEFFICIENTS[f'{sensor}_{term}'][axis]
                                  for term in ('bias_k1', 'bias_k2', 'scale_k1', 'scale_k2'))
                bias = [b1 * m + b2 * q for m, q in zip(means, squares)]
                bias_size = abs(b1) * size + abs(b2) * size * size
                assert ulps(getattr(measured, bias_field)[:, axis], bias, bias_size) <= ULPS
                at_end = [b1 * e + b2 * e * e for e in ends]
                assert ulps(getattr(measured, end_field)[:, axis], at_end, bias_size) <= ULPS
                factor = [s1 * m + s2 * q for m, q in zip(means, squares)]
                factor_size = abs(s1) * size + abs(s2) * size * size
                recorded = getattr(measured, f'{sensor}_temperature_scale')[:, axis]
                assert ulps(recorded, factor, factor_size) <= ULPS
                sensed = [mpmath.mpf(u) * (1 + s) + b * mpmath.mpf(TIMEBASE.dt)
                          for s, b in zip(factor, bias)]
                assert ulps(measured_u[:, axis], sensed, abs(u) * 2) <= ULPS


def test_any_block_partition_gives_the_same_bits():
    """Blocks of 1, 7 and 1000 ticks (and a tactical preset's random terms beside)."""
    model = make_model('three_frequency', {'k1': 0.15, 'k2': 0.25, 'k3': 0.3, 'eta': 0.6,
                                           'xi': 0.8})
    for spec in (with_temperature('trig'), with_temperature('ramp_clamped'),
                 with_temperature('warm_up', preset('tactical', seed=3))):
        runs = []
        for sizes in ([1] * 1000, [7] * 142 + [6], [1000]):
            errors = ImuErrorModel(spec, TIMEBASE)
            state, first, blocks = errors.initial_state(), 1, []
            for size in sizes:
                measured, state = errors.apply(
                    compute_block(model, TIMEBASE, first, size, 9.80665), state)
                blocks.append(measured)
                first += size
            runs.append({name: numpy.concatenate([getattr(b, name) for b in blocks])
                         for name in ('measured_increments', 'gyro_bias_mean_rate',
                                      'gyro_bias_rate_at_end', 'measured_velocity_increments',
                                      'accel_bias_force_at_end', 'temperature',
                                      'gyro_temperature_scale', 'accel_temperature_scale')})
        for run in runs[1:]:
            for name, values in run.items():
                assert values.tobytes() == runs[0][name].tobytes(), name


def test_off_leaves_the_model_and_its_description_as_they_were():
    """The default temperature adds no stage, no output and no key to the description."""
    spec = preset('consumer', seed=4)
    assert spec.temperature == TemperatureSpec()
    model = ImuErrorModel(spec, TIMEBASE)
    assert 'temperature' not in [stage.name for stage in model.stages]
    assert 'temperature' not in json.loads(model.description().to_json())['model']
    measured, _ = model.apply(constant_block(1, 5, 1e-3, 9.8), model.initial_state())
    assert measured.temperature is None and measured.gyro_temperature_scale is None
    # A profile without coefficients changes no bit either (no stage), but is described.
    profiled = spec.with_terms(temperature=PROFILES['trig'])
    assert [stage.name for stage in ImuErrorModel(profiled, TIMEBASE).stages] == [
        stage.name for stage in model.stages]
    assert not ErrorModelSpec(error_model='custom').with_terms(
        temperature=PROFILES['trig']).is_ideal


def test_the_other_terms_draw_the_same_with_the_temperature_on():
    """Realised constants and the white noise are those of the model without temperature."""
    base = ErrorModelSpec(error_model='custom', seed=9).with_terms(
        gyro={'noise_density': 1e-4, 'scale_factor_sigma': 1e-3},
        accel={'noise_density': 1e-3})
    spec = with_temperature('warm_up', base)
    plain, warm = ImuErrorModel(base, TIMEBASE), ImuErrorModel(spec, TIMEBASE)
    assert plain.realised == warm.realised
    block = constant_block(1, 200, 0.0, 0.0)
    without, _ = plain.apply(block, plain.initial_state())
    with_it, _ = warm.apply(block, warm.initial_state())
    # Zero input: the scale factors see nothing, the difference is the temperature's bias.
    difference = with_it.measured_increments - without.measured_increments
    assert numpy.allclose(difference, with_it.gyro_bias_mean_rate * TIMEBASE.dt,
                          rtol=0, atol=1e-18)


@pytest.mark.parametrize('changes, name', [
    ({'profile': 'cubic'}, 'temperature.profile'),
    ({'profile': 'warm_up', 'tau': 0.0}, 'temperature.tau'),
    ({'profile': 'warm_up', 'tau': -1.0}, 'temperature.tau'),
    ({'start': -300.0}, 'temperature.start'),
    ({'rate': 0.1}, 'temperature.rate'),
    ({'profile': 'ramp', 'rate': 1.0, 'final': 20.0}, 'temperature.final'),
    ({'profile': 'trig', 'amplitudes': [1.0], 'frequencies': [1.0, 2.0], 'phases': [0.0]},
     'temperature.frequencies'),
    ({'profile': 'trig', 'amplitudes': [1.0], 'frequencies': [-1.0], 'phases': [0.0]},
     'temperature.frequencies'),
    ({'gyro_bias_k1': [1e-4, 2e-4]}, 'temperature.gyro_bias_k1'),
    ({'accel_scale_k2': 2.0}, 'temperature.accel_scale_k2'),
    ({'gyro_noise': 1.0}, 'temperature.gyro_noise'),
])
def test_bad_values_are_refused_naming_the_row_and_the_range(changes, name):
    """Each message names the temperature.* parameter and what it allows."""
    with pytest.raises(ParameterError) as caught:
        TemperatureSpec().with_fields(changes)
    assert name in str(caught.value)


def test_the_messages_quote_the_value_and_the_allowed_range():
    """The range and unit of the row, and the value as given."""
    for changes, phrase in (
            ({'profile': 'warm_up', 'tau': -1.0}, "'temperature.tau' = -1.0 is invalid; "
             'expected a time constant in (0, 1e+12] s'),
            ({'start': -300.0}, "'temperature.start' = -300.0 is invalid; expected a finite "
             'real number in [-273.15, 1000.0] deg C'),
            ({'gyro_scale_k1': [1.0, 2.0, 3.0]}, '[-1.0, 1.0] 1/K'),
            ({'profile': 'ramp', 'tau': 5.0}, 'unset with profile ramp (it reads '
             'temperature.start, temperature.rate, temperature.final)')):
        with pytest.raises(ParameterError) as caught:
            TemperatureSpec().with_fields(changes)
        assert phrase in str(caught.value), str(caught.value)


def test_bad_rows_are_refused_by_the_parameter_table():
    """A row's value in the wrong shape, an unknown preset, temperature with error_model none."""
    for name, value in (('temperature.start', 'hot'), ('temperature.profile', 'cubic'),
                        ('temperature.preset', 'oven'), ('temperature.gyro_bias_k1', [1, 2]),
                        ('temperature.amplitudes', [0.0] * 17)):
        with pytest.raises(ParameterError, match=name.replace('.', r'\.')):
            check_value(name, value)
    with pytest.raises(ParameterError, match='error_model'):
        error_spec({'temperature.preset': 'mems_warm_up'})
    with pytest.raises(ParameterError, match=r'temperature\.tau'):
        error_spec({'error_model': 'custom', 'temperature.profile': 'warm_up',
                    'temperature.tau': check_value('temperature.tau', 0.0)})


def test_rows_set_the_preset_overridden_field_by_field():
    """temperature.preset, then fields over it; a new profile drops the preset's fields."""
    spec = error_spec({'error_model': 'custom', 'temperature.preset': 'mems_warm_up',
                       'temperature.tau': 120.0,
                       'temperature.gyro_bias_k1': check_value('temperature.gyro_bias_k1',
                                                               [1e-4, 2e-4, 3e-4])})
    warm = temperature_preset('mems_warm_up')
    assert spec.temperature == warm.with_fields({'tau': 120.0,
                                                 'gyro_bias_k1': (1e-4, 2e-4, 3e-4)})
    ramp = error_spec({'error_model': 'custom', 'temperature.preset': 'mems_warm_up',
                       'temperature.profile': 'ramp', 'temperature.rate': 0.01}).temperature
    assert (ramp.profile, ramp.rate, ramp.end, ramp.tau) == ('ramp', 0.01, 25.0, 600.0)
    assert ramp.gyro_scale_k1 == warm.gyro_scale_k1
    assert error_spec({'error_model': 'custom'}).temperature == TemperatureSpec()


def test_the_mems_warm_up_preset_holds_its_assumed_figures():
    """25 -> 40 deg C with tau = 300 s; gyro 0.015 deg/s/K, accel 0.2 mg/K, in SI units."""
    warm = temperature_preset('mems_warm_up')
    assert (warm.profile, warm.start, warm.end, warm.tau, warm.reference) == (
        'warm_up', 25.0, 40.0, 300.0, 25.0)
    assert warm.gyro_bias_k1 == (0.015 * numpy.pi / 180.0,) * 3
    assert warm.accel_bias_k1 == (200e-6 * 9.80665,) * 3
    assert warm.gyro_scale_k1 == (300e-6,) * 3


@pytest.mark.parametrize('name', sorted(PROFILES))
def test_the_description_regenerates_the_model_bit_for_bit(name):
    """to_json, from_json, build: the same spec and the same bits; a bad field is refused."""
    spec = with_temperature(name, preset('tactical', seed=2))
    model = ImuErrorModel(spec, TIMEBASE)
    text = model.description().to_json()
    rebuilt = ErrorModelDescription.from_json(text)
    assert rebuilt.spec == spec
    block = constant_block(1, 50, 2e-3, 9.8)
    first, _ = model.apply(block, model.initial_state())
    again = rebuilt.build()
    second, _ = again.apply(block, again.initial_state())
    for field in ('measured_increments', 'measured_velocity_increments', 'temperature'):
        assert getattr(first, field).tobytes() == getattr(second, field).tobytes()
    data = json.loads(text)
    data['model']['temperature']['tau'] = -1.0
    with pytest.raises(ParameterError, match=r'temperature\.tau'):
        ErrorModelDescription.from_json(json.dumps(data))
    data['model']['temperature'] = {'oven': 1.0}
    with pytest.raises(ParameterError, match=r'temperature\.oven'):
        ErrorModelDescription.from_json(json.dumps(data))


PARAMS_FILE = """\
/**:
  ros__parameters:
    model: coning
    dt: 0.01
    gravity: 9.80665
    error_model: tactical
    error_seed: 42
    temperature:
      preset: mems_warm_up
      tau: 0.5
      gyro_bias_k1: [1.0e-4, -2.0e-4, 3.0e-4]
      accel_scale_k2: 1.0e-6
"""


def test_a_params_file_run_regenerates_from_its_two_descriptions(tmp_path):
    """
    Nested temperature: rows resolve to the preset overridden, and the run regenerates.

    The latched descriptions (quat_ref/model, quat_ref/imu_model) give the run's measurement
    bit for bit, in other blocks.
    """
    path = tmp_path / 'params.yaml'
    path.write_text(PARAMS_FILE, encoding='utf-8')
    config = resolve(read_params_file(str(path)).values)
    expected = temperature_preset('mems_warm_up').with_fields(
        {'tau': 0.5, 'gyro_bias_k1': (1.0e-4, -2.0e-4, 3.0e-4), 'accel_scale_k2': 1.0e-6})
    assert config.errors == preset('tactical', seed=42).with_terms(temperature=expected)
    t0_ns = 1_700_000_000_000_000_000
    published = [block.measured for block in config.imu_stream(t0_ns).blocks(1, 300)]
    text = config.error_model().description().to_json()
    stream = ImuStream.from_descriptions(config.description(t0_ns),
                                         ErrorModelDescription.from_json(text))
    again = [block.measured for block in stream.blocks(1, 64, block_size=7)] + [
        block.measured for block in stream.blocks(65, 236)]
    for field in ('measured_rates', 'measured_specific_force', 'gyro_bias_mean_rate',
                  'accel_bias_force_at_end', 'temperature', 'accel_temperature_scale'):
        assert (numpy.concatenate([getattr(b, field) for b in published]).tobytes()
                == numpy.concatenate([getattr(b, field) for b in again]).tobytes()), field
    # The warm-up is visible: the tick-mean temperature rises from 25 deg C towards 40.
    temperature = numpy.concatenate([b.temperature for b in published])
    assert 25.0 < temperature[0] < temperature[-1] < 40.0


def test_a_description_without_temperature_reads_with_it_off():
    """A description written before the temperature existed (no key) has it off."""
    text = ImuErrorModel(preset('navigation', seed=1), TIMEBASE).description().to_json()
    assert 'temperature' not in text
    assert ErrorModelDescription.from_json(text).spec.temperature == TemperatureSpec()
