"""
ModelDescription.from_json refuses any text that is not a description, whatever it holds.

Its text comes from any node on the ROS domain and from any bag, so it must raise
ParameterError, never anything else, and never parse unbounded input: too long, too deeply
nested, not a str, not JSON, non-finite numbers, wrong field types.
"""

import json
import random

import pytest
from quat_ref_node.core.bounded_json import nesting_depth
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.motion.description import (MAX_DESCRIPTION_BYTES, MAX_DESCRIPTION_DEPTH,
                                                   ModelDescription)

DESCRIPTION = ModelDescription('three_frequency', {'k1': 0.3, 'k2': -0.2, 'k3': 0.5},
                               dt_ns=10_000_000, t0_ns=5_000_000_000, gravity=9.80665,
                               package_version='test')
FIELDS = json.loads(DESCRIPTION.to_json())


def with_fields(**changes) -> str:
    """Return the description's JSON with some fields changed (None: removed), as UTF-8."""
    data = {**FIELDS, **changes}
    return json.dumps({name: value for name, value in data.items() if value is not None},
                      ensure_ascii=False)


def refused(text) -> ParameterError:
    """Return the ParameterError that from_json raises for ``text`` (fail if none)."""
    with pytest.raises(ParameterError) as raised:
        ModelDescription.from_json(text)
    return raised.value


def test_a_real_description_is_small_shallow_and_accepted():
    """What virtual_gyro writes is far below the limits and round-trips."""
    text = DESCRIPTION.to_json()
    assert len(text.encode()) < 1024 and nesting_depth(text, 100) == 2
    assert ModelDescription.from_json(text) == DESCRIPTION


@pytest.mark.parametrize('text', [
    '[' * 100000 + ']' * 100000,  # beyond the size limit too
    '[' * 1000 + ']' * 1000,  # within the size limit: refused for its depth alone
    # One level beyond the limit, under a field and under a new one: the limit is what the
    # deepest navigation settings need (a harmonic term's amplitudes), and no more.
    with_fields(parameters={'k1': json.loads('[' * (MAX_DESCRIPTION_DEPTH - 1) + '0.3'
                                             + ']' * (MAX_DESCRIPTION_DEPTH - 1)),
                            'k2': -0.2, 'k3': 0.5}),
    with_fields(comment=json.loads('{"a": ' * MAX_DESCRIPTION_DEPTH + '1'
                                   + '}' * MAX_DESCRIPTION_DEPTH)),
])
def test_deep_nesting_is_refused_before_parsing(text):
    """Nesting beyond the limit raises ParameterError (json.loads would raise RecursionError)."""
    error = refused(text)
    assert error.name == 'model description' and error.value == text[:80]
    limit = 'bytes' if len(text) > MAX_DESCRIPTION_BYTES else f'at most {MAX_DESCRIPTION_DEPTH}'
    assert limit in str(error)


def test_the_size_limit_counts_utf8_bytes():
    """Exactly the limit is accepted; one byte more, or fewer characters of 2 bytes, is not."""
    text = DESCRIPTION.to_json()
    padded = text + ' ' * (MAX_DESCRIPTION_BYTES - len(text))  # JSON allows trailing spaces
    assert ModelDescription.from_json(padded) == DESCRIPTION
    error = refused(padded + ' ')
    assert error.value == text[:80] and f'at most {MAX_DESCRIPTION_BYTES} bytes' in str(error)
    wide = with_fields(comment='\u00e9' * (MAX_DESCRIPTION_BYTES // 2))  # 2 bytes each
    assert len(wide) < MAX_DESCRIPTION_BYTES < len(wide.encode())
    assert 'bytes' in str(refused(wide))


def test_a_huge_frame_or_name_is_refused():
    """A frame is copied into every error message: names are bounded too."""
    error = refused(with_fields(frame_id='x' * 5000))
    assert error.name == 'frame_id' and 'at most 256 characters' in str(error)
    assert len(str(error)) < 300


@pytest.mark.parametrize('text, kind', [
    (None, 'NoneType'), (5, 'int'), (b'{}', 'bytes'), (bytearray(b'{}'), 'bytearray'),
    (['{}'], 'list'),
])
def test_non_str_input_is_refused(text, kind):
    """Only a str is JSON text: anything else raises ParameterError naming its type."""
    error = refused(text)
    assert error.value == kind and 'a str' in str(error)


@pytest.mark.parametrize('text', ['', 'not json', '{', '{"format": ', '"\\', '[1, 2',
                                  '{"a": 1} trailing', '\ud800'])
def test_non_json_is_refused(text):
    """Text that is not JSON raises ParameterError quoting it."""
    error = refused(text)
    assert error.name == 'model description' and error.value == text[:80]


@pytest.mark.parametrize('token', ['NaN', 'Infinity', '-Infinity', '1e999', '-1e400'])
@pytest.mark.parametrize('where', ['k1', 'gravity', 'comment'])
def test_non_finite_numbers_are_refused_anywhere(token, where):
    """json.loads accepts NaN, Infinity and overflowing literals; a description never does."""
    placeholder = 123456.5
    if where == 'k1':
        text = with_fields(parameters={'k1': placeholder, 'k2': -0.2, 'k3': 0.5})
    else:
        text = with_fields(**{where: placeholder})
    error = refused(text.replace(repr(placeholder), token))
    assert error.value == token and 'finite numbers' in str(error)


@pytest.mark.parametrize('changes, name', [
    ({'parameters': None}, 'model description'),
    ({'t0_ns': None}, 'model description'),
    ({'parameters': [1, 2]}, 'parameters'),
    ({'parameters': 'k1=1'}, 'parameters'),
    ({'parameters': {'k1': True, 'k2': 0.0, 'k3': 0.0}}, 'k1'),
    ({'parameters': {'k1': '0.3', 'k2': 0.0, 'k3': 0.0}}, 'k1'),
    ({'parameters': {'k1': None, 'k2': 0.0, 'k3': 0.0}}, 'k1'),
    ({'parameters': {'k1': 0.3}}, 'parameters'),  # k2, k3 missing
    ({'parameters': {'k1': 0.3, 'k2': 0.0, 'k3': 0.0, 'k4': 1.0}}, 'parameters'),
    ({'parameters': {'k1': 10**400, 'k2': 0.0, 'k3': 0.0}}, 'k1'),
    ({'parameters': {'k1': 2e4, 'k2': 0.0, 'k3': 0.0}}, 'k1'),
    ({'model': ['three_frequency']}, 'model'),
    ({'model': 'spinning_top'}, 'model'),
    ({'dt_ns': 0}, 'dt_ns'),
    ({'dt_ns': True}, 'dt_ns'),
    ({'dt_ns': 1e7}, 'dt_ns'),
    ({'t0_ns': -1}, 't0_ns'),
    ({'t0_ns': 2**62 + 1}, 't0_ns'),
    ({'t0_ns': 10**30}, 't0_ns'),
    ({'t0_ns': False}, 't0_ns'),
    ({'gravity': True}, 'gravity'),
    ({'gravity': -9.8}, 'gravity'),
    ({'frame_id': 5}, 'frame_id'),
    ({'reference_frame_id': {'a': 1}}, 'reference_frame_id'),
    ({'package_version': 3}, 'package_version'),
    ({'format_version': True}, 'format_version'),
    ({'format': None}, 'model description'),
])
def test_wrong_field_types_and_ranges_are_refused(changes, name):
    """Valid JSON with a missing, mistyped or out-of-range field names that field."""
    assert refused(with_fields(**changes)).name == name


def test_brackets_and_escapes_inside_strings_do_not_nest():
    """Brackets, quotes and backslashes inside strings are text, not structure."""
    description = ModelDescription.from_json(with_fields(frame_id='[[[{{"\\"]', comment='\\'))
    assert description.frame_id == '[[[{{"\\"]'


def random_value(rng: random.Random, depth: int):
    """Return a random JSON value nested ``depth`` deep, strings full of JSON syntax."""
    if depth == 0:
        return rng.choice([rng.random(), None, True, ''.join(
            rng.choice('[]{}"\\ab,:') for _ in range(rng.randrange(8)))])
    children = [random_value(rng, rng.randrange(depth)) for _ in range(rng.randrange(3))]
    children.append(random_value(rng, depth - 1))
    if rng.random() < 0.5:
        return children
    return {f'k{i}[{{"\\': child for i, child in enumerate(children)}


def depth_of(value) -> int:
    """Return the nesting depth of a parsed JSON value, by recursion over the objects."""
    if isinstance(value, list):
        return 1 + max((depth_of(child) for child in value), default=0)
    if isinstance(value, dict):
        return 1 + max((depth_of(child) for child in value.values()), default=0)
    return 0


def test_nesting_depth_agrees_with_the_parsed_structure():
    """The scan's depth equals the depth of what json.loads builds, for random JSON."""
    rng = random.Random(3)
    for _ in range(300):
        text = json.dumps(random_value(rng, rng.randrange(7)), ensure_ascii=rng.random() < 0.5)
        assert nesting_depth(text, 100) == depth_of(json.loads(text)), text
        assert nesting_depth(text, 1) == min(depth_of(json.loads(text)), 2), text
