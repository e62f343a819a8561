"""Model construction, validation messages, degenerate parameters and model descriptions."""

import json
import math

import numpy
import pytest
from quat_ref_node.core import make_model, MODELS, ParameterError, ThreeFrequencyModel
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.motion.models import MAX_RATE, model_parameter_names

BAD_REALS = [float('nan'), float('inf'), -float('inf'), '0.1', True, False, None, 1j,
             [0.1], 2 * MAX_RATE]


def assert_names(error: ParameterError, name: str, value: object) -> None:
    """
    Assert that the message names the parameter, quotes the value and states a range.

    :param error: the raised error.
    :param name: the parameter's name.
    :param value: the rejected value.
    """
    message = str(error)
    assert error.name == name
    assert repr(name) in message
    assert repr(value) in message
    assert 'expected' in message and error.allowed in message


@pytest.mark.parametrize('name', ['k1', 'k2', 'k3', 'eta', 'xi'])
@pytest.mark.parametrize('value', BAD_REALS)
def test_bad_model_parameter_raises_naming_it(name, value):
    """NaN, inf, strings, bools, None, complex, lists and huge rates are refused."""
    if name in ('eta', 'xi') and value == 2 * MAX_RATE:
        value = 1.5  # outside [-1, 1]
    parameters = {'k1': 0.01, 'k2': 0.02, 'k3': 0.03, name: value}
    with pytest.raises(ParameterError) as error:
        ThreeFrequencyModel(**parameters)
    assert_names(error.value, name, value)
    assert 'rad/s' in error.value.allowed or name in ('eta', 'xi')


@pytest.mark.parametrize('eta, xi', [(0.6, 0.6), (1.0, 0.1), (0.0, 0.0),
                                     (1.0 - 2e-9, 0.0), (math.sqrt(0.5), math.sqrt(0.5) + 2e-9)])
def test_eta_xi_off_the_unit_circle_are_refused(eta, xi):
    """|eta^2 + xi^2 - 1| > 1e-9 raises, naming both and quoting the sum."""
    with pytest.raises(ParameterError) as error:
        ThreeFrequencyModel(0.01, 0.02, 0.03, eta, xi)
    assert error.value.name == 'eta, xi'
    assert repr((eta, xi)) in str(error.value)
    assert '1e-9' in str(error.value)
    assert repr(eta ** 2 + xi ** 2) in str(error.value)


def test_eta_xi_within_tolerance_are_accepted():
    """Values on the unit circle up to 1e-9 (e.g. from a YAML file) are accepted."""
    for eta, xi in [(1.0, 0.0), (0.0, -1.0), (0.6, 0.8), (-0.6, 0.8 + 5e-10),
                    (math.cos(2.0), math.sin(2.0))]:
        ThreeFrequencyModel(0.01, 0.02, 0.03, eta, xi)


def test_unknown_model_name_lists_the_known_ones():
    """make_model('nope') raises naming 'model' and listing the models."""
    with pytest.raises(ParameterError) as error:
        make_model('nope', {})
    assert_names(error.value, 'model', 'nope')
    assert 'three_frequency' in str(error.value)


def test_make_model_takes_its_own_parameters_and_defaults_the_rest():
    """Extra parameters (dt, gravity, ...) are ignored; eta and xi default to 1 and 0."""
    model = make_model('three_frequency', {'k1': 1, 'k2': numpy.float32(0.5),
                                           'k3': numpy.int64(-2), 'dt': 0.01, 'gravity': 9.8})
    assert model.parameters() == {'k1': 1.0, 'k2': 0.5, 'k3': -2.0, 'eta': 1.0, 'xi': 0.0}
    assert all(type(v) is float for v in model.parameters().values())
    assert list(model_parameter_names('three_frequency')) == ['k1', 'k2', 'k3', 'eta', 'xi']
    assert MODELS['three_frequency'] is ThreeFrequencyModel
    assert repr(model).startswith('ThreeFrequencyModel(k1=1.0, ')
    with pytest.raises(TypeError):
        make_model('three_frequency', {'k1': 0.1})  # k2, k3 have no default


def test_all_rates_zero_is_rest():
    """With k = 0: identity forever, zero rate, zero increments, +g on z."""
    model = make_model('three_frequency', {'k1': 0.0, 'k2': 0.0, 'k3': 0.0})
    times = numpy.array([0.0, 1.0, 1e6])
    numpy.testing.assert_array_equal(model.quaternion(times), [[1.0, 0.0, 0.0, 0.0]] * 3)
    numpy.testing.assert_array_equal(model.angular_velocity(times), numpy.zeros((3, 3)))
    numpy.testing.assert_array_equal(model.increments(1, 5, 1000), numpy.zeros((5, 3)))
    numpy.testing.assert_allclose(model.mean_specific_force(1, 2, 1000, 9.8),
                                  [[0.0, 0.0, 9.8]] * 2, rtol=4e-16, atol=0)


def test_single_rate_is_a_plain_spin():
    """k1 alone, eta = 1: Lambda = (cos k1 t, 0, 0, sin k1 t), a spin at 2 k1 about z."""
    k1 = 0.3
    model = make_model('three_frequency', {'k1': k1, 'k2': 0.0, 'k3': 0.0})
    t = numpy.linspace(0.0, 50.0, 101)
    expected = numpy.stack([numpy.cos(k1 * t), 0 * t, 0 * t, numpy.sin(k1 * t)], axis=1)
    numpy.testing.assert_allclose(model.quaternion(t), expected, rtol=0, atol=1e-15)
    numpy.testing.assert_allclose(model.angular_velocity(t), [[0.0, 0.0, 2 * k1]] * 101,
                                  rtol=0, atol=1e-15)
    numpy.testing.assert_allclose(model.increments(1, 4, 10**9), [[0.0, 0.0, 2 * k1]] * 4,
                                  rtol=1e-15, atol=1e-16)


@pytest.mark.parametrize('name, parameters, tilt_about_y', [
    ('three_frequency', {'k1': 0.3, 'k2': -0.2, 'k3': 0.1, 'eta': 0.6, 'xi': 0.8}, 0.0),
    ('three_frequency', {'k1': 0.048, 'k2': 0.012, 'k3': 0.012, 'eta': 0.0, 'xi': 1.0}, 0.0),
    ('coning', {'alpha': 0.7, 'omega': 5.0}, 0.7),
    ('precession', {'omega_p': 0.5, 'omega_s': 6.0, 'theta': 0.3}, 0.3),
    ('precession', {'omega_p': 0.5, 'omega_s': 6.0, 'theta': 0.0}, 0.0),
])
def test_attitude_at_tick_0(name, parameters, tilt_about_y):
    """Lambda(0): identity for three_frequency; a tilt by alpha / theta about y otherwise."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_rotvec([0.0, tilt_about_y, 0.0]).as_quat()
    model = make_model(name, parameters)
    numpy.testing.assert_allclose(model.quaternion_at_ticks(0, 1, 10_000_000), [[w, x, y, z]],
                                  rtol=0, atol=1e-16)


def test_vectorized_shapes():
    """A scalar time gives one row; N times give N rows."""
    model = make_model('three_frequency', {'k1': 0.1, 'k2': 0.2, 'k3': 0.3})
    assert model.quaternion(1.0).shape == (1, 4)
    assert model.angular_velocity(numpy.zeros(7)).shape == (7, 3)
    assert model.specific_force([0.0, 1.0], 9.8).shape == (2, 3)
    assert model.increments(1, 9, 1000).shape == (9, 3)
    assert model.quaternion_at_ticks(0, 5, 1000).shape == (5, 4)


def test_description_round_trips_exactly_and_rebuilds_the_model():
    """to_json / from_json keep every float bit for bit; the rebuilt model agrees exactly."""
    parameters = {'k1': 0.1 + 1e-17, 'k2': -1 / 3, 'k3': math.pi / 100, 'eta': 0.6,
                  'xi': 0.8}
    description = ModelDescription('three_frequency', parameters, dt_ns=2_500_000,
                                   t0_ns=1_700_000_000_000_000_000, gravity=9.80665,
                                   package_version='test')
    again = ModelDescription.from_json(description.to_json())
    assert again == description
    original = make_model('three_frequency', parameters)
    rebuilt = again.build_model()
    numpy.testing.assert_array_equal(rebuilt.increments(1, 100, again.dt_ns),
                                     original.increments(1, 100, 2_500_000))
    assert again.timebase().t0_ns == 1_700_000_000_000_000_000


@pytest.mark.parametrize('text, name', [
    ('not json', 'model description'),
    ('[1, 2]', 'model description'),
    ('{"format": "other"}', 'model description'),
    (json.dumps({'format': 'quat_ref_node/model', 'format_version': 99}), 'format_version'),
    (json.dumps({'format': 'quat_ref_node/model', 'format_version': 1}), 'model description'),
    (json.dumps({'format': 'quat_ref_node/model', 'format_version': 1, 'model': 'nope',
                 'parameters': {}, 'dt_ns': 1, 't0_ns': 0}), 'model'),
    (json.dumps({'format': 'quat_ref_node/model', 'format_version': 1,
                 'model': 'three_frequency', 'parameters': {'k1': 1, 'k2': 0, 'k3': 0},
                 'dt_ns': 0, 't0_ns': 0}), 'dt_ns'),
    (json.dumps({'format': 'quat_ref_node/model', 'format_version': 1,
                 'model': 'three_frequency', 'parameters': {'k1': 1, 'k2': 0, 'k3': 0},
                 'dt_ns': 1, 't0_ns': 0, 'gravity': 'heavy'}), 'gravity'),
    (json.dumps({'format': 'quat_ref_node/model', 'format_version': 1,
                 'model': 'three_frequency', 'parameters': {'k1': 1, 'k2': 0, 'k3': 0},
                 'dt_ns': 1, 't0_ns': 0, 'package_version': 3}), 'package_version'),
])
def test_bad_description_raises_parameter_error(text, name):
    """A malformed description raises ParameterError naming what is wrong."""
    with pytest.raises(ParameterError) as error:
        ModelDescription.from_json(text)
    assert error.value.name == name


def test_eta_xi_near_the_unit_circle_give_a_unit_quaternion():
    """Inputs accepted within 1e-9 of the circle are used scaled onto it: |q| = 1 to rounding."""
    rounded = 0.7071067812  # 1/sqrt(2) to 10 digits: eta^2 + xi^2 - 1 = 2.4e-10
    model = make_model('three_frequency', {'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'eta': rounded,
                                           'xi': rounded})
    exact = make_model('three_frequency', {'k1': 0.3, 'k2': -0.2, 'k3': 0.5,
                                           'eta': math.sqrt(0.5), 'xi': math.sqrt(0.5)})
    times = numpy.linspace(0.0, 1000.0, 501)
    norms = numpy.linalg.norm(model.quaternion(times), axis=1)
    assert numpy.max(numpy.abs(norms - 1.0)) < 4 * numpy.finfo(float).eps
    numpy.testing.assert_allclose(model.quaternion(times), exact.quaternion(times), atol=1e-15)
    assert model.parameters()['eta'] == rounded  # the description keeps what was given
