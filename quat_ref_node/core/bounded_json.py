"""
Bounded JSON: descriptions that any node or bag may send are checked before they are parsed.

A description text is refused when it is not a str, longer than its limit, nested deeper than
its structure needs (``json.loads`` recurses once per level and dies of RecursionError at
about 100000), holds NaN, Infinity or numbers that overflow, or lacks its format and version.
"""

import json
import math
import re
from typing import Any, Dict

from .errors import DescriptionError

#: Characters of a refused text quoted in the error message.
QUOTED_PREFIX = 80


# The characters that open or close a JSON string, array or object, or escape in a string.
_STRUCTURE = re.compile(r'[][{}"\\]')


def nesting_depth(text: str, limit: int) -> int:
    """
    Return how deep JSON ``text`` nests arrays and objects, or ``limit + 1`` if deeper.

    One pass without recursion over its brackets; those inside strings do not count. For
    invalid JSON the result still bounds the depth a parser reaches before it fails.

    :param text: the JSON text.
    :param limit: the depth beyond which scanning stops.
    """
    depth = deepest = 0
    in_string = False
    escaped_at = -1  # the position of the character after a backslash in a string
    for match in _STRUCTURE.finditer(text):
        character = match.group()
        if in_string:
            if match.start() == escaped_at:
                continue
            if character == '\\':
                escaped_at = match.end()
            elif character == '"':
                in_string = False
        elif character == '"':
            in_string = True
        elif character in '[{':
            depth += 1
            deepest = max(deepest, depth)
            if deepest > limit:
                break
        elif character in ']}':
            depth -= 1
    return deepest


def parse_description(text: object, kind: str, format_name: str, format_version: int,
                      max_bytes: int, max_depth: int) -> Dict[str, Any]:
    """
    Return the JSON object of a description's text, checked for size, depth and format.

    :param text: the text, from anywhere.
    :param kind: what it describes, for the messages (e.g. ``'model description'``).
    :param format_name: the value its ``format`` field must have.
    :param format_version: the value its ``format_version`` field must have.
    :param max_bytes: the longest text accepted, UTF-8 bytes.
    :param max_depth: the deepest nesting of arrays and objects accepted.
    :raises DescriptionError: naming the first reason it is refused.
    """
    if not isinstance(text, str):
        raise DescriptionError(kind, type(text).__name__, 'JSON text (a str)')
    quoted = text[:QUOTED_PREFIX]
    if len(text) > max_bytes or len(text.encode('utf-8', 'surrogatepass')) > max_bytes:
        raise DescriptionError(kind, quoted, f'at most {max_bytes} bytes of JSON')
    if nesting_depth(text, max_depth) > max_depth:
        raise DescriptionError(kind, quoted, f'JSON nested at most {max_depth} deep')

    def finite(token: str) -> float:
        value = float(token)
        if not math.isfinite(value):  # e.g. 1e999, which float() rounds to inf
            raise DescriptionError(kind, token, 'finite numbers')
        return value

    def no_constant(token: str) -> float:
        raise DescriptionError(kind, token, 'finite numbers (NaN and Infinity are not JSON)')
    try:
        data = json.loads(text, parse_float=finite, parse_constant=no_constant)
    except DescriptionError:
        raise
    except ValueError as error:
        raise DescriptionError(kind, quoted, f'valid JSON ({error})') from None
    if not isinstance(data, dict) or data.get('format') != format_name:
        raise DescriptionError(kind, quoted, f'a JSON object with "format": "{format_name}"')
    version = data.get('format_version')
    if isinstance(version, bool) or version != format_version:  # True == 1 in Python
        raise DescriptionError('format_version', version,
                               f'{format_version} (written by a different quat_ref_node)')
    return data
