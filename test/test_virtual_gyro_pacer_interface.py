"""
Both pacers are a TickPacer, member by member, and the node uses no other member of a pacer.

A member the node starts to use, or a pacer whose signature changes, fails here: the interface
is the Protocol in quat_ref_node/nodes/pacing.py, not a docstring's promise.
"""

import ast
import inspect
import os
from typing import Callable, get_type_hints

import pytest
from quat_ref_node.nodes import virtual_gyro
from quat_ref_node.nodes.pacing import Pacer, TickPacer
from quat_ref_node.nodes.ros_clock_pacing import RosClockPacer
from rclpy.clock import Clock, ClockType

DT_NS = 10_000_000
#: What the node uses of one pacer class alone, in the clock mode that has it.
MODE_MEMBERS = {'on_overload': Pacer, 'first_stamp_ns': RosClockPacer, 'close': RosClockPacer,
                'jumped_back': RosClockPacer, 'waiting_since_ns': RosClockPacer}


def protocol_members() -> dict:
    """Return the members of :class:`TickPacer`: name -> function, property or annotation."""
    members = {name: value for name, value in vars(TickPacer).items()
               if not name.startswith('_') and (inspect.isfunction(value)
                                                or isinstance(value, property))}
    members.update(get_type_hints(TickPacer))
    return members


def without_self(signature: inspect.Signature) -> inspect.Signature:
    """
    Return the signature without its first parameter.

    :param signature: a method's signature as its class holds it.
    """
    return signature.replace(parameters=list(signature.parameters.values())[1:])


def build(kind: type):
    """
    Return a pacer of the class, as the node builds it.

    :param kind: :class:`Pacer` or :class:`RosClockPacer`.
    """
    if kind is Pacer:
        return Pacer(DT_NS, 1.0)
    return RosClockPacer(Clock(clock_type=ClockType.ROS_TIME), DT_NS)


@pytest.fixture(params=[Pacer, RosClockPacer], ids=lambda kind: kind.__name__)
def pacer(request):
    """Yield each pacer."""
    built = build(request.param)
    yield built
    if isinstance(built, RosClockPacer):
        built.close()


def test_each_pacer_is_a_tick_pacer(pacer):
    """The runtime check of the Protocol: every member is there."""
    assert isinstance(pacer, TickPacer)


@pytest.mark.parametrize('name', sorted(protocol_members()))
def test_each_member_has_the_protocols_signature(pacer, name):
    """Methods take the same parameters and return the same type; properties and data too."""
    expected = protocol_members()[name]
    kind = type(pacer)
    found = inspect.getattr_static(kind, name, None)
    if isinstance(expected, property):
        assert isinstance(found, property), f'{kind.__name__}.{name} is not a property'
        assert (get_type_hints(found.fget)['return']
                == get_type_hints(expected.fget)['return']), name
    elif inspect.isfunction(expected):
        signature = without_self(inspect.signature(expected))
        if found is None:  # a callable the constructor takes (Pacer's clock)
            hint = get_type_hints(kind.__init__)[name]
            assert hint == Callable[[parameter.annotation for parameter in
                                     signature.parameters.values()],
                                    signature.return_annotation], (kind.__name__, name, hint)
        else:
            assert inspect.signature(getattr(pacer, name)) == signature, (kind.__name__, name)
    else:
        assert isinstance(getattr(pacer, name), expected), (kind.__name__, name)


def node_pacer_uses():
    """Return the members the node reads, calls or sets on ``self.pacer``, and its annotation."""
    path = os.path.abspath(virtual_gyro.__file__)
    tree = ast.parse(open(path, encoding='utf-8').read())
    used, annotations = set(), []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute)
                and node.value.attr == 'pacer' and isinstance(node.value.value, ast.Name)
                and node.value.value.id == 'self'):
            used.add(node.attr)
        elif (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Attribute)
              and node.target.attr == 'pacer'):
            annotations.append(ast.unparse(node.annotation))
    return used, annotations


def test_the_node_uses_exactly_the_protocol_and_the_modes_own_members():
    """Typed as the Protocol; every other member it uses is one mode's, on that class."""
    used, annotations = node_pacer_uses()
    assert annotations == ['TickPacer']
    assert used - set(MODE_MEMBERS) == set(protocol_members())
    for name, kind in MODE_MEMBERS.items():
        assert name in used, f'the node no longer uses {name}: drop it from MODE_MEMBERS'
        instance = build(kind)
        assert hasattr(instance, name), (kind.__name__, name)
        if isinstance(instance, RosClockPacer):
            instance.close()
