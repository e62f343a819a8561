"""
The one declarative table of parameters, shared by the node, the CLI and the bag writer.

No ROS imports: the node turns each row into a ``ParameterDescriptor``; the CLI and the bag
writer read the same ROS 2 params files with :func:`load_params_file`.
"""

from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional, Tuple

import yaml

from . import __version__
from .core.description import ModelDescription
from .core.errors import ParameterError, require_int, require_real
from .core.models import make_model, MODELS
from .core.timebase import seconds_to_ns, Timebase


@dataclass(frozen=True)
class ParameterSpec:
    """
    One parameter: name, default, meaning and allowed values.

    :param name: the ROS parameter name.
    :param default: the default value; its Python type fixes the ROS parameter type.
    :param description: what it means, with its unit.
    :param minimum: the smallest allowed number, or None.
    :param maximum: the largest allowed number, or None.
    :param choices: the allowed strings, or empty.
    :param read_only: True for structural parameters that cannot change after start-up.
    """

    name: str
    default: Any
    description: str
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    choices: Tuple[str, ...] = ()
    read_only: bool = True

    def allowed(self) -> str:
        """Return the allowed range as a phrase."""
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        if isinstance(self.default, str):
            return 'a non-empty string'
        low = '-inf' if self.minimum is None else repr(self.minimum)
        high = 'inf' if self.maximum is None else repr(self.maximum)
        kind = 'an integer' if isinstance(self.default, int) else 'a finite number'
        return f'{kind} in [{low}, {high}]'


PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('model', 'three_frequency', 'Reference model of the rotation.',
                  choices=tuple(sorted(MODELS))),
    ParameterSpec('k1', 0.015, 'three_frequency: rate of the angle phi = k1 t, rad/s.',
                  -1.0e4, 1.0e4),
    ParameterSpec('k2', 0.025, 'three_frequency: rate of the angle psi = k2 t, rad/s.',
                  -1.0e4, 1.0e4),
    ParameterSpec('k3', 0.03, 'three_frequency: rate of the angle chi = k3 t, rad/s.',
                  -1.0e4, 1.0e4),
    ParameterSpec('eta', 1.0, 'three_frequency: mixing coefficient; eta^2 + xi^2 = 1.',
                  -1.0, 1.0),
    ParameterSpec('xi', 0.0, 'three_frequency: mixing coefficient; eta^2 + xi^2 = 1.',
                  -1.0, 1.0),
    ParameterSpec('dt', 0.01, 'Tick length (1 / IMU rate), s; rounded to integer ns.',
                  1.0e-6, 10.0),
    ParameterSpec('start_time_ns', -1, 'Stamp of model time 0, ns since the epoch; -1: the '
                  'clock now in wall mode, 0 in sim mode and in bags.', -1, 2**62),
    ParameterSpec('gravity', 9.80665, 'Gravity for the specific force at the pivot, m/s^2; '
                  '0 publishes zero linear acceleration.', 0.0, 1000.0),
    ParameterSpec('frame_id', 'imu_link', 'Body (sensor) frame of the IMU messages.'),
    ParameterSpec('reference_frame_id', 'world', 'Reference frame of the truth messages.'),
    ParameterSpec('clock_mode', 'wall', 'wall: real-time pacing on a steady clock; sim: '
                  'publish /clock with model time.', choices=('sim', 'wall')),
    ParameterSpec('rate_multiplier', 1.0, 'sim mode: speed relative to real time; 0 = as fast '
                  'as possible; may change while running.', 0.0, 1.0e6, read_only=False),
    ParameterSpec('duration', 0.0, 'Publish round(duration / dt) ticks, then exit; 0 = forever, '
                  's.', 0.0, 1.0e9),
    ParameterSpec('qos_reliability', 'reliable', 'QoS reliability of the published topics.',
                  choices=('best_effort', 'reliable')),
    ParameterSpec('qos_depth', 100, 'QoS history depth of the published topics.', 1, 100000),
    ParameterSpec('wait_for_subscribers', 0, 'Node only: before tick 0, wait until imu/data_raw '
                  'has this many subscribers; 0 = start at once.', 0, 1000),
    ParameterSpec('alpha', 0.01, 'coning: cone half-angle, rad, in [0, pi].',
                  0.0, 3.141592653589793),
    ParameterSpec('omega', 1.0, 'coning: coning frequency Omega, rad/s.', -1.0e4, 1.0e4),
    ParameterSpec('omega_p', 0.1, 'precession: precession rate about the reference x axis, '
                  'rad/s.', -1.0e4, 1.0e4),
    ParameterSpec('omega_s', 1.0, 'precession: spin rate about the body x axis, rad/s.',
                  -1.0e4, 1.0e4),
    ParameterSpec('theta', 0.5, 'precession: nutation angle between spin and precession axes, '
                  'rad, in [0, pi].', 0.0, 3.141592653589793),
)

SPECS: Dict[str, ParameterSpec] = {spec.name: spec for spec in PARAMETERS}


@dataclass(frozen=True)
class GyroConfig:
    """
    The validated configuration of a virtual gyro.

    :param model_name: the model's name.
    :param model_parameters: the model's own parameters.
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
    """

    model_name: str
    model_parameters: Dict[str, float]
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
        return ModelDescription(model=self.model_name, parameters=dict(self.model_parameters),
                                dt_ns=self.dt_ns, t0_ns=t0_ns, gravity=self.gravity,
                                frame_id=self.frame_id,
                                reference_frame_id=self.reference_frame_id,
                                package_version=__version__)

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
    if spec.choices:
        if value not in spec.choices:
            raise ParameterError(name, value, spec.allowed())
        return value
    if isinstance(spec.default, str):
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
    duration_ticks = round(checked['duration'] * 1e9 / dt_ns)
    if checked['duration'] > 0.0 and duration_ticks < 1:
        raise ParameterError('duration', checked['duration'],
                             f'0 (forever) or at least one tick (dt = {dt_ns * 1e-9!r} s)')
    return GyroConfig(
        model_name=checked['model'], model_parameters=model.parameters(), dt_ns=dt_ns,
        start_time_ns=checked['start_time_ns'], gravity=checked['gravity'],
        frame_id=checked['frame_id'], reference_frame_id=checked['reference_frame_id'],
        clock_mode=checked['clock_mode'], rate_multiplier=checked['rate_multiplier'],
        duration_ticks=duration_ticks, qos_reliability=checked['qos_reliability'],
        qos_depth=checked['qos_depth'], wait_for_subscribers=checked['wait_for_subscribers'])


def load_params_file(path: str, node_name: str = 'virtual_gyro') -> Dict[str, Any]:
    """
    Read the parameters for ``node_name`` from a ROS 2 params file.

    Entries under ``/**`` apply to every node; entries under the node's own name (with or
    without a leading slash or namespace) override them, as ``--params-file`` does.

    :param path: the YAML file.
    :param node_name: the node whose parameters to read.
    :raises ParameterError: if the file cannot be read or is not a ROS 2 params file.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except OSError as error:
        raise ParameterError('params file', path, f'a readable file ({error.strerror})') from None
    except yaml.YAMLError as error:
        raise ParameterError('params file', path, f'valid YAML ({error})') from None
    if not isinstance(document, dict):
        raise ParameterError('params file', path, 'a mapping of node names to ros__parameters')
    values: Dict[str, Any] = {}
    matching = [key for key in document if key == '/**'] + [
        key for key in document
        if isinstance(key, str) and key != '/**' and key.rsplit('/', 1)[-1] == node_name]
    for key in matching:
        section = document[key]
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ParameterError('params file', path,
                                 f'a "ros__parameters" mapping under {key!r}')
        values.update(section['ros__parameters'])
    if not matching:
        raise ParameterError('params file', path,
                             f'an entry for node {node_name!r} or "/**" with ros__parameters')
    return values
