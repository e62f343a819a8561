"""
What the virtual gyro knows of its subscribers: matched before tick 0, acknowledged at the end.

Delivery: with ``wait_for_subscribers`` the run starts only once the subscribers discovery
reports are matched by the per-tick publishers (:func:`wait_for_subscribers`); at the end the
node waits up to ``linger`` s for every reliable subscriber's acknowledgement
(:func:`wait_for_acknowledgements`); :class:`DeliveryStats` keeps what the summary line says.
"""

import time
from typing import Callable, List, Optional, Sequence, Tuple

from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

#: What rclpy raises when the middleware refuses to publish.
RCLError = rclpy_implementation.RCLError

#: One wait of the middleware for acknowledgements, s: it holds the GIL, so keep it short.
ACK_SLICE_S = 0.05
#: A pause between attempts that lets the executor thread run (the middleware's waits hold the
#: GIL), s.
YIELD_S = 0.001
#: How often a wait for subscribers says what it is waiting for, s.
WAIT_REPORT_S = 5.0
#: How long the subscribers must stay matched before tick 0, s: a node announces its
#: subscriptions one by one, within milliseconds.
SETTLE_S = 0.2


class DeliveryStats:
    """What the publishers know about delivery: back-pressure and the acknowledgements."""

    def __init__(self) -> None:
        """Start with nothing held back and nothing known about the end."""
        self.held_back = 0
        self.held_back_s = 0.0
        #: True once every reliable subscriber acknowledged everything; None: not waited for.
        self.acknowledged: Optional[bool] = None
        self.reliable = 0
        self.best_effort = 0
        self.partial_tick: Optional[Tuple[int, List[str]]] = None
        #: Since when (time.monotonic) the tick being published waits for acknowledgements.
        self.held_since: Optional[float] = None

    def summary(self, linger_s: float) -> str:
        """
        Return the delivery part of the summary line.

        :param linger_s: how long the node waited for acknowledgements, s.
        """
        parts = []
        if self.reliable:
            if self.acknowledged:
                parts.append(f'{self.reliable} reliable subscription(s) acknowledged every '
                             'message')
            elif self.acknowledged is None:
                parts.append(f'{self.reliable} reliable subscription(s), not waited for (linger '
                             '0 or a second signal)')
            else:
                parts.append(f'{self.reliable} reliable subscription(s) had not acknowledged '
                             f'every message after {linger_s:g} s: the last ticks may be '
                             'missing there')
        if self.best_effort:
            parts.append(f'{self.best_effort} best-effort subscription(s): losses there are '
                         'not visible to the publisher')
        if not parts:
            parts.append('no subscriber at the end')
        if self.held_back:
            parts.append(f'held back {self.held_back} time(s), {self.held_back_s:.3f} s, for '
                         'slow reliable subscribers')
        if self.partial_tick is not None:
            tick, sent = self.partial_tick
            parts.append(f'tick {tick} cut short by a second signal after '
                         f'{", ".join(sent) or "no message"}')
        return 'delivery: ' + ', '.join(parts)


def can_match(publisher: Publisher, subscription: QoSProfile) -> bool:
    """
    Return whether a subscription's QoS can match a per-tick publisher.

    The request/offer rules that can fail between these publishers (volatile, no deadline,
    automatic liveliness) and a subscription: reliability and durability.

    :param publisher: the publisher.
    :param subscription: the subscription's QoS, as discovery reports it.
    """
    reliable = publisher.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    return ((reliable or subscription.reliability != ReliabilityPolicy.RELIABLE)
            and subscription.durability != DurabilityPolicy.TRANSIENT_LOCAL)


def unmatched_subscriptions(node: Node, publishers: Sequence[Publisher], wanted: int) -> str:
    """
    Return what is still missing before tick 0, in words; '' when nothing is.

    :param node: the publishing node (its graph view).
    :param publishers: the per-tick publishers.
    :param wanted: the number of subscribing nodes to wait for.
    """
    nodes = set()
    missing = []
    for publisher in publishers:
        reported = [info for info in node.get_subscriptions_info_by_topic(
            publisher.topic_name) if can_match(publisher, info.qos_profile)]
        nodes.update((info.node_namespace, info.node_name) for info in reported)
        matched = publisher.get_subscription_count()
        if matched < len(reported):
            missing.append(f'{publisher.topic_name} {matched} of {len(reported)} matched')
    if len(nodes) < wanted:
        missing.insert(0, f'{len(nodes)} of {wanted} subscribing node(s)')
    return ', '.join(missing)


def wait_for_subscribers(node: Node, publishers: Sequence[Publisher], wanted: int,
                         stopped: Callable[[], bool]) -> bool:
    """
    Wait until ``wanted`` nodes subscribe and every reported subscription is matched.

    The subscriptions must stay matched for SETTLE_S in a row: a node's later subscriptions
    are announced within that time. What is missing is logged every WAIT_REPORT_S.

    :param node: the publishing node (its graph view and logger).
    :param publishers: the per-tick publishers.
    :param wanted: the number of subscribing nodes.
    :param stopped: polled between looks (it may wait a little); True ends the wait.
    :returns: True when matched, False when stopped first.
    """
    reported_at = None
    settled_at = None
    while True:
        missing = unmatched_subscriptions(node, publishers, wanted)
        now = time.monotonic()
        if missing:
            settled_at = None
        elif settled_at is None:
            settled_at = now
        elif now - settled_at >= SETTLE_S:
            return True
        if missing and (reported_at is None or now - reported_at >= WAIT_REPORT_S):
            reported_at = now
            node.get_logger().info('waiting for subscribers before tick 0: ' + missing)
        if stopped():
            return False


def subscriber_counts(node: Node, publishers: Sequence[Publisher]) -> Tuple[int, int]:
    """
    Return the (reliable, best effort) subscriptions of the publishers' topics.

    :param node: the publishing node (its graph view).
    :param publishers: the per-tick publishers.
    """
    reliable = best_effort = 0
    for publisher in publishers:
        for info in node.get_subscriptions_info_by_topic(publisher.topic_name):
            if info.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                reliable += 1
            else:
                best_effort += 1
    return reliable, best_effort


def wait_for_acknowledgements(publishers: Sequence[Publisher], linger_s: float,
                              stopped: Callable[[], bool]) -> bool:
    """
    Wait up to ``linger_s`` until every reliable subscriber acknowledged every message.

    :param publishers: the per-tick publishers.
    :param linger_s: the longest wait, s.
    :param stopped: polled between waits; True ends the wait.
    :returns: True if every publisher's messages were acknowledged.
    """
    end = time.monotonic() + linger_s
    waiting: List[Publisher] = list(publishers)
    while waiting and not stopped():
        if waiting[0].wait_for_all_acked(Duration(seconds=ACK_SLICE_S)):
            waiting.pop(0)
        elif time.monotonic() >= end:
            break
        time.sleep(YIELD_S)
    return not waiting


def publish_held(publisher: Publisher, data: bytes, delivery: DeliveryStats,
                 abandoned: Callable[[], bool], context_ok: Callable[[], bool]) -> bool:
    """
    Publish on a KEEP_ALL publisher, waiting for acknowledgements while its history is full.

    The middleware refuses a message once the history has stayed full for its blocking time
    (Fast DDS: 100 ms) of messages a reliable subscriber has not acknowledged (sim mode with
    backpressure): the message then waits for those acknowledgements, woken by them, and is
    published again; the hold-ups are counted.

    :param publisher: the publisher (KEEP_ALL history).
    :param data: the message's CDR bytes.
    :param delivery: where the hold-ups are counted.
    :param abandoned: True once delivery is given up (a second signal).
    :param context_ok: False once the ROS context is shut down (then the refusal is raised).
    :returns: True when published, False when abandoned first.
    """
    refused_at: Optional[float] = None
    while True:
        try:
            publisher.publish(data)
            break
        except RCLError:
            if not context_ok():
                raise
            if refused_at is None:
                refused_at = delivery.held_since = time.monotonic()
                delivery.held_back += 1
            # In slices: the wait holds the GIL, and a second signal ends it.
            while not abandoned():
                if publisher.wait_for_all_acked(Duration(seconds=ACK_SLICE_S)):
                    break
            else:
                return False
    if refused_at is not None:
        delivery.held_back_s += time.monotonic() - refused_at
        delivery.held_since = None
    return True
