"""The row type of the parameter tables, :class:`ParameterSpec`, and the checks rows share."""

import array
from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Tuple, Type

from ..core.errors import ParameterError
from ..core.motion.models import ModelParameter, ReferenceModel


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


def array_elements(value: Any) -> Optional[List[Any]]:
    """
    Return the elements of a ROS array (rclpy gives array.array), a list or a tuple.

    :param value: a parameter value.
    :returns: the elements, or None when ``value`` is not an array.
    """
    if isinstance(value, (array.array, list, tuple)):
        return list(value)
    return None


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


def frame_id_row(name: str, default: str, description: str) -> ParameterSpec:
    """
    Return the row of a frame id parameter, checked by :func:`require_frame_id`.

    :param name: the parameter's name.
    :param default: its default frame.
    :param description: what the frame is.
    """
    return ParameterSpec(name, default, description, check=require_frame_id,
                         rule='a tf2 frame id (no leading "/", no spaces)')


def model_rows(model: Type[ReferenceModel]) -> Tuple[ParameterSpec, ...]:
    """
    Return the node's rows of a model's parameters, each described as ``'model: meaning.'``.

    :param model: the model class.
    """
    return tuple(ParameterSpec.of(row, f'{model.name}: {row.meaning()}.')
                 for row in model.parameter_table)
