"""
The sensor-error parameters: params files and ``gyro.*`` / ``accel.*`` rows into the error model.

No ROS: the rows of quat_ref_node/parameters/, :func:`read_params_file` and :func:`resolve`
give the :class:`ErrorModelSpec` the core builds from the same terms; every bad value is refused
by name, with the value quoted; ``quat_ref increments`` refuses a bad term with exit status 2
and writes nothing.
"""

from dataclasses import fields
import os

import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.errors import MAX_SEED, ParameterError
from quat_ref_node.core.imu.error_model import ImuErrorModel
from quat_ref_node.core.imu.presets import error_model_spec, preset
from quat_ref_node.core.imu.sensor_specs import AccelSpec, GyroSpec
from quat_ref_node.parameters import read_params_file, resolve

#: A params file setting terms of every shape, nested as a user writes them.
NESTED = """\
/**:
  ros__parameters:
    dt: 0.01
    gravity: 9.80665
    error_model: tactical
    error_seed: 123456789
    gyro:
      noise_density: [1.0e-5, 2.0e-5, 3.0e-5]
      bias: 1.0e-4
      misalignment: [0.0, 1.0e-3, -2.0e-3, 3.0e-4, 0.0, 5.0e-4, -6.0e-4, 7.0e-4, 0.0]
      g_sensitivity: 2.0e-5
      markov:
        sigma: [1.0e-5, 2.0e-5]
        tau: [10.0, 300.0]
      quantization: rate
      quantum: 1.0e-6
      range: 3.0
    accel:
      bias: [0.002, -0.001, 0.0]
      bias_instability: 1.0e-5
      bias_instability_tau_min: 1.0
      bias_instability_tau_max: 1000.0
      scale_factor: [1.0e-4, -2.0e-4, 3.0e-4]
      turn_on_bias_sigma: 1.0e-3
"""

#: The same terms as the core takes them.
NESTED_GYRO = {
    'noise_density': [1.0e-5, 2.0e-5, 3.0e-5], 'bias': 1.0e-4,
    'misalignment': [[0.0, 1.0e-3, -2.0e-3], [3.0e-4, 0.0, 5.0e-4], [-6.0e-4, 7.0e-4, 0.0]],
    'g_sensitivity': 2.0e-5, 'markov': [(1.0e-5, 10.0), (2.0e-5, 300.0)],
    'quantization': 'rate', 'quantum': 1.0e-6, 'range': 3.0}
NESTED_ACCEL = {
    'bias': [0.002, -0.001, 0.0], 'bias_instability': 1.0e-5, 'bias_instability_tau_min': 1.0,
    'bias_instability_tau_max': 1000.0, 'scale_factor': [1.0e-4, -2.0e-4, 3.0e-4],
    'turn_on_bias_sigma': 1.0e-3}


def write(tmp_path, text: str, name: str = 'params.yaml') -> str:
    """
    Write ``text`` to a params file and return its path.

    :param tmp_path: pytest's temporary folder.
    :param text: the YAML text.
    :param name: the file name.
    """
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def test_nested_params_file_gives_the_spec_built_from_the_same_terms(tmp_path):
    """Nested gyro: / accel: / markov: sections resolve to error_model_spec of those terms."""
    config = resolve(read_params_file(write(tmp_path, NESTED)).values)
    expected = error_model_spec('tactical', 123456789, gyro=NESTED_GYRO, accel=NESTED_ACCEL)
    assert config.errors == expected
    assert config.errors.gyro.markov[1].tau == (300.0, 300.0, 300.0)
    assert config.errors.gyro.misalignment[2] == (-6.0e-4, 7.0e-4, 0.0)
    # The pipeline the node and the CLI run is the one of that spec at the configured dt.
    model = config.error_model()
    assert model is not None and model.timebase.dt_ns == 10_000_000
    assert model.description().to_json() == ImuErrorModel(
        expected, Timebase(10_000_000)).description().to_json()


def test_a_matrix_as_nested_rows_equals_its_nine_elements(tmp_path):
    """
    Values given directly may hold a matrix as 3 rows: the same as its 9 elements row by row.

    A params file cannot (rcl refuses a list of lists), so the rows replace the file's value.
    """
    values = read_params_file(write(tmp_path, NESTED, 'flat.yaml')).values
    flat = resolve(values)
    nine = values['gyro.misalignment']
    assert len(nine) == 9
    nested = resolve({**values, 'gyro.misalignment': [nine[0:3], nine[3:6], nine[6:9]]})
    assert nested.errors == flat.errors
    with pytest.raises(ParameterError, match='a list of numbers, booleans or strings'):
        read_params_file(write(tmp_path, NESTED.replace(
            'misalignment: [0.0, 1.0e-3, -2.0e-3, 3.0e-4, 0.0, 5.0e-4, -6.0e-4, 7.0e-4, 0.0]',
            'misalignment: [[0.0, 1.0e-3, -2.0e-3], [3.0e-4, 0.0, 5.0e-4], [-6.0e-4, 7.0e-4, '
            '0.0]]'), 'rows.yaml'))


def test_a_term_overrides_only_itself_in_a_preset(tmp_path):
    """
    A preset with one gyro term: that term is the given one, every other the preset's.

    Both sensors keep the preset's other terms; the seed is the given one.
    """
    path = write(tmp_path, '/**:\n  ros__parameters:\n    error_model: tactical\n'
                           '    error_seed: 7\n    gyro:\n      noise_density: 2.9e-5\n')
    spec = resolve(read_params_file(path).values).errors
    base = preset('tactical', 7)
    assert spec.error_model == 'tactical' and spec.seed == 7
    assert spec.gyro.noise_density == (2.9e-5, 2.9e-5, 2.9e-5)
    assert base.gyro.noise_density != spec.gyro.noise_density
    for term in (spec_field.name for spec_field in fields(GyroSpec)):
        if term != 'noise_density':
            assert getattr(spec.gyro, term) == getattr(base.gyro, term), term
    assert spec.accel == base.accel
    # Unset rows (None) keep the preset: a preset alone is the preset.
    assert resolve({'error_model': 'tactical', 'error_seed': 7}).errors == base
    assert resolve({'error_model': 'tactical', 'error_seed': 7,
                    'gyro.bias': None}).errors == base


def test_custom_starts_from_every_term_off():
    """A custom model with one term has only that term on; none gives the ideal model."""
    spec = resolve({'error_model': 'custom', 'gyro.noise_density': 1.0e-4}).errors
    assert spec == error_model_spec('custom', 0, gyro={'noise_density': 1.0e-4})
    assert spec.gyro == GyroSpec(noise_density=1.0e-4) and spec.accel == AccelSpec()
    config = resolve({'error_model': 'none', 'error_seed': 99})
    assert config.errors.is_ideal and config.error_model() is None


@pytest.mark.parametrize('values, name, quoted', [
    ({'error_model': 'custom', 'gyro.noise_density': -1.0e-5}, 'gyro.noise_density',
     '-1e-05'),
    ({'error_model': 'tactical', 'accel.noise_density': [1.0e-5, -2.0e-5, 1.0e-5]},
     'accel.noise_density', '-2e-05'),
    ({'error_model': 'custom', 'gyro.markov.sigma': [1.0e-5], 'gyro.markov.tau': [0.0]},
     'gyro.markov[0].tau', '0.0'),
    ({'error_model': 'custom', 'accel.markov.sigma': [1.0e-5, 1.0e-5],
      'accel.markov.tau': [10.0, -3.0]}, 'accel.markov[1].tau', '-3.0'),
    ({'error_model': 'custom', 'gyro.bias_instability': 1.0e-6,
      'gyro.bias_instability_tau_min': 100.0, 'gyro.bias_instability_tau_max': 10.0},
     'gyro.bias_instability_tau_max', '10.0'),
    ({'error_model': 'custom', 'gyro.bias': [1.0e-3, 2.0e-3]}, 'gyro.bias',
     '[0.001, 0.002]'),
    ({'error_model': 'custom', 'accel.scale_factor': [1.0e-3, 2.0e-3, 3.0e-3, 4.0e-3]},
     'accel.scale_factor', '[0.001, 0.002, 0.003, 0.004]'),
    ({'error_model': 'custom', 'gyro.misalignment': [0.0, 1.0e-3, 2.0e-3, 3.0e-3]},
     'gyro.misalignment', '[0.0, 0.001, 0.002, 0.003]'),
    ({'error_model': 'custom', 'gyro.quantization': 'delta', 'gyro.quantum': 0.0},
     'gyro.quantum', '0.0'),
    ({'error_model': 'custom', 'accel.quantization': 'delta', 'accel.quantum': -1.0e-6},
     'accel.quantum', '-1e-06'),
    ({'error_model': 'custom', 'gyro.quantization': 'round'}, 'gyro.quantization', "'round'"),
    ({'error_model': 'military'}, 'error_model', "'military'"),
    ({'error_model': 'custom', 'gyro.markov.sigma': [1.0e-5]}, 'gyro.markov.tau', 'None'),
    ({'error_model': 'custom', 'gyro.markov.tau': [100.0]}, 'gyro.markov.sigma', 'None'),
    ({'error_model': 'custom', 'gyro.markov.sigma': [1.0e-5, 2.0e-5],
      'gyro.markov.tau': [100.0]}, 'gyro.markov.tau', '[100.0]'),
    ({'gyro.noise_density': 1.0e-5}, 'error_model', "'none'"),
    ({'error_model': 'none', 'error_seed': 3, 'accel.bias': 0.01}, 'error_model', "'none'"),
    ({'error_model': 'custom', 'gyro.bias': [1.0e-3, 'x', 2.0e-3]}, 'gyro.bias', "'x'"),
    ({'error_model': 'custom', 'gyro.markov.sigma': [1.0e-5, 'a'],
      'gyro.markov.tau': [1.0, 2.0]}, 'gyro.markov[1].sigma', "'a'"),
    ({'error_model': 'custom', 'gyro.noise_density': 'high'}, 'gyro.noise_density', "'high'"),
    ({'error_model': 'custom', 'gyro.noise_density': True}, 'gyro.noise_density', 'True'),
    ({'error_model': 'custom', 'gyro.noise_density': float('nan')}, 'gyro.noise_density',
     'nan'),
    ({'error_model': 'custom', 'error_seed': -1}, 'error_seed', '-1'),
    ({'error_model': 'custom', 'error_seed': MAX_SEED + 1}, 'error_seed', str(MAX_SEED + 1)),
    ({'error_model': 'custom', 'error_seed': 7.0}, 'error_seed', '7.0'),
])
def test_bad_values_are_refused_naming_the_parameter_and_quoting_the_value(
        values, name, quoted):
    """Each bad term, model or seed: ParameterError with the parameter's name and the value."""
    with pytest.raises(ParameterError) as raised:
        resolve(values)
    assert raised.value.name == name
    assert f'parameter {name!r} = ' in str(raised.value)
    assert quoted in str(raised.value).split(' is invalid')[0], str(raised.value)
    assert 'expected' in str(raised.value)


def test_the_extreme_seeds_are_accepted():
    """The seed range is [0, 2**63 - 1], both ends included."""
    for seed in (0, MAX_SEED):
        assert resolve({'error_model': 'custom', 'error_seed': seed,
                        'gyro.noise_density': 1.0e-5}).errors.seed == seed


def test_a_bad_term_in_a_params_file_is_refused_by_name(tmp_path):
    """A nested term in a params file is named with its dotted parameter name."""
    path = write(tmp_path, NESTED.replace('range: 3.0', 'range: -3.0'))
    with pytest.raises(ParameterError) as raised:
        resolve(read_params_file(path).values)
    assert raised.value.name == 'gyro.range'
    assert "'gyro.range' = -3.0" in str(raised.value)


@pytest.mark.parametrize('arguments, phrase', [
    (['--error-model', 'custom', '--gyro-noise-density=-1e-5'],
     "parameter 'gyro.noise_density' = -1e-05"),
    (['--error-model', 'tactical', '--gyro-bias', '1e-3,2e-3'],
     "parameter 'gyro.bias' = [0.001, 0.002]"),
    (['--error-model', 'custom', '--accel-quantization', 'delta'], "parameter 'accel.quantum'"),
    (['--error-model', 'custom', '--gyro-markov-sigma', '[1e-5]'],
     "parameter 'gyro.markov.tau' = None"),
    (['--gyro-noise-density', '1e-5'], "parameter 'error_model' = 'none'"),
    (['--error-model', 'custom', '--error-seed=-1', '--gyro-noise-density', '1e-5'],
     "parameter 'error_seed' = -1"),
])
def test_increments_with_a_bad_term_exits_2_and_writes_nothing(capsys, tmp_path, arguments,
                                                               phrase):
    """quat_ref increments: exit status 2, one line naming the parameter, no --out file."""
    out = tmp_path / 'increments.csv'
    status = main(['increments', '--dt', '0.01', '--count', '20', '--gravity', '9.80665',
                   *arguments, '--out', str(out)])
    captured = capsys.readouterr()
    assert status == 2, captured.err
    assert captured.err.startswith('quat_ref increments: error: ')
    assert phrase in captured.err and captured.err.count('\n') == 1
    assert captured.out == ''
    assert not out.exists() and os.listdir(tmp_path) == []


def test_a_negative_term_may_follow_its_option_after_a_space(capsys, tmp_path):
    """
    ``--gyro-bias -0.001,0.002,0`` is the documented X,Y,Z form of a negative bias.

    argparse takes a word starting with "-" that is not a plain negative number for an option,
    so this fails today with "argument --gyro-bias: expected one argument"; only
    ``--gyro-bias=-0.001,0.002,0`` works. Both must give the same rows.
    """
    outputs = []
    for terms in (['--gyro-bias=-0.001,0.002,0', '--gyro-rate-ramp=-1e-5'],
                  ['--gyro-bias', '-0.001,0.002,0', '--gyro-rate-ramp', '-1e-5']):
        out = tmp_path / f'bias{len(outputs)}.csv'
        status = main(['increments', '--dt', '0.01', '--count', '3', '--error-model',
                       'custom', *terms, '--out', str(out)])
        assert status == 0, capsys.readouterr().err
        outputs.append(out.read_text(encoding='utf-8'))
    assert 'gyro_bias_x' in outputs[0] and outputs[1] == outputs[0]
