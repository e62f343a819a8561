"""The parameter table, params-file loading and validation into a GyroConfig."""

import dataclasses
import glob
import os

import pytest
from quat_ref_node.core import make_model, ParameterError
from quat_ref_node.core.algebra.timebase import MAX_STAMP_NS
from quat_ref_node.parameters import (check_value, defaults, GyroConfig, ignored_parameters,
                                      MAX_PARAMS_FILE_BYTES, PARAMETERS, RATE_MULTIPLIER_SIM_ONLY,
                                      read_params_file, resolve, SPECS)

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')

#: docs/model.md §10: the paper's cases, dt = 0.1 s for 2000 s.
PAPER_FILES = {
    'paper_fig1_2.yaml': (0.015, 0.025, 0.005),
    'paper_fig3_4.yaml': (0.015, 0.025, 0.03),
    'paper_fig5_6.yaml': (0.048, 0.012, 0.012),
    'paper_fig7_8.yaml': (0.005, 0.025, 0.025),
}


def write(tmp_path, text: str) -> str:
    """
    Write ``text`` to a params file and return its path.

    :param tmp_path: pytest's temporary folder.
    :param text: the YAML text.
    """
    path = tmp_path / 'params.yaml'
    path.write_text(text, encoding='utf-8')
    return str(path)


def test_every_default_is_valid_and_inside_its_range():
    """Each row's default passes its own check; numeric defaults lie in [minimum, maximum]."""
    for spec in PARAMETERS:
        assert check_value(spec.name, spec.default) == spec.default
        if spec.minimum is not None:
            assert spec.minimum <= spec.default <= spec.maximum
        assert spec.description
    assert len(SPECS) == len(PARAMETERS)
    config = resolve({})
    assert config.model_name == 'three_frequency'
    assert config.dt_ns == 10_000_000 and config.duration_ticks == 0


@pytest.mark.parametrize('path', sorted(glob.glob(os.path.join(CONFIG, '*.yaml'))))
def test_shipped_config_files_load_and_resolve(path):
    """Every config/*.yaml is a valid params file for virtual_gyro."""
    values = read_params_file(path).values
    config = resolve(values)
    assert config.dt_ns >= 1
    make_model(config.model_name, config.model_parameters)


@pytest.mark.parametrize('name, k', sorted(PAPER_FILES.items()))
def test_paper_config_files_hold_the_papers_cases(name, k):
    """The paper files carry docs/model.md §10's k, eta = 1, xi = 0, dt = 0.1 s, 2000 s."""
    config = resolve(read_params_file(os.path.join(CONFIG, name)).values)
    assert config.model_parameters == {'k1': k[0], 'k2': k[1], 'k3': k[2], 'eta': 1.0,
                                       'xi': 0.0}
    assert config.dt_ns == 100_000_000
    assert config.duration_ticks == 20_000


def test_node_section_overrides_the_wildcard_and_namespaces_match(tmp_path):
    """Entries under the node's name (namespaced or not) override those under /**."""
    path = write(tmp_path, '/**:\n  ros__parameters:\n    k1: 0.1\n    dt: 0.5\n'
                           '/robot/virtual_gyro:\n  ros__parameters:\n    k1: 0.2\n'
                           'other_node:\n  ros__parameters:\n    k1: 0.3\n')
    assert read_params_file(path).values == {'k1': 0.2, 'dt': 0.5}
    assert read_params_file(path, 'other_node').values == {'k1': 0.3, 'dt': 0.5}
    assert resolve(read_params_file(path).values).model_parameters['k1'] == 0.2


@pytest.mark.parametrize('text, phrase', [
    ('a: [unclosed\n', 'valid YAML'),
    ('', 'a mapping of node names'),
    ('- 1\n- 2\n', 'a mapping of node names'),
    ('/**:\n  k1: 0.1\n', 'ros__parameters'),
    ('/**:\n  ros__parameters: 3\n', 'ros__parameters'),
    ('virtual_gyro:\n  ros__parameters:\n    k1: ' + '[' * 5000 + ']' * 5000 + '\n',
     'nested'),
])
def test_bad_params_file_raises_naming_the_file(tmp_path, text, phrase):
    """A params file that is not YAML or not a ROS 2 params file raises a clear error."""
    path = write(tmp_path, text)
    with pytest.raises(ParameterError) as error:
        read_params_file(path).values
    assert error.value.name == 'params file'
    assert repr(path) in str(error.value) and phrase in str(error.value)


@pytest.mark.parametrize('data, phrase', [
    (b'virtual_gyro:\n  ros__parameters:\n    frame_id: \xff\xfe\n', 'UTF-8 text (byte 0xff'),
    (b'#' * (MAX_PARAMS_FILE_BYTES + 1), f'at most {MAX_PARAMS_FILE_BYTES} bytes'),
])
def test_binary_or_huge_params_files_are_refused_before_parsing(tmp_path, data, phrase):
    """Non-UTF-8 bytes and files over the size limit: ParameterError, not a traceback."""
    path = tmp_path / 'params.yaml'
    path.write_bytes(data)
    with pytest.raises(ParameterError) as error:
        read_params_file(str(path))
    assert error.value.name == 'params file' and phrase in str(error.value)


def test_a_file_without_a_section_for_the_node_says_so(tmp_path):
    """Nothing applies: the values are empty and the note names the node and the sections."""
    section = read_params_file(write(tmp_path, 'other_node:\n  ros__parameters:\n    k1: 1\n'))
    assert section.values == {} and section.matched == ()
    assert "no section for node 'virtual_gyro' (its sections: other_node)" in section.note()
    assert read_params_file(write(tmp_path, '/**:\n  ros__parameters: {k1: 1}\n')).note() is None


def test_nested_parameters_get_dotted_names_as_rcl_gives_them(tmp_path):
    """``gyro: {noise: 1}`` under ros__parameters is the parameter ``gyro.noise``."""
    path = write(tmp_path, 'virtual_gyro:\n  ros__parameters:\n    dt: 0.5\n    gyro:\n'
                 '      noise: 1.0\n      bias: {x: 2}\n')
    assert read_params_file(path).values == {'dt': 0.5, 'gyro.noise': 1.0, 'gyro.bias.x': 2}


def test_ignored_parameters_name_typos_and_other_models_parameters():
    """A typo gets the closest name; a three_frequency rate is ignored by the coning model."""
    notes = ignored_parameters(['dtt', 'k1', 'alpha', 'use_sim_time', 'qos_overrides./x.depth',
                                'zzzz'], 'coning', SPECS)
    assert notes == ['dtt (not a parameter of virtual_gyro; did you mean dt?)',
                     'k1 (a parameter of model three_frequency, not of coning)',
                     'zzzz (not a parameter of virtual_gyro)']
    assert ignored_parameters(['k1', 'dt'], 'three_frequency', SPECS) == []


def test_missing_params_file_raises(tmp_path):
    """A missing file raises, quoting the path and the reason."""
    path = str(tmp_path / 'nope.yaml')
    with pytest.raises(ParameterError) as error:
        read_params_file(path).values
    assert repr(path) in str(error.value) and 'No such file' in str(error.value)


@pytest.mark.parametrize('name, value', [
    ('k1', float('nan')), ('k2', float('inf')), ('k3', '0.1'), ('eta', True), ('xi', None),
    ('dt', 0.0), ('dt', -0.01), ('dt', 20.0), ('dt', 'fast'),
    ('gravity', -9.8), ('gravity', float('nan')),
    ('start_time_ns', 1.5), ('start_time_ns', -2), ('start_time_ns', True),
    ('qos_depth', 0), ('qos_depth', 10.0),
    ('model', 'nope'), ('clock_mode', 'fast'), ('qos_reliability', 1),
    ('frame_id', ''), ('frame_id', 7),
    ('rate_multiplier', -1.0), ('duration', -1.0),
    ('no_such_parameter', 1.0),
])
def test_bad_value_raises_naming_parameter_value_and_range(name, value):
    """Each bad value raises ParameterError naming it, quoting the value and the range."""
    with pytest.raises(ParameterError) as error:
        resolve({name: value})
    assert error.value.name == name
    assert repr(name) in str(error.value) and repr(value) in str(error.value)
    assert 'expected' in str(error.value)


@pytest.mark.parametrize('name', ['frame_id', 'reference_frame_id'])
@pytest.mark.parametrize('value', ['/imu_link', 'imu link', '', 'imu\tlink', 7])
def test_frame_ids_tf2_refuses_are_refused(name, value):
    """tf2 refuses a leading slash and white space; the error names the rule."""
    with pytest.raises(ParameterError) as error:
        resolve({name: value})
    assert error.value.name == name and 'tf2 frame id' in str(error.value)
    assert getattr(resolve({name: 'base_link/imu'}), name) == 'base_link/imu'


def test_a_run_whose_last_stamp_does_not_fit_a_ros_message_is_refused():
    """builtin_interfaces/Time has int32 seconds: t0 and the last tick must be <= 2**31 s."""
    with pytest.raises(ParameterError) as error:
        resolve({'start_time_ns': 4611686018427387904})
    assert error.value.name == 'start_time_ns' and str(MAX_STAMP_NS) in str(error.value)
    with pytest.raises(ParameterError) as error:
        resolve({'start_time_ns': MAX_STAMP_NS - 10**9, 'duration': 1.5, 'dt': 0.5})
    assert error.value.name == 'duration' and 'at most 1.0 s' in str(error.value)
    fits = resolve({'start_time_ns': MAX_STAMP_NS - 10**9, 'duration': 1.0, 'dt': 0.5})
    assert fits.start_time_ns + fits.duration_ticks * fits.dt_ns <= MAX_STAMP_NS
    with pytest.raises(ParameterError):
        resolve({'start_time_ns': MAX_STAMP_NS + 1})


def test_boolean_parameters_take_only_booleans():
    """The boolean backpressure is true or false, not 1 or "yes"."""
    assert resolve({'backpressure': False}).backpressure is False
    for value in (1, 'yes', None):
        with pytest.raises(ParameterError) as error:
            resolve({'backpressure': value})
        assert 'true or false' in str(error.value)


def test_cross_field_rules():
    """eta^2 + xi^2 must be 1; a duration must cover at least one tick."""
    with pytest.raises(ParameterError) as error:
        resolve({'eta': 0.6, 'xi': 0.6})
    assert error.value.name == 'eta, xi'
    with pytest.raises(ParameterError) as error:
        resolve({'dt': 0.01, 'duration': 0.004})
    assert error.value.name == 'duration' and '0.004' in str(error.value)
    assert 'at least one tick' in str(error.value)
    assert resolve({'dt': 0.01, 'duration': 0.006}).duration_ticks == 1
    assert resolve({'dt': 0.1, 'duration': 2000.0}).duration_ticks == 20_000


def test_config_description_rebuilds_the_same_model():
    """GyroConfig.description() carries everything to rebuild the model and its timing."""
    config = resolve({'k1': 0.048, 'k2': 0.012, 'k3': 0.012, 'dt': 0.1, 'gravity': 9.81})
    description = config.description(1_000)
    assert description.build_model() == config.model
    assert config.model.parameters() == config.model_parameters
    assert description.timebase().dt_ns == 100_000_000 and description.t0_ns == 1_000
    assert description.gravity == 9.81
    assert set(defaults()) == set(SPECS)


def test_gyro_config_takes_its_defaults_from_the_table():
    """No default in GyroConfig: a field named as a row holds that row's checked value."""
    config = resolve({})
    assert [field.name for field in dataclasses.fields(GyroConfig)
            if field.default is not dataclasses.MISSING
            or field.default_factory is not dataclasses.MISSING] == []
    rows = [field.name for field in dataclasses.fields(GyroConfig)
            if field.name in SPECS and field.name != 'model']
    assert len(rows) >= 15
    assert {name: getattr(config, name) for name in rows} == {name: SPECS[name].default
                                                              for name in rows}
    assert config.model_name == SPECS['model'].default
    assert config.linger_s == SPECS['linger'].default


@pytest.mark.parametrize('clock_mode', ['wall', 'sim', 'ros'])
def test_rate_multiplier_applies_only_in_sim_mode(clock_mode):
    """Only sim mode paces at rate_multiplier and takes a new one; the others give the reason."""
    config = resolve({'clock_mode': clock_mode, 'rate_multiplier': 4.0})
    sim = clock_mode == 'sim'
    assert config.pacing_multiplier == (4.0 if sim else 1.0)
    assert config.refused_change('rate_multiplier') == (None if sim else RATE_MULTIPLIER_SIM_ONLY)
    assert config.refused_change('linger') is None
