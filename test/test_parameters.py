"""The parameter table, params-file loading and validation into a GyroConfig."""

import glob
import os

import pytest
from quat_ref_node.core import make_model, ParameterError
from quat_ref_node.parameters import (check_value, defaults, load_params_file, PARAMETERS,
                                      resolve, SPECS)

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')

#: MODEL.md section 7: the paper's cases, dt = 0.1 s for 2000 s.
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
    values = load_params_file(path)
    config = resolve(values)
    assert config.dt_ns >= 1
    make_model(config.model_name, config.model_parameters)


@pytest.mark.parametrize('name, k', sorted(PAPER_FILES.items()))
def test_paper_config_files_hold_the_papers_cases(name, k):
    """The paper files carry MODEL.md section 7's k, eta = 1, xi = 0, dt = 0.1 s, 2000 s."""
    config = resolve(load_params_file(os.path.join(CONFIG, name)))
    assert config.model_parameters == {'k1': k[0], 'k2': k[1], 'k3': k[2], 'eta': 1.0,
                                       'xi': 0.0}
    assert config.dt_ns == 100_000_000
    assert config.duration_ticks == 20_000


def test_node_section_overrides_the_wildcard_and_namespaces_match(tmp_path):
    """Entries under the node's name (namespaced or not) override those under /**."""
    path = write(tmp_path, '/**:\n  ros__parameters:\n    k1: 0.1\n    dt: 0.5\n'
                           '/robot/virtual_gyro:\n  ros__parameters:\n    k1: 0.2\n'
                           'other_node:\n  ros__parameters:\n    k1: 0.3\n')
    assert load_params_file(path) == {'k1': 0.2, 'dt': 0.5}
    assert load_params_file(path, 'other_node') == {'k1': 0.3, 'dt': 0.5}
    assert resolve(load_params_file(path)).model_parameters['k1'] == 0.2


@pytest.mark.parametrize('text, phrase', [
    ('a: [unclosed\n', 'valid YAML'),
    ('', 'a mapping of node names'),
    ('- 1\n- 2\n', 'a mapping of node names'),
    ('/**:\n  k1: 0.1\n', 'ros__parameters'),
    ('/**:\n  ros__parameters: 3\n', 'ros__parameters'),
    ('some_other_node:\n  ros__parameters:\n    k1: 0.1\n', "'virtual_gyro'"),
])
def test_bad_params_file_raises_naming_the_file(tmp_path, text, phrase):
    """A params file that is not YAML or not a ROS 2 params file raises a clear error."""
    path = write(tmp_path, text)
    with pytest.raises(ParameterError) as error:
        load_params_file(path)
    assert error.value.name == 'params file'
    assert repr(path) in str(error.value) and phrase in str(error.value)


def test_missing_params_file_raises(tmp_path):
    """A missing file raises, quoting the path and the reason."""
    path = str(tmp_path / 'nope.yaml')
    with pytest.raises(ParameterError) as error:
        load_params_file(path)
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
    assert description.build_model().parameters() == config.model_parameters
    assert description.timebase().dt_ns == 100_000_000 and description.t0_ns == 1_000
    assert description.gravity == 9.81
    assert set(defaults()) == set(SPECS)
