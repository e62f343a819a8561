"""
Stop signals delivered during a handler's own callback wait for it instead of deadlocking.

Python runs a signal handler between two bytecodes of the main thread, so a second SIGINT can
interrupt the first one's callback while that callback holds a lock: the node's first stop
request sets an Event (which holds its Condition's lock), and a burst of Ctrl-C then called
the second callback inside it, which waited for the same lock forever (the node hung on a
burst of signals under load). Here real signals are sent to this process from inside the
callbacks, at the worst moment, with a non-reentrant lock held.
"""

import os
import signal
import threading

from quat_ref_node.signals import StopSignals


def test_a_signal_inside_a_callback_runs_its_callback_after_it():
    """The second signal's callback runs after the first's, not inside it holding its lock."""
    lock = threading.Lock()
    calls = []

    def first() -> None:
        with lock:
            calls.append('first')
            os.kill(os.getpid(), signal.SIGINT)  # handled before the next line runs
            calls.append('first done')

    def again() -> None:
        acquired = lock.acquire(timeout=2.0)  # inside first() this would time out
        calls.append('again' if acquired else 'again inside first')
        if acquired:
            lock.release()

    with StopSignals(on_first=first, on_again=again) as signals:
        os.kill(os.getpid(), signal.SIGINT)
    assert signals.number == signal.SIGINT
    assert calls == ['first', 'first done', 'again']


def test_a_burst_during_a_callback_runs_one_more_callback_after_it():
    """Five signals during a callback collapse into one more call once it ends; none is lost."""
    calls = []

    def again() -> None:
        calls.append(len(calls))
        if len(calls) < 3:
            for _ in range(5):  # a burst: they collapse into one more call
                os.kill(os.getpid(), signal.SIGTERM)

    with StopSignals(on_first=lambda: calls.append('first'), on_again=again):
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)
    assert calls == ['first', 1, 2]


def test_without_callbacks_the_first_signal_raises_and_the_later_ones_are_ignored():
    """A command's first signal raises Stopped where it runs; none escapes its clean-up."""
    cleaned = []
    try:
        with StopSignals():
            try:
                os.kill(os.getpid(), signal.SIGTERM)
            finally:
                os.kill(os.getpid(), signal.SIGINT)  # during the clean-up: ignored
                cleaned.append(True)
    except BaseException as error:  # Stopped
        assert error.exit_status == 128 + signal.SIGTERM
    assert cleaned == [True]
