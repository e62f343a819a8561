"""
The truth an estimate is scored against: from the model description or from recorded samples.

An estimate is scored in the frame of the IMU or of the body (:func:`scored_frame`). The truth
functions give that frame's attitude, or its point's position and velocity, exactly at any
integer-ns stamp (:func:`truth_from_model`, :func:`translation_truth_from_model`), or at the
stamps of a recorded truth topic (:func:`truth_from_samples`); :func:`lag_truth_from_model`
gives the attitude with its body rate, for the estimate's lag.
"""

from typing import Callable, Dict, Optional, Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from .lag import LagTruth
from ..algebra.rotation import conjugate, rotate
from ..algebra.timebase import ns_to_seconds
from ..errors import ParameterError
from ..motion.description import ModelDescription
from ..motion.navigation import IDENTITY as NAVIGATION_IDENTITY
from ..motion.ticks import MODEL_TIME_LIMIT_NS

Array = NDArray[numpy.float64]
Stamps = NDArray[numpy.int64]
#: Truth at integer-ns stamps, shape (N, 4); rows of NaN where no truth is known.
TruthFunction = Callable[[Stamps], Array]
#: The body point's true position (m) and velocity (m/s) at integer-ns stamps, reference
#: frame, each (N, 3); rows of NaN where no truth is known.
TranslationTruthFunction = Callable[[Stamps], Tuple[Array, Array]]

#: The frames an estimate is scored in: imu, the IMU's attitude q o q_m and the IMU point
#: (truth/orientation, truth/pose); body, the body's attitude and point (truth/odometry).
SCORED_FRAMES = ('imu', 'body')
#: The choices of the truth frame: auto picks it from the estimate (:func:`scored_frame`).
TRUTH_FRAMES = ('auto', *SCORED_FRAMES)
#: What each scored frame's truth is, for the summary lines.
FRAME_TRUTHS = {'imu': 'attitude q o q_m, position and velocity of the IMU point',
                'body': 'attitude q, position and velocity of the body point'}


def frames_differ(description: ModelDescription) -> bool:
    """
    Return whether the IMU frame's truth differs from the body frame's: a mounting or lever arm.

    :param description: the model description.
    """
    if description.navigation is None:
        return False
    motion = description.build_motion()
    return tuple(motion.mounting) != NAVIGATION_IDENTITY or any(motion.lever_arm)


def scored_frame(description: ModelDescription, truth_frame: str,
                 child_frame_id: Optional[str] = None) -> str:
    """
    Return the frame whose truth an estimate is scored against: ``'imu'`` or ``'body'``.

    ``auto`` (docs/model.md §14): a nav_msgs/Odometry whose child frame is the description's
    body frame is the body's estimate; every other estimate (other types, an Odometry whose
    child frame is the IMU frame or empty) is the IMU's.

    :param description: the model description (its body frame).
    :param truth_frame: one of :data:`TRUTH_FRAMES`.
    :param child_frame_id: the estimate's child frame (Odometry), None for other types.
    :raises ParameterError: for a truth frame not in :data:`TRUTH_FRAMES`.
    """
    if truth_frame not in TRUTH_FRAMES:
        raise ParameterError('truth_frame', truth_frame, 'one of ' + ', '.join(TRUTH_FRAMES))
    if truth_frame != 'auto':
        return truth_frame
    body = description.body_frame_id
    return 'body' if body is not None and child_frame_id == body else 'imu'


def truth_frame_summary(description: ModelDescription, frame: str,
                        truth_frame: str) -> Optional[Dict[str, str]]:
    """
    Return what the summary says of the scored frame, or None where both frames agree.

    Without a mounting or lever arm the IMU and the body have the same truth, and the outputs
    stay as they were before the frame could be chosen.

    :param description: the model description.
    :param frame: the scored frame, ``'imu'`` or ``'body'`` (:func:`scored_frame`).
    :param truth_frame: the requested one, one of :data:`TRUTH_FRAMES`.
    """
    if not frames_differ(description):
        return None
    frame_id = description.frame_id if frame == 'imu' else description.body_frame_id
    return {'frame': frame, 'frame_id': str(frame_id), 'requested': truth_frame}


def _checked_frame(frame: str) -> str:
    """Return the frame, one of :data:`SCORED_FRAMES`, or raise naming it."""
    if frame not in SCORED_FRAMES:
        raise ParameterError('frame', frame, 'one of ' + ', '.join(SCORED_FRAMES))
    return frame


def _frame_attitude(description: ModelDescription, frame: str,
                    rates: bool) -> Callable[[Stamps], Tuple[Array, Optional[Array]]]:
    """
    Return the scored frame's exact attitude (and body rate) at stamps, not masked.

    The one place where an estimate's truth is built from a description: the rotation model's
    :meth:`ReferenceModel.quaternion_at_stamps` and body rate, or with a mounting or lever arm
    the navigation motion's body attitude and rate (:meth:`NavigationMotion.truth_at_stamps`),
    the IMU's being ``q o q_m`` and ``conj(q_m) omega q_m``.

    :param description: the model, its navigation, its t0 and tick length.
    :param frame: one of :data:`SCORED_FRAMES`.
    :param rates: also return the frame's body rates, rad/s, (N, 3); else None for them.
    """
    t0_ns, dt_ns = description.t0_ns, description.dt_ns
    if frames_differ(description):
        motion = description.build_motion()
        norm = numpy.linalg.norm(motion.mounting)
        inverse_mounting = conjugate(numpy.asarray(motion.mounting) / norm)

        def evaluate(stamps: Stamps) -> Tuple[Array, Optional[Array]]:
            states = motion.truth_at_stamps(stamps, t0_ns, dt_ns)
            if frame == 'body':
                return (states.body_quaternion,
                        states.body_angular_velocity if rates else None)
            return (states.imu_quaternion,
                    rotate(inverse_mounting, states.body_angular_velocity) if rates else None)
        return evaluate
    model = description.build_model()

    def evaluate_model(stamps: Stamps) -> Tuple[Array, Optional[Array]]:
        return (model.quaternion_at_stamps(stamps, t0_ns, dt_ns),
                model.angular_velocity(ns_to_seconds(stamps - t0_ns)) if rates else None)
    return evaluate_model


def truth_from_model(description: ModelDescription, frame: str = 'imu') -> TruthFunction:
    """
    Return the analytic attitude truth of a model description, at any integer-ns stamp.

    Stamps on the tick grid give the published truth bit for bit; others are evaluated at
    their own time (no interpolation): :meth:`ReferenceModel.quaternion_at_stamps`, or with a
    mounting or lever arm :meth:`NavigationMotion.truth_at_stamps`. Stamps before t0 or at
    least :data:`~quat_ref_node.core.motion.ticks.MODEL_TIME_LIMIT_NS` after it have no truth (NaN
    rows): the exact evaluation is defined below that limit.

    :param description: the model, its navigation, its t0 and tick length.
    :param frame: ``'imu'``: the IMU's attitude ``q o q_m`` (truth/orientation); ``'body'``:
        the body's ``q`` (truth/odometry). The same without a mounting.
    :raises ParameterError: for another frame.
    """
    evaluate = _frame_attitude(description, _checked_frame(frame), rates=False)
    t0_ns = description.t0_ns

    def truth(stamps_ns: Stamps) -> Array:
        stamps = numpy.asarray(stamps_ns, dtype=numpy.int64).reshape(-1)
        known = _in_model_time(stamps, t0_ns)
        result = numpy.full((len(stamps), 4), numpy.nan)
        result[known] = evaluate(stamps[known])[0]
        return result
    return truth


def lag_truth_from_model(description: ModelDescription, frame: str = 'imu') -> LagTruth:
    """
    Return the scored frame's exact attitude and body rate at integer-ns stamps, for the lag.

    The attitude is :func:`truth_from_model`'s, bit for bit, and the rate that frame's
    (:func:`_frame_attitude`), as :func:`~quat_ref_node.core.scoring.lag.estimate_lag` takes
    them. The lag evaluates the truth at ``t - delta``, which may precede t0: the model's
    series are defined there too, so the stamps within
    :data:`~quat_ref_node.core.motion.ticks.MODEL_TIME_LIMIT_NS` of t0 either way have a
    truth; others give NaN rows (which :func:`estimate_lag` refuses, naming ``truth``).

    :param description: the model, its navigation, its t0 and tick length.
    :param frame: one of :data:`SCORED_FRAMES`.
    :raises ParameterError: for another frame.
    """
    evaluate = _frame_attitude(description, _checked_frame(frame), rates=True)
    t0_ns = description.t0_ns

    def truth(stamps_ns: Stamps) -> Tuple[Array, Array]:
        stamps = numpy.asarray(stamps_ns, dtype=numpy.int64).reshape(-1)
        # t0 is in [0, 2**62] and estimate_lag asks within +-2**62: the difference is an int64.
        offsets = stamps - numpy.int64(t0_ns)
        known = (offsets > -MODEL_TIME_LIMIT_NS) & (offsets < MODEL_TIME_LIMIT_NS)
        quaternions = numpy.full((len(stamps), 4), numpy.nan)
        rates = numpy.full((len(stamps), 3), numpy.nan)
        quaternions[known], rates[known] = evaluate(stamps[known])
        return quaternions, rates
    return truth


def translation_truth_from_model(description: ModelDescription,
                                 frame: str = 'imu') -> TranslationTruthFunction:
    """
    Return the analytic position and velocity of the IMU or the body point of a description.

    Evaluated at each integer-ns stamp exactly
    (:meth:`~quat_ref_node.core.motion.navigation.NavigationMotion.truth_at_stamps`, and
    :meth:`~quat_ref_node.core.motion.navigation.NavigationMotion.imu_motion` for the IMU point);
    without navigation the body pivots at the origin (zero position and velocity). Stamps
    outside model time ``[0, MODEL_TIME_LIMIT_NS)`` have no truth (NaN rows).

    :param description: the model, its navigation, its t0 and tick length.
    :param frame: ``'imu'``: the IMU point, ``r + C r_b`` (truth/pose); ``'body'``: the body
        point (truth/odometry). The same without a lever arm.
    :raises ParameterError: for another frame.
    """
    _checked_frame(frame)
    motion = description.build_motion()

    def truth(stamps_ns: Stamps) -> Tuple[Array, Array]:
        stamps = numpy.asarray(stamps_ns, dtype=numpy.int64).reshape(-1)
        known = _in_model_time(stamps, description.t0_ns)
        positions = numpy.full((len(stamps), 3), numpy.nan)
        velocities = positions.copy()
        states = motion.truth_at_stamps(stamps[known], description.t0_ns, description.dt_ns)
        if frame == 'imu':
            positions[known], velocities[known] = motion.imu_motion(states)
        else:
            positions[known], velocities[known] = states.position, states.velocity
        return positions, velocities
    return truth


def _in_model_time(stamps: Stamps, t0_ns: int) -> NDArray[numpy.bool_]:
    """Return which stamps lie in model time ``[0, MODEL_TIME_LIMIT_NS)`` after ``t0_ns``."""
    known = stamps >= t0_ns
    # Subtracted only where both are >= 0, so that the difference cannot overflow int64.
    known[known] = stamps[known] - t0_ns < MODEL_TIME_LIMIT_NS
    return known


def truth_from_samples(stamps_ns: ArrayLike, quaternions: ArrayLike) -> TruthFunction:
    """
    Return truth known only at given stamps (a recorded truth topic), matched exactly.

    :param stamps_ns: the stamps, int64 ns, any order.
    :param quaternions: the attitudes there, shape (N, 4), scalar first.
    """
    order = numpy.argsort(numpy.asarray(stamps_ns, dtype=numpy.int64), kind='stable')
    known = numpy.asarray(stamps_ns, dtype=numpy.int64)[order]
    values = numpy.asarray(quaternions, dtype=float).reshape(-1, 4)[order]

    def truth(stamps: Stamps) -> Array:
        stamps = numpy.asarray(stamps, dtype=numpy.int64)
        index = numpy.clip(numpy.searchsorted(known, stamps), 0, max(len(known) - 1, 0))
        result = numpy.full((len(stamps), 4), numpy.nan)
        if len(known):
            hit = known[index] == stamps
            result[hit] = values[index[hit]]
        return result
    return truth
