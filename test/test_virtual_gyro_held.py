"""
A tick held back by a full KEEP_ALL history waits for the acknowledgements, not a fixed sleep.

A stand-in publisher refuses messages until its subscriber has acknowledged some, as the
middleware refuses them while the history is full; the real one is covered end to end by
test_virtual_gyro_delivery.py (a stalled subscriber holds the node back, loses nothing).
"""

from typing import List

import pytest
from quat_ref_node.nodes import subscribers
from quat_ref_node.nodes.subscribers import DeliveryStats, publish_held, RCLError
from rclpy.duration import Duration


class FullHistory:
    """A KEEP_ALL publisher whose history is full until its subscriber acknowledges."""

    def __init__(self, unacknowledged_waits: int) -> None:
        """
        Start full.

        :param unacknowledged_waits: the waits for acknowledgements that time out first.
        """
        self.unacknowledged_waits = unacknowledged_waits
        self.full = True
        self.sent: List[bytes] = []
        self.waits: List[Duration] = []

    def publish(self, data: bytes) -> None:
        """
        Send ``data``, or refuse it while the history is full, as the middleware does.

        :param data: the message's bytes.
        """
        if self.full:
            raise RCLError('Failed to publish: cannot publish data')
        self.sent.append(data)

    def wait_for_all_acked(self, timeout: Duration) -> bool:
        """
        Wait for the acknowledgements: the first ones time out, then the history has room.

        :param timeout: the longest wait.
        """
        self.waits.append(timeout)
        if len(self.waits) <= self.unacknowledged_waits:
            return False
        self.full = False
        return True


@pytest.fixture
def no_sleep(monkeypatch):
    """Fail a test whose code sleeps a fixed time instead of waiting for an event."""
    def refuse(seconds: float) -> None:
        raise AssertionError(f'slept {seconds} s instead of waiting for acknowledgements')
    monkeypatch.setattr(subscribers.time, 'sleep', refuse)


def test_a_held_message_waits_for_the_acknowledgements_then_goes_out(no_sleep):
    """Refused: it waits on the acknowledgements (in slices), then is published once."""
    publisher = FullHistory(unacknowledged_waits=2)
    delivery = DeliveryStats()
    assert publish_held(publisher, b'tick', delivery, lambda: False, lambda: True)
    assert publisher.sent == [b'tick']
    assert len(publisher.waits) == 3
    assert all(0 < wait.nanoseconds <= 100_000_000 for wait in publisher.waits)
    assert delivery.held_back == 1 and delivery.held_since is None
    assert delivery.held_back_s >= 0.0


def test_a_second_signal_ends_the_wait_for_acknowledgements(no_sleep):
    """Abandoned while held: nothing is published and the call says so."""
    publisher = FullHistory(unacknowledged_waits=10**9)
    waits = iter([False, False, True])
    delivery = DeliveryStats()
    assert not publish_held(publisher, b'tick', delivery, lambda: next(waits), lambda: True)
    assert publisher.sent == [] and len(publisher.waits) == 2
    assert delivery.held_back == 1


def test_a_refusal_after_shutdown_is_raised():
    """A refusal because the context is gone is not a full history: it is raised."""
    with pytest.raises(RCLError):
        publish_held(FullHistory(0), b'tick', DeliveryStats(), lambda: False, lambda: False)
