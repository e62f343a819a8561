"""
The one declarative table of parameters, shared by the node, the CLI and the bag writer.

No ROS imports: the node turns each row into a ``ParameterDescriptor``; the CLI and the bag
writer read the same ROS 2 params files with :func:`read_params_file`.
"""

import array
from dataclasses import dataclass
import difflib
import math
import os
from typing import (Any, Callable, Collection, Dict, Iterable, List, Mapping, Optional, Tuple,
                    Type, TYPE_CHECKING)

import yaml

from . import __version__
from .core.algebra.rotation import from_roll_pitch_yaw
from .core.algebra.timebase import MAX_STAMP_NS, NS_PER_S, ns_to_seconds, seconds_to_ns, Timebase
from .core.errors import MAX_SEED, ParameterError, ParamsFileError, require_int, require_real
from .core.imu.error_spec import (AccelSpec, error_model_spec, ERROR_MODELS, ErrorModelSpec,
                                  GyroSpec, MagSpec, MAX_MARKOV_PROCESSES, TERM_MEANINGS,
                                  term_shape, term_unit)
from .core.imu.stream import ImuStream
from .core.motion.description import ModelDescription
from .core.motion.models import (GRAVITY, make_model, model_parameter_names, ModelParameter,
                                 MODELS, ReferenceModel, ThreeFrequencyModel)
from .core.motion.navigation import (DECLINATION, FIELD_INTENSITY, IDENTITY, INCLINATION, LATITUDE,
                                     MagneticField, MAX_LEVER_ARM, NavigationMotion)
from .core.motion.translation import (checked_vector, make_translation, MAX_DISTANCE,
                                      MAX_HARMONICS, PRESET_PARAMETERS, PRESETS)

if TYPE_CHECKING:
    from .core.imu.error_model import ImuErrorModel

#: A params file larger than this is refused before it is parsed (a real one is < 10 kB).
MAX_PARAMS_FILE_BYTES = 1 << 20
#: Parameters every rclpy node declares itself; they change nothing the package computes.
ROS_NODE_PARAMETERS = ('use_sim_time', 'start_type_description_service')
#: Prefix of rclpy's standard QoS override parameters.
QOS_OVERRIDES_PREFIX = 'qos_overrides.'


def require_frame_id(name: str, value: Any) -> str:
    """
    Return ``value`` if tf2 accepts it as a frame id, or raise :class:`ParameterError`.

    tf2 refuses a leading ``/`` and names with white space; an empty name is no frame.

    :param name: the parameter's name.
    :param value: the candidate frame id.
    """
    if (not isinstance(value, str) or not value or value.startswith('/')
            or any(character.isspace() or not character.isprintable() for character in value)):
        raise ParameterError(name, value, 'a tf2 frame id: non-empty, no leading "/", no white '
                             'space (e.g. imu_link)')
    return value


@dataclass(frozen=True)
class ParameterSpec:
    """
    One parameter: name, default, meaning and allowed values.

    :param name: the ROS parameter name.
    :param default: the default value; its Python type fixes the ROS parameter type. None: the
        parameter is unset unless given (any type; ``check`` converts it), e.g. an error term
        that keeps its preset's value.
    :param description: what it means, with its unit.
    :param minimum: the smallest allowed number, or None.
    :param maximum: the largest allowed number, or None.
    :param choices: the allowed strings, or empty.
    :param read_only: True for structural parameters that cannot change after start-up.
    :param check: for a string row, a stricter check ``check(name, value) -> value`` than
        "non-empty", with its phrase in ``rule``.
    :param rule: the phrase of ``check``.
    """

    name: str
    default: Any
    description: str
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    choices: Tuple[str, ...] = ()
    read_only: bool = True
    check: Optional[Callable[[str, Any], Any]] = None
    rule: str = ''

    def allowed(self) -> str:
        """Return the allowed range as a phrase."""
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        if self.default is None:
            return self.rule
        if isinstance(self.default, bool):
            return 'true or false'
        if isinstance(self.default, list):
            return self.rule
        if isinstance(self.default, str):
            return self.rule or 'a non-empty string'
        low = '-inf' if self.minimum is None else repr(self.minimum)
        high = 'inf' if self.maximum is None else repr(self.maximum)
        kind = 'an integer' if isinstance(self.default, int) else 'a finite number'
        return f'{kind} in [{low}, {high}]'

    @classmethod
    def of(cls, row: ModelParameter, description: str) -> 'ParameterSpec':
        """
        Return the node's row of a core parameter: its name, default and range.

        :param row: the core's parameter.
        :param description: its meaning for the node's users.
        """
        return cls(row.name, row.default, description, row.minimum, row.maximum)


def model_rows(model: Type[ReferenceModel]) -> Tuple[ParameterSpec, ...]:
    """
    Return the node's rows of a model's parameters, each described as ``'model: meaning.'``.

    :param model: the model class.
    """
    return tuple(ParameterSpec.of(row, f'{model.name}: {row.meaning()}.')
                 for row in model.parameter_table)


# --- The sensor-error terms as ROS parameters: gyro.<term>, accel.<term> and mag.<term>.
# A ROS parameter holds a number, a string or a flat array, so a vector term is a number (every
# axis) or [x, y, z], a matrix term a number (every free element) or its 9 elements row by row,
# and the Gauss-Markov list two arrays gyro.markov.sigma and gyro.markov.tau (one value per
# process, the same on every axis). Other parameters may share the mag. prefix (the field
# itself, e.g. mag.intensity): only the term rows below are error terms.

#: The sensors of the error model and their terms' classes.
ERROR_SENSORS = (('gyro', GyroSpec), ('accel', AccelSpec), ('mag', MagSpec))
MARKOV_KEYS = ('sigma', 'tau')
_SHAPE_RULES = {
    'vector': 'a number (every axis) or [x, y, z]',
    'matrix': 'a number (every free element) or 9 numbers, row by row',
    'markov': f'a number or a list of at most {MAX_MARKOV_PROCESSES}, one per process',
}


def _shape_rule(shape: str, term: str, modes: Tuple[str, ...]) -> str:
    # The soft-iron matrix reads a number as s I, the quantization word is one of its modes.
    if shape == 'choice':
        return 'one of ' + ', '.join(modes)
    if term == 'soft_iron':
        return 'a number s (s I) or 9 numbers, row by row'
    return _SHAPE_RULES[shape]


def _numbers(value: Any) -> Optional[List[Any]]:
    # The elements of a ROS array (rclpy gives array.array), a list or a tuple; None otherwise.
    if isinstance(value, (array.array, list, tuple)):
        return list(value)
    return None


def _term_value(shape: str, rule: str, modes: Tuple[str, ...]) -> Callable[[str, Any], Any]:
    # The check of one term row: converts the ROS form to the error model's, which then
    # validates the values themselves (ranges, units) with the same parameter name.
    def convert(name: str, value: Any) -> Any:
        if shape == 'choice':
            if value not in modes:
                raise ParameterError(name, value, rule)
            return value
        elements = _numbers(value)
        if elements is None:
            if isinstance(value, (bool, str)):
                raise ParameterError(name, value, rule)
            # A number: validated by the error model; one Gauss-Markov process is a list of 1.
            return [value] if shape == 'markov' else value
        if shape == 'markov':
            if len(elements) > MAX_MARKOV_PROCESSES:
                raise ParameterError(name, value, rule)
            return elements
        if len(elements) == 1:
            return elements[0]
        if shape == 'vector' and len(elements) == 3:
            return elements
        if shape == 'matrix' and len(elements) == 9:
            return [elements[0:3], elements[3:6], elements[6:9]]
        if shape == 'matrix' and len(elements) == 3 and all(_numbers(row) for row in elements):
            return [_numbers(row) for row in elements]  # nested lists, from YAML read directly
        raise ParameterError(name, value, rule)
    return convert


def _error_term_rows() -> Tuple[ParameterSpec, ...]:
    unset = "unset: the error_model preset's value (off with custom)"
    rows = []
    for sensor, kind in ERROR_SENSORS:
        modes = kind.quantization_modes
        for term in kind.term_names():
            shape = term_shape(term)
            unit = term_unit(sensor, term)
            rule = _shape_rule(shape, term, modes)
            check = _term_value(shape, rule, modes)
            meaning = f'{sensor} error: {TERM_MEANINGS[term]}'
            if shape != 'markov':
                rows.append(ParameterSpec(
                    f'{sensor}.{term}', None, meaning + (f', {unit}' if unit else '')
                    + f'; {unset}.', check=check, rule=rule))
                continue
            sigma, tau = (f'{sensor}.markov.{key}' for key in MARKOV_KEYS)
            rows += [
                ParameterSpec(sigma, None, f'{meaning}: their stationary standard deviations, '
                              f'{unit}; as many as {tau}; {unset}.', check=check, rule=rule),
                ParameterSpec(tau, None, f'{meaning}: their correlation times, s; as many as '
                              f'{sigma}; {unset}.', check=check, rule=rule)]
    return tuple(rows)


ERROR_PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('error_model', 'none', 'Sensor errors on top of the exact truth: none (the '
                  'exact values), custom (only the gyro.*, accel.* and mag.* error terms '
                  'given), or a preset to start from (its terms overridden by those given); see '
                  'docs/sensor_errors.md.', choices=ERROR_MODELS),
    ParameterSpec('error_seed', 0, 'Seed of every sensor-error draw: the same seed gives the '
                  'same errors at every tick, whatever the block size or the machine.', 0,
                  MAX_SEED),
    *_error_term_rows(),
)
#: The names of the error-term rows (``gyro.noise_density``, ``mag.hard_iron``, ...).
ERROR_TERM_NAMES = frozenset(row.name for row in ERROR_PARAMETERS
                             if row.name not in ('error_model', 'error_seed'))


def error_spec(checked: Mapping[str, Any]) -> ErrorModelSpec:
    """
    Return the error model of checked parameter values (``error_model``, the seed, the terms).

    :param checked: values by parameter name, each converted by its row; term rows may be None
        (unset) or absent; names that are not error terms are ignored.
    :raises ParameterError: naming the term, its value and the allowed range, or
        ``error_model`` when terms are given with ``none``.
    """
    terms: Dict[str, Dict[str, Any]] = {}
    for sensor, _ in ERROR_SENSORS:
        prefix = f'{sensor}.'
        # mag.intensity, mag.declination and mag.inclination are the field, not error terms.
        given = {name[len(prefix):]: value for name, value in checked.items()
                 if name.startswith(prefix) and name in ERROR_TERM_NAMES and value is not None}
        sigma, tau = (given.pop(f'markov.{key}', None) for key in MARKOV_KEYS)
        if sigma is None and tau is not None:
            raise ParameterError(f'{prefix}markov.sigma', sigma, f'as many values as '
                                 f'{prefix}markov.tau ({len(tau)})')
        if sigma is not None and (tau is None or len(tau) != len(sigma)):
            raise ParameterError(f'{prefix}markov.tau', tau, f'as many values as '
                                 f'{prefix}markov.sigma ({len(sigma)})')
        if sigma is not None:
            given['markov'] = list(zip(sigma, tau))
        terms[sensor] = given
    return error_model_spec(checked.get('error_model', 'none'), checked.get('error_seed', 0),
                            gyro=terms['gyro'], accel=terms['accel'], mag=terms['mag'])


# --- Navigation-grade truth (docs/model.md §15): Earth rate, translation, lever arm, mounting,
# magnetometer. A ROS parameter holds a number or a flat array, so a vector is [x, y, z] and
# the harmonics preset's terms are one flat array, 7 numbers per term.

#: The vector rows, name -> (meaning, low, high, unit, the elements).
_VECTOR_ROWS = {
    'position_offset': ('Constant offset of the body reference point, reference frame (ENU), '
                        'added to the translation preset', -MAX_DISTANCE, MAX_DISTANCE, 'm',
                        '[x, y, z]'),
    'lever_arm': ("The IMU's position from the body reference point, body frame",
                  -MAX_LEVER_ARM, MAX_LEVER_ARM, 'm', '[x, y, z]'),
    'mounting_rpy': ('Mounting of the IMU in the body: the orientation of frame_id in '
                     'body_frame_id as fixed-axis roll, pitch, yaw (as tf2 setRPY, a URDF '
                     "joint's rpy or static_transform_publisher)", -2.0 * math.pi,
                     2.0 * math.pi, 'rad', '[roll, pitch, yaw]'),
}
#: Numbers per term of translation.terms: frequency, cos x, y, z, sin x, y, z.
TERM_NUMBERS = 7
#: The translation presets' parameters as rows ``translation.<name>`` (the preset's offset is
#: position_offset): name -> meaning, with the unit and range.
TRANSLATION_MEANINGS = {
    'radius': 'circle: radius R, m, in (0, 1e5]',
    'speed': 'circle: speed V along the circle, m/s, positive counterclockwise seen from '
             'above; |V| / R at most 1e4 rad/s',
    'half_length': 'figure_eight: half the extent along x (east), m, in [0, 1e5]',
    'half_width': 'figure_eight: half the extent along y (north), m, in [0, 1e5]',
    'frequency': 'figure_eight: w, rad/s, in [0, 5e3]; vibration: [wx, wy, wz], rad/s, each '
                 'in [0, 1e4]',
    'amplitude': 'vibration: [ax, ay, az], m, each in [0, 1e5]',
    'terms': f'harmonics: {TERM_NUMBERS} numbers per term, frequency f (rad/s, in [0, 1e4]), '
             'then cos amplitudes x, y, z and sin amplitudes x, y, z (m), for '
             'cos(f t) and sin(f t); at most 16 terms',
}
#: The magnetic field rows (the only navigation rows under mag.; the mag.* error terms are the
#: error model's).
MAGNETIC_FIELD_ROWS = {'mag.intensity': FIELD_INTENSITY, 'mag.declination': DECLINATION,
                       'mag.inclination': INCLINATION}


def _vector_check(low: float, high: float, unit: str) -> Callable[[str, Any], Any]:
    def check(name: str, value: Any) -> Any:
        elements = _numbers(value)
        return list(checked_vector(name, value if elements is None else elements, low, high,
                                   unit))
    return check


def _numbers_check(rule: str) -> Callable[[str, Any], Any]:
    # A translation row: a number or an array, converted to a number or a list; the preset
    # checks the values and the shape it needs.
    def check(name: str, value: Any) -> Any:
        elements = _numbers(value)
        if elements is None:
            if isinstance(value, (bool, str)) or not isinstance(value, (int, float)):
                raise ParameterError(name, value, rule)
            return value
        if any(isinstance(v, (bool, str)) for v in elements):
            raise ParameterError(name, value, rule)
        return elements
    return check


def _preset_default(preset: str, name: str) -> Any:
    function = PRESETS[preset]
    names = PRESET_PARAMETERS[preset]
    return function.__defaults__[names.index(name) - (len(names) - len(function.__defaults__))]


def _as_text(value: Any) -> str:
    if isinstance(value, tuple):
        return repr(list(value)) if value else 'none'
    return repr(value)


def _translation_rows() -> Tuple[ParameterSpec, ...]:
    rows = []
    for name, meaning in TRANSLATION_MEANINGS.items():
        presets = [preset for preset, names in PRESET_PARAMETERS.items() if name in names]
        defaults = [f'{preset} {_as_text(_preset_default(preset, name))}' for preset in presets]
        rule = 'a number or an array of numbers (' + meaning.split(':')[0] + ')'
        rows.append(ParameterSpec(
            f'translation.{name}', None, f'Translation preset parameter, {meaning}; unset: the '
            f"preset's default ({', '.join(defaults)}).", check=_numbers_check(rule), rule=rule))
    return tuple(rows)


NAVIGATION_PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('earth_rate', False, 'Rotate the reference frame with the Earth: an '
                  'Earth-fixed ENU frame (x east, y north, z up) at latitude, so the gyro also '
                  'measures the Earth rate 7.2921150e-5 rad/s and the accelerometer the '
                  'Coriolis and centripetal terms (docs/model.md §15).'),
    ParameterSpec.of(LATITUDE, 'Geodetic latitude of the local tangent frame, rad, in '
                     '[-pi/2, pi/2]; used with earth_rate.'),
    ParameterSpec('translation', 'none', 'Path of the body reference point in the reference '
                  'frame: none (at rest at position_offset), circle, figure_eight, vibration, '
                  'harmonics; their parameters are the translation.* rows (docs/model.md §15).',
                  choices=tuple(PRESETS)),
    *_translation_rows(),
    *(ParameterSpec(name, [0.0, 0.0, 0.0], f'{meaning}: {axes}, {unit}, each in '
                    f'[{low!r}, {high!r}].', check=_vector_check(low, high, unit),
                    rule=f'three numbers {axes} in [{low!r}, {high!r}] {unit}')
      for name, (meaning, low, high, unit, axes) in _VECTOR_ROWS.items()),
    ParameterSpec('body_frame_id', 'base_link', 'Body frame: the child frame of truth/odometry '
                  'and, with lever_arm or mounting_rpy, of the transform reference_frame_id -> '
                  'body_frame_id on /tf, with body_frame_id -> frame_id on /tf_static.',
                  check=require_frame_id, rule='a tf2 frame id (no leading "/", no spaces)'),
    ParameterSpec('magnetometer', False, 'Also publish imu/mag (sensor_msgs/MagneticField): '
                  'the exact mean over each tick, in the IMU frame, T, of the field of '
                  'mag.intensity, mag.declination and mag.inclination.'),
    *(ParameterSpec(name, row.default, f'Magnetometer: {row.description}, {row.unit}; the '
                    'field is constant in the reference frame.', row.minimum, row.maximum)
      for name, row in MAGNETIC_FIELD_ROWS.items()),
    ParameterSpec('publish_odometry', False, 'Also publish truth/odometry (nav_msgs/Odometry, '
                  'REP-105): the pose of body_frame_id in reference_frame_id and its twist in '
                  'body_frame_id (linear velocity, rate relative to the reference frame).'),
)


#: The default model: its parameters come first in the table, the other models' last.
DEFAULT_MODEL = ThreeFrequencyModel

PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('model', DEFAULT_MODEL.name, 'Reference model of the rotation.',
                  choices=tuple(sorted(MODELS))),
    *model_rows(DEFAULT_MODEL),
    ParameterSpec('dt', 0.01, 'Tick length (1 / IMU rate), s; rounded to integer ns.',
                  1.0e-6, 10.0),
    ParameterSpec('start_time_ns', -1, 'Stamp of model time 0, ns since the epoch; -1: the '
                  'clock now in wall mode, 0 in sim mode and in bags. Every stamp of the run '
                  'must fit a ROS message (int32 seconds, until 2038-01-19).', -1,
                  MAX_STAMP_NS),
    ParameterSpec.of(GRAVITY, f'{GRAVITY.meaning()}; 0 publishes zero linear acceleration.'),
    ParameterSpec('frame_id', 'imu_link', 'Body (sensor) frame of the IMU messages.',
                  check=require_frame_id, rule='a tf2 frame id (no leading "/", no spaces)'),
    ParameterSpec('reference_frame_id', 'world', 'Reference frame of the truth messages.',
                  check=require_frame_id, rule='a tf2 frame id (no leading "/", no spaces)'),
    ParameterSpec('clock_mode', 'wall', 'wall: real-time pacing on a steady clock, stamps '
                  'from the system time; sim: publish /clock with model time; ros: follow the '
                  "node's ROS clock (with use_sim_time, another node's /clock, e.g. Gazebo or "
                  'ros2 bag play --clock): ticks on the dt grid of that clock.',
                  choices=('ros', 'sim', 'wall')),
    ParameterSpec('rate_multiplier', 1.0, 'sim mode: speed relative to real time; 0 = as fast '
                  'as possible; may change while running.', 0.0, 1.0e6, read_only=False),
    ParameterSpec('duration', 0.0, 'Publish round(duration / dt) ticks, then exit; 0 = forever, '
                  's.', 0.0, 1.0e9),
    ParameterSpec('qos_reliability', 'reliable', 'QoS reliability of the per-tick topics '
                  '(reliable, as REP-2003 asks of sensor drivers; best-effort subscribers match '
                  'it too); the standard qos_overrides./TOPIC.publisher.reliability overrides '
                  'it per topic.', choices=('best_effort', 'reliable')),
    ParameterSpec('qos_depth', 100, 'QoS history depth of the per-tick topics (KEEP_LAST; '
                  'sim mode with backpressure keeps all); qos_overrides./TOPIC.publisher.depth '
                  'and .history override it per topic.', 1, 100000),
    ParameterSpec('wait_for_subscribers', 0, 'Node only: before tick 0, wait until this many '
                  'nodes subscribe to the per-tick topics (imu/data_raw, truth/*, /clock, /tf) '
                  'and every one of their subscriptions is matched, so they receive every '
                  'tick from tick 0; 0 = start at once.', 0, 1000),
    ParameterSpec('backpressure', True, 'Node, sim mode with reliable QoS: keep every tick '
                  "in the publisher's history until each reliable subscriber has acknowledged "
                  'it (KEEP_ALL, bounded by the middleware), so the run goes only as fast as '
                  'the slowest reliable subscriber and loses nothing; false: KEEP_LAST '
                  'qos_depth.'),
    ParameterSpec('publish_tf', False, 'Node only: also publish the truth every tick as the '
                  'transform reference_frame_id -> frame_id on /tf (tf2_msgs/TFMessage, '
                  'rotation = the attitude, translation zero) so that RViz draws the IMU; needs '
                  'tf2_msgs (ros-jazzy-tf2-msgs). Off by default: a transform per tick is heavy '
                  'at high rates, and a TF tree may already own these frames. quat_ref bag '
                  'always writes /tf.'),
    ParameterSpec('linger', 60.0, 'Node only: at the end, wait up to this long, s, for every '
                  'reliable subscriber to acknowledge every message (acknowledged messages '
                  'stay deliverable after the node exits; a slow subscriber acknowledges as '
                  'it takes them); 0 = exit at once. Ctrl-C ends the wait.', 0.0, 86400.0),
    *ERROR_PARAMETERS,
    *NAVIGATION_PARAMETERS,
    ParameterSpec('publish_pose', True, 'Node only: publish truth/pose each tick (the attitude '
                  'of truth/orientation as a geometry_msgs/PoseStamped at zero position, for '
                  'RViz and evo); false: one message fewer per tick, for less CPU at high '
                  'rates.'),
    *(row for model in MODELS.values() if model is not DEFAULT_MODEL
      for row in model_rows(model)),
)

SPECS: Dict[str, ParameterSpec] = {spec.name: spec for spec in PARAMETERS}


@dataclass(frozen=True)
class GyroConfig:
    """
    The validated configuration of a virtual gyro.

    :param model: the reference model, built once by :func:`resolve`.
    :param dt_ns: the tick length, ns.
    :param start_time_ns: the stamp of tick 0, ns, or -1 for "decide at start".
    :param gravity: g, m/s^2 (0 = not modelled).
    :param frame_id: the IMU frame.
    :param reference_frame_id: the truth frame.
    :param clock_mode: ``'wall'`` or ``'sim'``.
    :param rate_multiplier: sim-mode speed, 0 = unthrottled.
    :param duration_ticks: the number of ticks to publish, 0 = forever.
    :param qos_reliability: ``'reliable'`` or ``'best_effort'``.
    :param qos_depth: the QoS depth.
    :param wait_for_subscribers: the node waits for this many imu/data_raw subscribers.
    :param backpressure: sim mode: hold every tick until reliable subscribers acknowledge it.
    :param linger_s: how long the node waits at the end for acknowledgements, s.
    :param publish_tf: the node also publishes the truth as a transform on /tf.
    :param errors: the sensor-error model (ideal: the measurement is the exact truth).
    :param publish_pose: the node publishes truth/pose.
    :param motion: the navigation-grade motion (Earth rate, translation, lever arm, mounting,
        magnetic field) around ``model``, or None when every part of it is off: the body
        pivots in place and every value is the plain model's.
    :param body_frame_id: the body frame (odometry, and /tf with a lever arm or mounting).
    :param magnetometer: publish imu/mag.
    :param publish_odometry: publish truth/odometry.
    """

    model: ReferenceModel
    dt_ns: int
    start_time_ns: int
    gravity: float
    frame_id: str
    reference_frame_id: str
    clock_mode: str
    rate_multiplier: float
    duration_ticks: int
    qos_reliability: str
    qos_depth: int
    wait_for_subscribers: int = 0
    backpressure: bool = True
    linger_s: float = 60.0
    publish_tf: bool = False
    errors: ErrorModelSpec = ErrorModelSpec()
    publish_pose: bool = True
    motion: Optional[NavigationMotion] = None
    body_frame_id: str = 'base_link'
    magnetometer: bool = False
    publish_odometry: bool = False

    @property
    def body_transform(self) -> bool:
        """Return True when the IMU is offset or turned in the body: /tf carries the body."""
        return self.motion is not None and (any(self.motion.lever_arm)
                                            or tuple(self.motion.mounting) != IDENTITY)

    @property
    def model_name(self) -> str:
        """Return the model's name."""
        return self.model.name

    @property
    def model_parameters(self) -> Dict[str, float]:
        """Return the model's own parameters."""
        return self.model.parameters()

    @property
    def lossless(self) -> bool:
        """Return True when the node holds ticks for reliable subscribers (sim mode)."""
        return (self.backpressure and self.clock_mode == 'sim'
                and self.qos_reliability == 'reliable')

    @property
    def modelled_gravity(self) -> Optional[float]:
        """
        Return g for the core's specific force, or None when gravity is 0.

        None makes the messages carry exact zeros (0 g would give signed zeros).
        """
        return self.gravity if self.gravity > 0.0 else None

    def description(self, t0_ns: int) -> ModelDescription:
        """
        Return the description of this configuration started at ``t0_ns``.

        :param t0_ns: the stamp of tick 0, ns.
        """
        return ModelDescription(model=self.model_name, parameters=self.model_parameters,
                                dt_ns=self.dt_ns, t0_ns=t0_ns, gravity=self.gravity,
                                frame_id=self.frame_id,
                                reference_frame_id=self.reference_frame_id,
                                package_version=__version__,
                                navigation=None if self.motion is None
                                else navigation_settings(self.motion),
                                body_frame_id=None if self.motion is None
                                else self.body_frame_id)

    def error_model(self) -> Optional['ImuErrorModel']:
        """
        Return the sensor-error pipeline at this tick length, or None with ``error_model: none``.

        ``custom`` with every term off is a pipeline without stages: the measurement is the
        truth, bit for bit, and the error topics and description are still published.
        """
        if self.errors.error_model == 'none':
            return None
        # Imported here: the pipeline needs scipy, which the quat_ref parser must not load.
        from .core.imu.error_model import ImuErrorModel
        return ImuErrorModel(self.errors, Timebase(self.dt_ns))

    def imu_stream(self, t0_ns: int = 0) -> 'ImuStream':
        """
        Return the measured IMU of this configuration, started at ``t0_ns``.

        :param t0_ns: the stamp of tick 0, ns (see :meth:`ImuStream.starting_at`).
        """
        return ImuStream.of(self.model, self.timebase(t0_ns), self.modelled_gravity,
                            self.motion, self.error_model(), self.magnetometer)

    def timebase(self, t0_ns: int) -> Timebase:
        """
        Return the tick timing for a start at ``t0_ns``.

        :param t0_ns: the stamp of tick 0, ns.
        """
        return Timebase(self.dt_ns, t0_ns)


def defaults() -> Dict[str, Any]:
    """Return every parameter's default value."""
    return {spec.name: spec.default for spec in PARAMETERS}


def check_value(name: str, value: Any, specs: Mapping[str, ParameterSpec] = SPECS) -> Any:
    """
    Check one value against its row of the table and return it normalized.

    :param name: the parameter's name.
    :param value: the candidate value.
    :param specs: the table by name (default: the virtual gyro's; other nodes have their own).
    :raises ParameterError: for an unknown name, a wrong type or an out-of-range value.
    """
    spec = specs.get(name)
    if spec is None:
        raise ParameterError(name, value, 'a known parameter: ' + ', '.join(specs))
    if spec.default is None:
        return None if value is None else spec.check(name, value)
    if spec.choices:
        if value not in spec.choices:
            raise ParameterError(name, value, spec.allowed())
        return value
    if isinstance(spec.default, bool):
        if not isinstance(value, bool):
            raise ParameterError(name, value, spec.allowed())
        return value
    if isinstance(spec.default, list):
        return spec.check(name, value)
    if isinstance(spec.default, str):
        if spec.check is not None:
            return spec.check(name, value)
        if not isinstance(value, str) or not value:
            raise ParameterError(name, value, spec.allowed())
        return value
    if isinstance(spec.default, int):
        return require_int(name, value, spec.minimum, spec.maximum)
    return require_real(name, value, spec.minimum, spec.maximum)


def resolve(values: Mapping[str, Any]) -> GyroConfig:
    """
    Validate a full set of values, cross-field rules included, into a :class:`GyroConfig`.

    Missing names take their defaults.

    :param values: parameter values by name.
    :raises ParameterError: naming the first bad parameter, its value and the allowed range.
    """
    merged = defaults()
    merged.update(values)
    checked = {name: check_value(name, value) for name, value in merged.items()}
    model = make_model(checked['model'], checked)  # cross-field: eta^2 + xi^2 = 1, ...
    dt_ns = seconds_to_ns('dt', checked['dt'])
    duration_ticks = round(checked['duration'] * NS_PER_S / dt_ns)
    if checked['duration'] > 0.0 and duration_ticks < 1:
        raise ParameterError('duration', checked['duration'], '0 (forever) or at least one '
                             f'tick (dt = {ns_to_seconds(dt_ns)!r} s)')
    check_last_stamp(checked['start_time_ns'], duration_ticks, dt_ns)
    motion = navigation_motion(model, checked)
    return GyroConfig(
        model=model, dt_ns=dt_ns, start_time_ns=checked['start_time_ns'],
        gravity=checked['gravity'], frame_id=checked['frame_id'],
        reference_frame_id=checked['reference_frame_id'], clock_mode=checked['clock_mode'],
        rate_multiplier=checked['rate_multiplier'], duration_ticks=duration_ticks,
        qos_reliability=checked['qos_reliability'], qos_depth=checked['qos_depth'],
        wait_for_subscribers=checked['wait_for_subscribers'],
        backpressure=checked['backpressure'], linger_s=checked['linger'],
        publish_tf=checked['publish_tf'], errors=error_spec(checked),
        publish_pose=checked['publish_pose'], motion=motion,
        body_frame_id=checked['body_frame_id'], magnetometer=checked['magnetometer'],
        publish_odometry=checked['publish_odometry'])


def translation_parameters(checked: Mapping[str, Any]) -> Dict[str, Any]:
    """
    Return the chosen translation preset's parameters from checked ``translation.*`` rows.

    :param checked: values by parameter name, each converted by its row.
    :raises ParameterError: naming a row given that is not a parameter of the preset, or
        translation.terms that is not whole terms.
    """
    preset = checked.get('translation', 'none')
    allowed = PRESET_PARAMETERS[preset]
    parameters: Dict[str, Any] = {'offset': checked.get('position_offset', [0.0, 0.0, 0.0])}
    for name in TRANSLATION_MEANINGS:
        value = checked.get(f'translation.{name}')
        if value is None:
            continue
        if name not in allowed:
            own = [f'translation.{other}' for other in allowed if other != 'offset']
            raise ParameterError(f'translation.{name}', value, f'unset with translation '
                                 f'{preset} (its parameters: {", ".join(own) or "none"})')
        if name == 'terms':
            value = _harmonic_terms(value)
        parameters[name] = value
    return parameters


def _harmonic_terms(value: Any) -> List[Dict[str, Any]]:
    # translation.terms: a flat array, TERM_NUMBERS numbers per term.
    numbers = value if isinstance(value, list) else [value]
    if len(numbers) % TERM_NUMBERS or len(numbers) > TERM_NUMBERS * MAX_HARMONICS:
        raise ParameterError('translation.terms', value, f'{TERM_NUMBERS} numbers per term '
                             f'(f, cos x, y, z, sin x, y, z), at most {MAX_HARMONICS} terms')
    return [{'frequency': numbers[k], 'cos': numbers[k + 1:k + 4], 'sin': numbers[k + 4:k + 7]}
            for k in range(0, len(numbers), TERM_NUMBERS)]


def navigation_motion(model: ReferenceModel,
                      checked: Mapping[str, Any]) -> Optional[NavigationMotion]:
    """
    Return the navigation-grade motion of checked values, or None when all of it is off.

    It is on with earth_rate, a translation preset other than none, a nonzero position_offset,
    lever_arm or mounting_rpy, magnetometer or publish_odometry.

    :param model: the rotation model.
    :param checked: values by parameter name, each converted by its row (missing: defaults).
    :raises ParameterError: naming the first bad parameter, its value and the allowed range.
    """
    values = {**defaults(), **checked}
    try:
        translation = make_translation(values['translation'], translation_parameters(values))
    except ParameterError as error:  # named as the preset names it: radius, amplitude[1], ...
        if error.name.startswith('offset'):
            raise ParameterError('position_' + error.name, error.value,
                                 error.allowed) from None
        if error.name.split('[')[0].split('.')[0] in TRANSLATION_MEANINGS:
            raise ParameterError('translation.' + error.name, error.value,
                                 error.allowed) from None
        raise
    vectors = [values[name] for name in _VECTOR_ROWS]
    on = (values['earth_rate'] or values['translation'] != 'none' or values['magnetometer']
          or values['publish_odometry'] or any(v != 0.0 for vector in vectors for v in vector))
    if not on:
        return None
    lever_arm, mounting_rpy = values['lever_arm'], values['mounting_rpy']
    body_transform = any(lever_arm) or any(mounting_rpy)
    for other in ('reference_frame_id', 'frame_id') if body_transform else (
            ('reference_frame_id',) if values['publish_odometry'] else ()):
        if values['body_frame_id'] == values[other]:
            raise ParameterError('body_frame_id', values['body_frame_id'], f'a frame other '
                                 f'than {other} ({values[other]!r}): with '
                                 + ('lever_arm or mounting_rpy' if body_transform
                                    else 'publish_odometry')
                                 + ' it is a frame of its own')
    field = MagneticField(**{name.split('.', 1)[1]: values[name]
                             for name in MAGNETIC_FIELD_ROWS})
    return NavigationMotion(model, translation, earth_rate=values['earth_rate'],
                            latitude=values['latitude'], gravity=values['gravity'],
                            lever_arm=lever_arm,
                            mounting=tuple(from_roll_pitch_yaw(*mounting_rpy).tolist()),
                            magnetic_field=field)


def navigation_settings(motion: NavigationMotion) -> Dict[str, Any]:
    """
    Return the navigation part of a model description: the motion's data but the rotation.

    The rotation model and gravity are the description's own fields.

    :param motion: the motion.
    """
    return {key: value for key, value in motion.description().items()
            if key not in ('rotation', 'gravity')}


def check_last_stamp(t0_ns: int, ticks: int, dt_ns: int) -> None:
    """
    Refuse a run whose last stamp ``t0 + ticks dt`` would not fit a ROS message.

    :param t0_ns: the stamp of tick 0 (-1: decided at start; checked then).
    :param ticks: the number of ticks (0: forever; then only t0 is checked).
    :param dt_ns: the tick length, ns.
    :raises ParameterError: naming start_time_ns or duration, with the limit.
    """
    if t0_ns < 0:
        return
    last_ns = t0_ns + ticks * dt_ns
    if last_ns <= MAX_STAMP_NS:
        return
    if ticks == 0 or t0_ns > MAX_STAMP_NS:
        raise ParameterError('start_time_ns', t0_ns, f'at most {MAX_STAMP_NS} (the latest stamp '
                             'a ROS message holds: int32 seconds)')
    longest_s = ns_to_seconds((MAX_STAMP_NS - t0_ns) // dt_ns * dt_ns)
    raise ParameterError('duration', ns_to_seconds(ticks * dt_ns),
                         f'at most {longest_s!r} s from start_time_ns {t0_ns}: the last stamp '
                         f'must fit a ROS message (at most {MAX_STAMP_NS} ns, int32 seconds)')


def ignored_parameters(given: Iterable[str], model: str, known: Collection[str]) -> List[str]:
    """
    Return a note for each given parameter that changes nothing, so typos do not pass silently.

    A name is ignored when the node does not declare it (a typo: the closest known name is
    suggested), or when it belongs to another model than ``model``.

    :param given: the names set by the user (params files, ``-p``, command-line options).
    :param model: the model in use.
    :param known: the names the node declares (its table, and rclpy's own).
    """
    own = set(model_parameter_names(model))
    others = {name: other for other in sorted(MODELS) if other != model
              for name in model_parameter_names(other) if name not in own}
    notes = []
    for name in sorted(set(given)):
        if name.startswith(QOS_OVERRIDES_PREFIX) or name in ROS_NODE_PARAMETERS:
            continue
        if name in others:
            notes.append(f'{name} (a parameter of model {others[name]}, not of {model})')
        elif name not in known:
            close = difflib.get_close_matches(name, list(known), n=1)
            notes.append(f'{name} (not a parameter of virtual_gyro'
                         + (f'; did you mean {close[0]}?)' if close else ')'))
    return notes


def flatten_parameters(mapping: Mapping[Any, Any]) -> Dict[str, Any]:
    """
    Return nested ``ros__parameters`` with dotted names, as rcl reads them (``a: {b: 1}`` is a.b).

    :param mapping: a ``ros__parameters`` mapping.
    """
    flat: Dict[str, Any] = {}
    pending = [('', mapping)]
    while pending:
        prefix, level = pending.pop()
        for name, value in level.items():
            if isinstance(value, dict):
                pending.append((f'{prefix}{name}.', value))
            else:
                flat[f'{prefix}{name}'] = value
    return flat


@dataclass(frozen=True)
class ParamsFileSection:
    """
    What a ROS 2 params file holds for one node.

    :param path: the file.
    :param node_name: the node.
    :param values: the merged ``ros__parameters`` of the sections that apply to the node.
    :param matched: the keys of those sections (``/**``, the node's name, ...).
    :param keys: every top-level key of the file.
    """

    path: str
    node_name: str
    values: Dict[str, Any]
    matched: Tuple[str, ...]
    keys: Tuple[str, ...]

    def note(self) -> Optional[str]:
        """Return a note when no section of the file applies to the node, else None."""
        if self.matched:
            return None
        return (f'{self.path} has no section for node {self.node_name!r} (its sections: '
                f'{", ".join(self.keys) or "none"}), so none of its parameters apply; name a '
                f'section {self.node_name} or /** with ros__parameters')


def read_params_file(path: str, node_name: str = 'virtual_gyro') -> ParamsFileSection:
    """
    Read the parameters for ``node_name`` from a ROS 2 params file, as ``--params-file`` does.

    Entries under ``/**`` apply to every node; entries under the node's own name (with or
    without a leading slash or namespace) override them.

    :param path: the YAML file (UTF-8, at most :data:`MAX_PARAMS_FILE_BYTES`).
    :param node_name: the node whose parameters to read.
    :raises ParameterError: if the file cannot be read or is not a ROS 2 params file.
    """
    try:
        with open(path, 'rb') as stream:
            data = stream.read(MAX_PARAMS_FILE_BYTES + 1)
    except OSError as error:
        raise ParamsFileError('params file', path, f'a readable file ({error.strerror})') from None
    if len(data) > MAX_PARAMS_FILE_BYTES:
        raise ParamsFileError('params file', path, f'a file of at most {MAX_PARAMS_FILE_BYTES} '
                              f'bytes (it has {os.path.getsize(path)})')
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as error:
        raise ParamsFileError('params file', path, f'UTF-8 text (byte {data[error.start]:#04x} '
                              f'at offset {error.start} is not)') from None
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ParamsFileError('params file', path, f'valid YAML ({error})') from None
    except RecursionError:
        raise ParamsFileError('params file', path, 'a params file, not YAML nested too deeply to '
                              'read (a params file is a few levels deep)') from None
    if not isinstance(document, dict):
        raise ParamsFileError('params file', path, 'a mapping of node names to ros__parameters')
    values: Dict[str, Any] = {}
    matched = [key for key in document if key == '/**'] + [
        key for key in document
        if isinstance(key, str) and key != '/**' and key.rsplit('/', 1)[-1] == node_name]
    for key in matched:
        section = document[key]
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ParamsFileError('params file', path,
                                  f'a "ros__parameters" mapping under {key!r}')
        values.update(flatten_parameters(section['ros__parameters']))
    return ParamsFileSection(path, node_name, values, tuple(matched),
                             tuple(str(key) for key in document))
