"""
The package's one reader of YAML files: bounded, keys once, one-line errors.

Every YAML file the package reads goes through :func:`read_yaml`: ROS 2 params files with
``rcl=True`` are typed as rcl_yaml_param_parser types them (what ``--params-file`` gives a
node), other files (campaigns) with PyYAML's safe types. A key given twice is refused, and a
malformed file gives one line naming the file, the line and the column.
"""

import math
import os
import re
import sys
from typing import Any, Callable, Dict, List, NoReturn, Optional

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from ..core.errors import ParameterError, quoted

#: What raises the reader's errors: ``error(what, path, allowed)``, e.g. ParamsFileError.
ErrorClass = Callable[[str, str, str], ParameterError]

#: rcl's booleans: unquoted scalars spelled so are bools; every other spelling is not one.
RCL_TRUE = frozenset(('Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'))
RCL_FALSE = frozenset(('N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off',
                       'OFF'))
#: rcl's YAML spellings of NaN and infinity (besides what C's strtod reads).
RCL_SPECIAL_DOUBLES = {
    **{spelling: math.nan for spelling in ('.nan', '.NaN', '.NAN')},
    **{sign + spelling: (-math.inf if sign == '-' else math.inf)
       for sign in ('', '+', '-') for spelling in ('.inf', '.Inf', '.INF')}}
#: The whole text as C's strtol(text, &end, 0) reads it: decimal, 0x hexadecimal, 0 octal.
STRTOL = re.compile(r'[ \t\n\v\f\r]*([+-]?)(?:0[xX]([0-9a-fA-F]+)|0([0-7]*)|([1-9][0-9]*))')
#: The whole text as C's strtod reads it (the hexadecimal, infinity and NaN forms too).
STRTOD = re.compile(r'[ \t\n\v\f\r]*([+-]?)(?:'
                    r'(?P<decimal>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)|'
                    r'(?P<hex>0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)'
                    r'(?:[pP][+-]?[0-9]+)?)|'
                    r'(?P<inf>inf(?:inity)?)|(?P<nan>nan(?:\([0-9A-Za-z_]*\))?))', re.IGNORECASE)
INT64_MIN, INT64_MAX = -(1 << 63), (1 << 63) - 1
STR_TAG = 'tag:yaml.org,2002:str'
#: The tag the params reader gives every scalar without an explicit one (rcl types by text).
UNTAGGED = '!untagged'


def rcl_integer(text: str) -> Optional[int]:
    """
    Return the int64 rcl reads from an unquoted scalar, or None when it reads no integer.

    :param text: the scalar's text.
    """
    match = STRTOL.fullmatch(text)
    if match is None:
        return None
    sign, hexadecimal, octal, decimal = match.groups()
    if hexadecimal is not None:
        value = int(hexadecimal, 16)
    elif octal is not None:
        value = int(octal or '0', 8)
    else:
        value = int(decimal)
    value = -value if sign == '-' else value
    return value if INT64_MIN <= value <= INT64_MAX else None  # strtol's ERANGE: not an int


def rcl_double(text: str) -> Optional[float]:
    """
    Return the double rcl reads from an unquoted scalar, or None when it reads no number.

    Out of range (``1e400``, and ``1e-310``, below the smallest normal double) is no number
    to strtod (ERANGE), so rcl keeps the text as a string.

    :param text: the scalar's text.
    """
    if text in RCL_SPECIAL_DOUBLES:
        return RCL_SPECIAL_DOUBLES[text]
    match = STRTOD.fullmatch(text)
    if match is None:
        return None
    sign = -1.0 if match.group(1) == '-' else 1.0
    if match.group('nan') is not None:
        return math.nan
    if match.group('inf') is not None:
        return sign * math.inf
    try:
        if match.group('hex') is not None:
            value = float.fromhex(match.group('hex'))
            mantissa = match.group('hex')[2:].lower().split('p')[0]
        else:
            value = float(match.group('decimal'))
            mantissa = match.group('decimal').lower().split('e')[0]
    except OverflowError:
        return None
    underflow = (value == 0.0 and mantissa.strip('0.') != '') or (
        0.0 < value < sys.float_info.min)
    if math.isinf(value) or underflow:
        return None
    return sign * value


def rcl_scalar(node: ScalarNode) -> Any:
    """
    Return a params file's scalar as rcl types it: bool, int, float, else str.

    Quoted scalars and ``!!str`` ones are strings; the others are typed by their text alone
    (``2.0e1`` and ``1e3`` are doubles, ``0x10`` is 16, ``yes`` and ``y`` are true, ``null``
    is the string "null").

    :param node: the scalar.
    """
    text = node.value
    if node.style in ("'", '"') or node.tag == STR_TAG:
        return text
    if text in RCL_TRUE or text in RCL_FALSE:
        return text in RCL_TRUE
    integer = rcl_integer(text)
    if integer is not None:
        return integer
    double = rcl_double(text)
    return text if double is None else double


def _problem(problem: str, node: Node) -> NoReturn:
    raise yaml.MarkedYAMLError(problem=problem, problem_mark=node.start_mark)


def _check_keys_once(node: MappingNode) -> None:
    """Refuse a mapping that gives a key twice (YAML allows it; the last would win silently)."""
    first_lines: Dict[Any, int] = {}
    for key, _ in node.value:
        if not isinstance(key, ScalarNode):
            _problem('a key that is a list or a mapping', key)
        if key.value in first_lines:
            _problem(f'key {quoted(key.value)} given twice (first at line '
                     f'{first_lines[key.value]}); keep one', key)
        first_lines[key.value] = key.start_mark.line + 1


def _rcl_value(node: Node) -> Any:
    """Return a params file's value, typed as rcl types it (lists of one type)."""
    if isinstance(node, MappingNode):
        _check_keys_once(node)
        result = {}
        for key, value in node.value:
            if key.value == '' and key.style is None:
                _problem('a key, not an empty one', key)
            result[key.value] = _rcl_value(value)
        return result
    if isinstance(node, SequenceNode):
        if not node.value:
            _problem('a list of at least one item (rcl gives an empty list no type)', node)
        items: List[Any] = []
        for item in node.value:
            if not isinstance(item, ScalarNode):
                _problem('a list of numbers, booleans or strings, not of lists or mappings',
                         item)
            items.append(_rcl_item(item))
            if type(items[-1]) is not type(items[0]):
                _problem(f'a list of one type: {type(items[-1]).__name__} {quoted(item.value)} '
                         f'follows {type(items[0]).__name__} {quoted(node.value[0].value)} (write '
                         '1.0, not 1, in a list of doubles)', item)
        return items
    return _rcl_item(node)


def _rcl_item(node: ScalarNode) -> Any:
    if node.value == '' and node.style is None:
        _problem("a value (write '' for an empty string)", node)
    return rcl_scalar(node)


class _SafeLoader(yaml.SafeLoader):
    """PyYAML's safe types; a key given twice is refused."""

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> Dict[Any, Any]:
        """
        Build a mapping once its keys are known to be distinct.

        :param node: the mapping.
        :param deep: build nested values now.
        """
        _check_keys_once(node)
        return super().construct_mapping(node, deep)


class _RclComposer(yaml.SafeLoader):
    """The node tree of a params file: no aliases (rcl refuses them), scalars untyped."""

    def compose_node(self, parent: Optional[Node], index: Any) -> Node:
        """
        Compose the next node; refuse an alias as rcl does.

        :param parent: the enclosing node.
        :param index: the node's key or position in it.
        """
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.MarkedYAMLError(problem='no alias (*name): rcl does not read them',
                                       problem_mark=event.start_mark)
        return super().compose_node(parent, index)

    def resolve(self, kind: type, value: Any, implicit: Any) -> str:
        """
        Tag scalars as untagged: rcl types them by their text, not by YAML 1.1's rules.

        :param kind: the node class.
        :param value: the scalar's text.
        :param implicit: whether the tag may be left out.
        """
        return UNTAGGED if kind is ScalarNode else super().resolve(kind, value, implicit)


def yaml_problem(error: yaml.YAMLError) -> str:
    """
    Return a PyYAML error in one line: what is wrong, with the line and column.

    :param error: the parser's error.
    """
    if isinstance(error, yaml.MarkedYAMLError) and error.problem_mark is not None:
        mark = error.problem_mark
        problem = error.problem or error.context or 'a YAML error'
        return f'line {mark.line + 1}, column {mark.column + 1}: {problem}'
    if isinstance(error, yaml.reader.ReaderError):
        return f'character {error.position + 1}: {error.reason}'
    return str(error).splitlines()[0]


def read_yaml(path: str, what: str, error: ErrorClass, max_bytes: int, rcl: bool) -> Any:
    """
    Read one YAML document from a file of at most ``max_bytes``; a key given twice is refused.

    :param path: the file.
    :param what: what the file is, for the message (``'params file'``).
    :param error: the error to raise: ``error(what, path, allowed)``.
    :param max_bytes: larger files are refused before they are parsed.
    :param rcl: type the scalars as rcl_yaml_param_parser does (params files), not as PyYAML.
    :raises ParameterError: of the class ``error``, naming the file, the line and the column.
    """
    try:
        with open(path, 'rb') as stream:
            data = stream.read(max_bytes + 1)
    except OSError as failure:
        raise error(what, path, f'a readable file ({failure.strerror})') from None
    if len(data) > max_bytes:
        raise error(what, path, f'a file of at most {max_bytes} bytes (it has '
                                f'{os.path.getsize(path)})')
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as failure:
        raise error(what, path, f'UTF-8 text (byte {data[failure.start]:#04x} at offset '
                                f'{failure.start} is not)') from None
    try:
        if not rcl:
            return yaml.load(text, Loader=_SafeLoader)  # noqa: S506, a safe loader
        root = yaml.compose(text, Loader=_RclComposer)
        return None if root is None else _rcl_value(root)
    except yaml.YAMLError as failure:
        raise error(what, path, f'valid YAML ({yaml_problem(failure)}); fix the file there'
                    ) from None
    except RecursionError:
        raise error(what, path, f'a {what}, not YAML nested too deeply to read (a few levels '
                                'are enough)') from None
