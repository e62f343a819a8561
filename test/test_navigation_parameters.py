"""NavigationMotion: the plain model when everything is off, descriptions, parameter checks."""

import json
import math

import numpy
import pytest
from quat_ref_node.core import ParameterError
from quat_ref_node.core.motion.models import ConingModel, PrecessionModel, ThreeFrequencyModel
from quat_ref_node.core.motion.navigation import MagneticField, NavigationMotion
from quat_ref_node.core.motion.translation import (circle, figure_eight, harmonics,
                                                   make_translation, MAX_HARMONICS, static,
                                                   vibration)

MODELS = [ThreeFrequencyModel(0.015, 0.025, 0.03, 0.6, 0.8), ConingModel(0.01, 3.0),
          PrecessionModel(0.1, -2.0, 0.5), ThreeFrequencyModel(0.048, 0.012, 0.012)]
DT_NS = 10_000_000


@pytest.mark.parametrize('model', MODELS, ids=repr)
@pytest.mark.parametrize('options', [{}, {'translation': static((5.0, -2.0, 1.0))},
                                     {'magnetic_field': MagneticField(30e-6, 1.0, -0.5)}],
                         ids=['defaults', 'offset', 'field'])
def test_everything_off_gives_the_model_bit_for_bit(model, options):
    """Increments, mean force and quaternions equal ReferenceModel's exactly, in any block."""
    gravity = 9.79
    navigation = NavigationMotion(model, gravity=gravity, **options)
    for first, count in [(0, 5), (1, 300), (123_456_789, 7), (-40, 3)]:
        block = navigation.block(first, count, DT_NS)
        increments, force = model.increments_and_mean_force(first, count, DT_NS, gravity)
        quaternion = model.quaternion_at_ticks(first, count, DT_NS)
        assert block.increments.tobytes() == increments.tobytes()
        assert block.mean_specific_force.tobytes() == force.tobytes()
        assert block.body_quaternion.tobytes() == quaternion.tobytes()
        assert block.imu_quaternion.tobytes() == quaternion.tobytes()


def test_delta_velocity_is_the_mean_force_times_dt():
    """Dv and the mean force are one integral, up to rounding."""
    navigation = NavigationMotion(ConingModel(0.2, 1.5), circle(4.0, 3.0), earth_rate=True,
                                  lever_arm=(0.1, 0.0, 0.2))
    block = navigation.block(10, 50, DT_NS)
    assert numpy.allclose(block.delta_velocity, block.mean_specific_force * 0.01, rtol=1e-15,
                          atol=1e-17)


@pytest.mark.parametrize('translation', [
    static((1.0, 2.0, 3.0)), circle(3.0, -2.0, (0.0, 1.0, 0.0)), figure_eight(5.0, 2.0, 0.3),
    vibration((1e-3, 0.0, 2e-3), (40.0, 0.0, 90.0), (0.0, 0.0, 1.0)),
    harmonics([{'frequency': 0.25, 'cos': [1.0, 0.0, 0.0], 'sin': [0.0, 2.0, 0.5]}],
              (10.0, 0.0, 0.0))], ids=lambda t: t.preset)
def test_description_round_trips_through_json(translation):
    """from_description(json(description())) regenerates the same truth bit for bit."""
    navigation = NavigationMotion(ThreeFrequencyModel(0.015, 0.025, 0.03), translation,
                                  earth_rate=True, latitude=-0.7, gravity=9.8,
                                  lever_arm=(0.5, -0.1, 0.25),
                                  mounting=(0.8, 0.0, 0.6, 0.0),
                                  magnetic_field=MagneticField(45e-6, 0.1, 1.0))
    text = json.dumps(navigation.description())
    rebuilt = NavigationMotion.from_description(json.loads(text))
    assert rebuilt.description() == navigation.description()
    assert rebuilt.translation == translation
    first, second = navigation.block(3, 20, DT_NS), rebuilt.block(3, 20, DT_NS)
    for name in first.__dataclass_fields__:
        assert getattr(first, name).tobytes() == getattr(second, name).tobytes(), name


def test_a_minimal_description_takes_the_defaults():
    """Only the rotation is required; the rest default to everything off."""
    rebuilt = NavigationMotion.from_description(
        {'rotation': {'model': 'coning', 'parameters': {'alpha': 0.1, 'omega': 1.0}}})
    assert rebuilt.description() == NavigationMotion(ConingModel(0.1, 1.0)).description()
    assert rebuilt.earth_rate_vector() == (0.0, 0.0, 0.0)


def test_the_merged_base_frequencies_are_rotation_then_translation():
    """The dimension is the rotation's plus the translation's."""
    navigation = NavigationMotion(PrecessionModel(0.2, 1.0, 0.3),
                                  vibration((1e-3,) * 3, (10.0, 20.0, 30.0)))
    assert navigation.base_frequencies() == (0.1, 0.5, 10.0, 20.0, 30.0)


CONING = ConingModel(0.1, 1.0)
BAD = [
    (lambda: NavigationMotion(CONING, latitude=2.0), 'latitude'),
    (lambda: NavigationMotion(CONING, latitude=float('nan')), 'latitude'),
    (lambda: NavigationMotion(CONING, gravity=-1.0), 'gravity'),
    (lambda: NavigationMotion(CONING, earth_rate='yes'), 'earth_rate'),
    (lambda: NavigationMotion(CONING, lever_arm=(0.0, 0.0)), 'lever_arm'),
    (lambda: NavigationMotion(CONING, lever_arm=(0.0, 5e3, 0.0)), 'lever_arm[1]'),
    (lambda: NavigationMotion(CONING, mounting=(1.0, 0.0, 0.0, 0.01)), 'mounting'),
    (lambda: NavigationMotion(CONING, mounting=(1.0, 0.0, 0.0)), 'mounting'),
    (lambda: NavigationMotion(CONING, mounting=(1.0, 0.0, None, 0.0)), 'mounting[2]'),
    (lambda: NavigationMotion('coning'), 'rotation'),
    (lambda: NavigationMotion(CONING, translation='circle'), 'translation'),
    (lambda: MagneticField(intensity=-1e-6), 'intensity'),
    (lambda: MagneticField(declination=4.0), 'declination'),
    (lambda: MagneticField(inclination=-2.0), 'inclination'),
    (lambda: static((0.0, 0.0, 2e5)), 'offset[2]'),
    (lambda: static('abc'), 'offset'),
    (lambda: circle(0.0, 1.0), 'radius'),
    (lambda: circle(-1.0, 1.0), 'radius'),
    (lambda: circle(1e-6, 1.0), 'speed'),
    (lambda: circle(1.0, math.inf), 'speed'),
    (lambda: figure_eight(-1.0, 1.0, 0.1), 'half_length'),
    (lambda: figure_eight(1.0, True, 0.1), 'half_width'),
    (lambda: figure_eight(1.0, 1.0, -0.1), 'frequency'),
    (lambda: vibration((1e-3, -1e-3, 0.0), (1.0, 1.0, 1.0)), 'amplitude[1]'),
    (lambda: vibration((1e-3,) * 3, (1.0, 1.0, 1e5)), 'frequency[2]'),
    (lambda: harmonics({'frequency': 1.0}), 'terms'),
    (lambda: harmonics([{'frequency': 1.0, 'cos': [0, 0, 0], 'sin': [0, 0, 0]}]
                       * (MAX_HARMONICS + 1)), 'terms'),
    (lambda: harmonics([{'frequency': 1.0, 'cos': [0, 0, 0]}]), 'terms[0]'),
    (lambda: harmonics([{'frequency': -1.0, 'cos': [0, 0, 0], 'sin': [0, 0, 0]}]),
     'terms[0].frequency'),
    (lambda: harmonics([{'frequency': 1.0, 'cos': [0, 0, 0], 'sin': [0, 'x', 0]}]),
     'terms[0].sin[1]'),
    (lambda: make_translation('spiral', {}), 'translation'),
    (lambda: make_translation('circle', {'radius': 1.0, 'sped': 1.0}), 'translation'),
    (lambda: NavigationMotion.from_description({}), 'rotation'),
    (lambda: NavigationMotion.from_description({'rotation': {'model': 'spin'}}), 'model'),
    (lambda: NavigationMotion.from_description(
        {'rotation': {'model': 'coning', 'parameters': {'alpha': 0.1, 'omega': 1.0}},
         'latitud': 0.1}), 'navigation description'),
    (lambda: NavigationMotion.from_description(
        {'rotation': {'model': 'coning', 'parameters': {'alpha': 0.1, 'omega': 1.0}},
         'magnetic_field': {'strength': 1.0}}), 'magnetic_field'),
]


@pytest.mark.parametrize('build, name', BAD, ids=[name for _, name in BAD])
def test_bad_parameters_raise_naming_the_parameter(build, name):
    """Each bad value raises ParameterError naming it, quoting an allowed range."""
    with pytest.raises(ParameterError) as error:
        build()
    assert error.value.name == name
    assert repr(name) in str(error.value) and error.value.allowed in str(error.value)
