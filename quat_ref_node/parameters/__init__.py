"""
The virtual gyro's one declarative parameter table, shared by the node, the CLI and the bag writer.

Each node has its one declarative table of :class:`ParameterSpec` rows: the virtual gyro's is
:data:`PARAMETERS`, truth_monitor's ``quat_ref_node.nodes.truth_monitor.PARAMETERS``. No ROS
imports: the node turns each row into a ``ParameterDescriptor``; the CLI and the bag writer read
the same ROS 2 params files with :func:`read_params_file`.

:mod:`.spec` holds the row type, :mod:`.error_rows`, :mod:`.timing_rows` and
:mod:`.navigation_rows` the rows of the sensor errors, of the sensor's timing and faults and of
navigation-grade truth, :mod:`.table` the table composed of them,
:mod:`.navigation_config` and :mod:`.config` the validated configuration (:func:`resolve`), and
:mod:`.params_file` the reading of params files, :mod:`.yaml_files` of every YAML file.
"""

from .config import check_last_stamp, GyroConfig, resolve
from .error_rows import ERROR_PARAMETERS, error_spec, ERROR_TERM_NAMES
from .front_end_rows import FRONT_END_PARAMETERS
from .navigation_config import navigation_motion, navigation_settings, translation_parameters
from .navigation_rows import NAVIGATION_PARAMETERS
from .params_file import (flatten_parameters, ignored_parameters, MAX_PARAMS_FILE_BYTES,
                          ParamsFileSection, QOS_OVERRIDES_PREFIX, read_params_file,
                          ROS_NODE_PARAMETERS)
from .spec import frame_id_row, model_rows, ParameterSpec, require_frame_id
from .table import (check_value, DEFAULT_MODEL, defaults, PARAMETERS, RATE_MULTIPLIER_SIM_ONLY,
                    SPECS)
from .timing_rows import FAULT_PARAMETERS, TIMING_PARAMETERS
from .vibration_rows import VIBRATION_PARAMETERS
from .yaml_files import rcl_scalar, read_yaml

__all__ = [
    'check_last_stamp', 'check_value', 'DEFAULT_MODEL', 'defaults', 'ERROR_PARAMETERS',
    'error_spec', 'ERROR_TERM_NAMES', 'flatten_parameters', 'frame_id_row',
    'FRONT_END_PARAMETERS', 'GyroConfig',
    'ignored_parameters', 'MAX_PARAMS_FILE_BYTES', 'model_rows', 'NAVIGATION_PARAMETERS',
    'navigation_motion', 'navigation_settings', 'PARAMETERS', 'ParameterSpec',
    'ParamsFileSection', 'QOS_OVERRIDES_PREFIX', 'RATE_MULTIPLIER_SIM_ONLY', 'rcl_scalar',
    'read_params_file', 'read_yaml', 'require_frame_id', 'resolve', 'ROS_NODE_PARAMETERS',
    'SPECS', 'translation_parameters', 'FAULT_PARAMETERS', 'TIMING_PARAMETERS',
    'VIBRATION_PARAMETERS',
]
