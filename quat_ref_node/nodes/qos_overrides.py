"""
rclpy's standard QoS overrides of the virtual gyro's per-tick publishers, checked before use.

rclpy reads ``qos_overrides./TOPIC.publisher.POLICY`` for the policies a publisher declares
(:meth:`QoSOverridingOptions.with_default_policies`: reliability, history, depth): a bad value
would reach the middleware as a traceback (a depth past 32 bits) or a bare message, so each one
is checked first with the range of the node's own parameter; an override nobody declares (a
topic the node does not publish, another policy, a subscription's) changes nothing, which the
node says rather than passing over it as rclpy does.
"""

import dataclasses
import difflib
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence

from rclpy.qos import QoSProfile

from ..core.errors import ParameterError
from ..parameters import check_value, ParameterSpec, QOS_OVERRIDES_PREFIX, SPECS

#: The policies rclpy's default overriding options declare, each checked as the node's own
#: parameter of that policy is (history: the two the node's profiles use).
POLICY_SPECS: Dict[str, ParameterSpec] = {
    'reliability': SPECS['qos_reliability'],
    'history': ParameterSpec('qos_history', 'keep_last', 'QoS history.',
                             choices=('keep_all', 'keep_last')),
    # Depth 0 is a KEEP_ALL profile's: check_publisher_overrides refuses it with keep_last.
    'depth': dataclasses.replace(SPECS['qos_depth'], minimum=0),
}


def override_name(topic: str, policy: str) -> str:
    """
    Return the name of rclpy's override parameter of a publisher's policy.

    :param topic: the resolved topic name (``/imu/data_raw``).
    :param policy: one of :data:`POLICY_SPECS`.
    """
    return f'{QOS_OVERRIDES_PREFIX}{topic}.publisher.{policy}'


def check_publisher_overrides(topic: str, given: Mapping[str, Any], profile: QoSProfile) -> None:
    """
    Refuse a bad override of ``topic``'s publisher, before rclpy reads it.

    :param topic: the resolved topic name.
    :param given: the node's overrides by name (their values).
    :param profile: the publisher's profile before the overrides.
    :raises ParameterError: naming the override, its value and the allowed range.
    """
    for policy, spec in POLICY_SPECS.items():
        name = override_name(topic, policy)
        if name in given:
            check_value(name, given[name], {name: spec})
    depth = override_name(topic, 'depth')
    keep_last = given.get(override_name(topic, 'history'),
                          profile.history.name.lower()) == 'keep_last'
    if keep_last and given.get(depth, profile.depth) < 1:
        raise ParameterError(depth, given.get(depth, profile.depth),
                             f'an integer in [1, {POLICY_SPECS["depth"].maximum}] with history '
                             'keep_last (0 keeps nothing; it is for keep_all)')


def unknown_overrides_note(given: Iterable[str], topics: Sequence[str]) -> Optional[str]:
    """
    Return a one-line note of the QoS overrides that change nothing, with those that would.

    :param given: the names the user set (params files, ``-p``).
    :param topics: the resolved topics whose publishers declare the overrides.
    :returns: the note, or None when every given override is declared.
    """
    declared = [override_name(topic, policy) for topic in topics for policy in POLICY_SPECS]
    unknown = sorted(name for name in set(given)
                     if name.startswith(QOS_OVERRIDES_PREFIX) and name not in declared)
    if not unknown:
        return None
    named = []
    for name in unknown:
        # Topic names hold no dots: TOPIC.ENTITY.POLICY; suggest a topic for a misspelt one.
        topic = name[len(QOS_OVERRIDES_PREFIX):].split('.')[0]
        close = [] if topic in topics else difflib.get_close_matches(topic, topics, n=1)
        named.append(name + (f' (did you mean {close[0]}?)' if close else ''))
    return (f'ignoring {", ".join(named)}: no publisher of this node declares '
            f'{"it" if len(unknown) == 1 else "them"}; it takes '
            f'{override_name("TOPIC", "{" + ",".join(POLICY_SPECS) + "}")} for TOPIC in '
            + ', '.join(sorted(topics)))
