"""
The virtual gyro's parameter table: the models' rows, the error terms', the timing's, navigation's.

:func:`check_value` checks one value against its row (of this table or another node's).
"""

from typing import Any, Dict, Mapping, Tuple

from .error_rows import ERROR_PARAMETERS
from .front_end_rows import FRONT_END_PARAMETERS
from .navigation_rows import NAVIGATION_PARAMETERS
from .spec import frame_id_row, model_rows, ParameterSpec
from .timing_rows import FAULT_PARAMETERS, TIMING_PARAMETERS
from .vibration_rows import VIBRATION_PARAMETERS
from ..core.algebra.timebase import MAX_STAMP_NS
from ..core.errors import ParameterError, require_int, require_real
from ..core.motion.models import GRAVITY, MODELS, ThreeFrequencyModel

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
    frame_id_row('frame_id', 'imu_link', 'Body (sensor) frame of the IMU messages.'),
    frame_id_row('reference_frame_id', 'world', 'Reference frame of the truth messages.'),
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
    *TIMING_PARAMETERS,
    *FAULT_PARAMETERS,
    *FRONT_END_PARAMETERS,
    *NAVIGATION_PARAMETERS,
    *VIBRATION_PARAMETERS,
    ParameterSpec('publish_pose', True, 'Node only: publish truth/pose each tick (the attitude '
                  'of truth/orientation as a geometry_msgs/PoseStamped at zero position, for '
                  'RViz and evo); false: one message fewer per tick, for less CPU at high '
                  'rates.'),
    *(row for model in MODELS.values() if model is not DEFAULT_MODEL
      for row in model_rows(model)),
)

SPECS: Dict[str, ParameterSpec] = {spec.name: spec for spec in PARAMETERS}
#: rate_multiplier paces sim mode only (wall mode keeps real time, ros mode follows the ROS
#: clock): the one statement of that rule, the reason the node gives when it refuses a change in
#: another mode (:meth:`~quat_ref_node.parameters.GyroConfig.refused_change`).
RATE_MULTIPLIER_SIM_ONLY = 'rate_multiplier applies only with clock_mode sim'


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
