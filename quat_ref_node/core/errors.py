"""The one exception type of the core, and the checks that raise it."""

import math
from typing import Optional

import numpy

INTEGER_TYPES = (int, numpy.integer)
REAL_TYPES = (int, float, numpy.integer, numpy.floating)


class ParameterError(ValueError):
    """
    A model, timing or algorithm parameter is outside its allowed range.

    The message names the parameter, quotes the bad value and states the allowed range.
    """

    def __init__(self, name: str, value: object, allowed: str) -> None:
        """
        Build the error.

        :param name: the parameter's name, as the user spells it.
        :param value: the value that was rejected.
        :param allowed: a short phrase describing the allowed range.
        """
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f'parameter {name!r} = {value!r} is invalid; expected {allowed}')


def require_real(name: str, value: object, minimum: Optional[float] = None,
                 maximum: Optional[float] = None, unit: str = '') -> float:
    """
    Return ``value`` as a finite float, or raise :class:`ParameterError`.

    :param name: the parameter's name, used in the message.
    :param value: the candidate value (an int or float; bools are refused).
    :param minimum: the smallest allowed value, inclusive, or None.
    :param maximum: the largest allowed value, inclusive, or None.
    :param unit: the unit, quoted in the message.
    :returns: the value as a float.
    """
    low = '-inf' if minimum is None else repr(minimum)
    high = 'inf' if maximum is None else repr(maximum)
    allowed = f'a finite real number in [{low}, {high}]' + (f' {unit}' if unit else '')
    if isinstance(value, bool) or not isinstance(value, REAL_TYPES):
        raise ParameterError(name, value, allowed)
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(name, value, allowed)
    if (minimum is not None and number < minimum) or (maximum is not None and number > maximum):
        raise ParameterError(name, value, allowed)
    return number


def require_int(name: str, value: object, minimum: Optional[int] = None,
                maximum: Optional[int] = None, unit: str = '') -> int:
    """
    Return ``value`` as an int, or raise :class:`ParameterError`.

    :param name: the parameter's name, used in the message.
    :param value: the candidate value (an int; bools and floats are refused).
    :param minimum: the smallest allowed value, inclusive, or None.
    :param maximum: the largest allowed value, inclusive, or None.
    :param unit: the unit, quoted in the message.
    :returns: the value as an int.
    """
    low = '-inf' if minimum is None else str(minimum)
    high = 'inf' if maximum is None else str(maximum)
    allowed = f'an integer in [{low}, {high}]' + (f' {unit}' if unit else '')
    if isinstance(value, bool) or not isinstance(value, INTEGER_TYPES):
        raise ParameterError(name, value, allowed)
    number = int(value)
    if (minimum is not None and number < minimum) or (maximum is not None and number > maximum):
        raise ParameterError(name, value, allowed)
    return number
