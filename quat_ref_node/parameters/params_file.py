"""
ROS 2 params files as ``--params-file`` reads them, and notes on names that change nothing.

No ROS imports: the CLI and the bag writer read the same params files as the nodes.
"""

from dataclasses import dataclass
import difflib
from typing import Any, Collection, Dict, Iterable, List, Mapping, Optional, Tuple

from .yaml_files import read_yaml
from ..core.errors import ParamsFileError, quoted
from ..core.motion.models import model_parameter_names, MODELS

#: A params file larger than this is refused before it is parsed (a real one is < 10 kB).
MAX_PARAMS_FILE_BYTES = 1 << 20
#: Parameters every rclpy node declares itself; they change nothing the package computes.
ROS_NODE_PARAMETERS = ('use_sim_time', 'start_type_description_service')
#: Prefix of rclpy's standard QoS override parameters.
QOS_OVERRIDES_PREFIX = 'qos_overrides.'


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
    :param keys: every node named in the file (nested namespaces joined by ``/``).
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
    without a leading slash or namespace) override them. Values are typed as rcl types them
    (:func:`~.yaml_files.rcl_scalar`: ``2.0e1`` is a double, ``'5'`` a string).

    :param path: the YAML file (UTF-8, at most :data:`MAX_PARAMS_FILE_BYTES`).
    :param node_name: the node whose parameters to read.
    :raises ParamsFileError: if the file cannot be read, is not a ROS 2 params file or gives a
        key twice.
    """
    document = read_yaml(path, 'params file', ParamsFileError, MAX_PARAMS_FILE_BYTES, rcl=True)
    if not isinstance(document, dict):
        raise ParamsFileError('params file', path, 'a mapping of node names to ros__parameters')
    sections = node_sections(document, path)
    values: Dict[str, Any] = {}
    matched = [name for name in sections if name == '/**'] + [
        name for name in sections if name != '/**' and name.rsplit('/', 1)[-1] == node_name]
    for name in matched:
        values.update(flatten_parameters(sections[name]))
    return ParamsFileSection(path, node_name, values, tuple(matched), tuple(sections))


def node_sections(document: Mapping[str, Any], path: str) -> Dict[str, Dict[str, Any]]:
    """
    Return each node's ``ros__parameters`` by its name, as rcl names them.

    Keys nest into namespaces (``robot: {virtual_gyro: {ros__parameters: ...}}`` is the node
    ``robot/virtual_gyro``); a value anywhere but under ``ros__parameters`` is refused, as
    rcl refuses it.

    :param document: the params file, read.
    :param path: the file, for the message.
    :raises ParamsFileError: naming the key without ros__parameters.
    """
    sections: Dict[str, Dict[str, Any]] = {}
    pending = [('', document)]
    while pending:
        prefix, level = pending.pop(0)
        for key, value in level.items():
            name = f'{prefix}/{key}' if prefix else key
            if key == 'ros__parameters' and prefix and isinstance(value, dict):
                sections.setdefault(prefix, {}).update(value)
            elif isinstance(value, dict) and key != 'ros__parameters':
                pending.append((name, value))
            else:
                raise ParamsFileError('params file', path, 'node names over a "ros__parameters" '
                                      f'mapping (not a value at {quoted(name)})')
    return sections
