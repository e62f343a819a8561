"""
The estimate feed: estimates, one at a time, into an error tracker in batches.

:class:`EstimateFeed` is the path of both evaluators into an
:class:`~quat_ref_node.core.scoring.tracker.ErrorTracker`: it counts the messages without an
orientation, holds the estimates that arrive before the truth is known, and adds the others a
batch at a time.
"""

from collections import deque
from typing import Callable, Deque, List, Optional, Tuple

import numpy
from numpy.typing import NDArray

from .consistency import COVARIANCE_NOT_PROVIDED
from .tracker import ErrorSamples, ErrorTracker

Array = NDArray[numpy.float64]

#: An estimate: its stamp (int ns), its attitude (scalar first, any nonzero norm) and the
#: covariance of its rotation, (3, 3) rad^2 about the reference axes, or None if it has none.
Sample = Tuple[int, Array, Optional[Array]]
#: What an estimate carries of the translation: its position (3,), m, in its reference frame,
#: and its body-frame velocity (3,), m/s, or None if it has none.
Translation = Tuple[Array, Optional[Array]]


class EstimateFeed:
    """
    Estimates, one at a time, into an :class:`ErrorTracker` in batches: both evaluators' path.

    Each estimate is a :data:`Sample`, or None for a message that carries no orientation
    (rejected as ``no_orientation``); reasons found without a message go to :meth:`reject`.
    Samples are added to the tracker ``batch_size`` at a time (one vectorized
    :meth:`ErrorTracker.add` each; :meth:`flush` adds the rest), and the errors of the
    accepted ones are handed to ``on_errors``.

    A feed can start before its truth is known (a live monitor waiting for the model
    description): it then holds up to ``hold_limit`` samples, dropping the oldest as
    ``before_model``, and its tracker only counts rejections, until :meth:`start` gives the
    tracker with the truth.
    """

    def __init__(self, tracker: ErrorTracker, batch_size: int = 1,
                 on_errors: Optional[Callable[[ErrorSamples], None]] = None,
                 hold_limit: Optional[int] = None) -> None:
        """
        Start with no samples.

        :param tracker: the tracker fed (while holding: the one that counts rejections).
        :param batch_size: samples per :meth:`ErrorTracker.add`.
        :param on_errors: called with the result of each :meth:`ErrorTracker.add`, if given.
        :param hold_limit: None when the tracker's truth is known; else the number of samples
            held until :meth:`start`.
        """
        self.tracker = tracker
        self.batch_size = batch_size
        self._on_errors = on_errors
        self._hold_limit = hold_limit
        self._samples: Deque[Tuple[Sample, Optional[Translation]]] = deque()

    @property
    def holding(self) -> bool:
        """Return whether samples are held until the truth is known."""
        return self._hold_limit is not None

    @property
    def held(self) -> int:
        """Return the number of samples held until the truth is known (0 once it is)."""
        return len(self._samples) if self.holding else 0

    def add(self, sample: Optional[Sample], translation: Optional[Translation] = None) -> None:
        """
        Take one estimate, in arrival order.

        :param sample: its stamp and attitude, or None if its message has no orientation.
        :param translation: its position and velocity, or None if it carries none.
        """
        if sample is None:
            self.tracker.reject('no_orientation')
            return
        if self.holding and len(self._samples) == self._hold_limit:
            self._samples.popleft()
            self.tracker.reject('before_model')
        self._samples.append((sample, translation))
        if not self.holding and len(self._samples) >= self.batch_size:
            self.flush()

    def reject(self, reason: str, count: int = 1) -> None:
        """
        Count estimates rejected before there is a sample (see :data:`REJECTIONS`).

        :param reason: a key of :data:`REJECTIONS`.
        :param count: how many.
        """
        self.tracker.reject(reason, count)

    def flush(self) -> None:
        """Add the samples taken since the last add to the tracker (none while holding)."""
        if self.holding or not self._samples:
            return
        samples, translations = zip(*self._samples)
        stamps, quaternions, given = zip(*samples)
        self._samples.clear()
        covariances: Optional[List[Array]] = None
        if any(covariance is not None for covariance in given):
            covariances = [COVARIANCE_NOT_PROVIDED if covariance is None else covariance
                           for covariance in given]
        positions = velocities = None
        if any(translation is not None for translation in translations):
            none = numpy.full(3, numpy.nan)
            positions = numpy.array([none if t is None else t[0] for t in translations])
            velocities = numpy.array([none if t is None or t[1] is None else t[1]
                                      for t in translations])
        errors = self.tracker.add(numpy.array(stamps, dtype=numpy.int64), numpy.array(quaternions),
                                  None if covariances is None else numpy.array(covariances),
                                  positions, velocities)
        if self._on_errors is not None:
            self._on_errors(errors)

    def start(self, tracker: ErrorTracker) -> None:
        """
        Continue with ``tracker``, whose truth is known: the statistics start again.

        While holding, ``tracker`` takes the rejections counted so far and the held samples
        (in one add); otherwise the samples taken so far go to the previous tracker first.

        :param tracker: the new tracker.
        """
        if self.holding:
            for reason, count in self.tracker.rejected.items():
                tracker.reject(reason, count)
            self._hold_limit = None
        else:
            self.flush()
        self.tracker = tracker
        self.flush()
