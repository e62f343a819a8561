"""
Attitude filters users already trust, behind the user-estimator interface (docs/estimators.md).

Each ``make_*`` is a factory of docs/montecarlo.md's interface, ``factory(setup) -> step``,
``step(stamps_ns, dtheta, dv, mag) -> quaternions``, so each is also an example of it:
VQF (``vqf``), x-io's Fusion (``imufusion``), the Madgwick, Mahony and EKF filters of the
``ahrs`` package, and ``gtsam``'s IMU preintegration (strapdown: the gyro alone makes its
attitude). Each library is imported when its factory is called, so the core loads without
them, and a missing one is an :class:`~quat_ref_node.core.errors.ExtraError` naming
the ``estimators`` extra.

What every adapter does the same way, in one place here:

- units: the gyro's mean rate ``dtheta / dt`` (rad/s, or deg/s for Fusion), the mean specific
  force ``dv / dt`` (m/s², or in units of the motion's g for Fusion), the tick ``dt`` as the
  sample period;
- frames: the package's quaternions are scalar first, IMU -> reference, with the reference z
  axis up; every library here uses that order and meaning, with z up in its earth frame, so
  the initial attitude goes in as it is and the estimates come out as they are;
- the accelerometer's half-tick (docs/model.md §9): a tick's mean force is the force at the
  tick's midpoint, but each library pairs the sample it is given with one attitude:
  :class:`ForcePairing` feeds it the force at that attitude's instant, to second order;
- the magnetometer is not used: these are the 6D (gyro and accelerometer) filters, whose
  heading is the initial attitude's, carried by the gyro.
"""

from typing import Any, Callable, Dict, Optional, Tuple

import numpy
from numpy.typing import NDArray

from ..algebra.timebase import ns_to_seconds
from ..errors import import_extra, ParameterError
from ..motion.description import ModelDescription
from ..scoring.truth import truth_from_model

Array = NDArray[numpy.float64]

#: The extra of setup.py that holds every library here.
EXTRA = 'estimators'
#: The instant a library pairs a tick's accelerometer sample with: ``'start'``, the attitude it
#: holds before propagating that tick (tₙ₋₁), or ``'end'``, the one after (tₙ).
PAIRINGS = ('start', 'end')
#: ``options['accel_timing']``: ``'paired'`` (default) feeds the force at the paired
#: attitude's instant; ``'stamped'`` feeds each tick's mean force as published, at its stamp.
ACCEL_TIMINGS = ('paired', 'stamped')


class ForcePairing:
    """
    Turn the ticks' mean forces into the force at the instant a filter pairs them with.

    With fₙ the mean of tick n (the force at its midpoint to second order, docs/model.md §9):
    ``(fₙ₋₁ + fₙ) / 2`` is the force at tₙ₋₁ and ``(3 fₙ − fₙ₋₁) / 2`` the force at tₙ, each
    within ``Δt² f̈ / 6`` and ``Δt² f̈ / 3``, with no delay. The first tick, with no tick before
    it, is fed as it is. The last force is kept across blocks, so any partition of the ticks
    feeds the same values.
    """

    def __init__(self, pairing: str, accel_timing: str = 'paired') -> None:
        """
        Pair forces for a filter.

        :param pairing: one of :data:`PAIRINGS`.
        :param accel_timing: one of :data:`ACCEL_TIMINGS`.
        :raises ParameterError: for another value of either.
        """
        if pairing not in PAIRINGS:
            raise ParameterError('pairing', pairing, ' or '.join(PAIRINGS))
        if accel_timing not in ACCEL_TIMINGS:
            raise ParameterError('options.accel_timing', accel_timing,
                                 ' or '.join(ACCEL_TIMINGS))
        self.pairing = pairing
        self.accel_timing = accel_timing
        self._last: Optional[Array] = None

    def __call__(self, forces: Array) -> Array:
        """
        Return the forces to feed for consecutive ticks.

        :param forces: the ticks' mean forces, (N, 3).
        """
        forces = numpy.asarray(forces, dtype=float)
        if self.accel_timing == 'stamped' or len(forces) == 0:
            return forces
        starting = self._last is None
        first = forces[:1] if starting else self._last[None, :]
        before = numpy.concatenate([first, forces[:-1]])
        self._last = forces[-1].copy()
        paired = ((before + forces) / 2.0 if self.pairing == 'start'
                  else (3.0 * forces - before) / 2.0)
        if starting:
            paired[0] = forces[0]
        return paired


class LibraryStep:
    """
    A library filter's step: the interface's increments turned into its rates and forces.

    Called as ``step(stamps_ns, dtheta, dv, mag)`` (docs/montecarlo.md); :meth:`on_rates`
    takes the mean rates and forces themselves, as a bag's ``sensor_msgs/Imu`` holds them
    (``quat_ref estimate``), so that the library is fed those very values.
    """

    def __init__(self, dt: float, pairing: ForcePairing,
                 update: Callable[[Array, Array], Array]) -> None:
        """
        Wrap a filter.

        :param dt: the tick, s.
        :param pairing: turns the ticks' mean forces into the paired ones.
        :param update: the filter on consecutive ticks: (rates rad/s, forces m/s²), each
            (N, 3), to quaternions (N, 4), scalar first, IMU -> reference.
        """
        self.dt = dt
        self.pairing = pairing
        self.update = update

    def on_rates(self, rates: Array, forces: Array) -> Array:
        """
        Return the estimates of consecutive ticks given their mean rates and forces.

        :param rates: the mean body rates, rad/s, (N, 3).
        :param forces: the mean specific forces, m/s², (N, 3).
        """
        return self.update(numpy.asarray(rates, dtype=float), self.pairing(forces))

    def __call__(self, stamps_ns: NDArray[numpy.int64], dtheta: Array, dv: Optional[Array],
                 mag: Optional[Array]) -> Array:
        """
        Return the estimates of consecutive ticks (the user-estimator interface).

        :param stamps_ns: the ticks' stamps (unused: the filters run at the tick ``dt``).
        :param dtheta: the measured angle increments, rad, (N, 3).
        :param dv: the measured velocity increments, m/s, (N, 3), or None (no gravity: zero).
        :param mag: the measured field (unused: these are 6D filters).
        """
        return self.on_rates(dtheta / self.dt,
                             numpy.zeros_like(dtheta) if dv is None else dv / self.dt)


def setup_from_description(description: ModelDescription, options: Dict[str, Any],
                           start_ns: Optional[int] = None) -> Dict[str, Any]:
    """
    Return the setup of a filter run on a recorded or live stream of ``description``'s model.

    The filter starts at the true attitude at ``start_ns`` and runs at the model's tick; its
    gravity is the model's (None when it is not modelled), as ``quat_ref estimate`` and the
    ``estimator`` node start it.

    :param description: the model description (``/quat_ref/model``).
    :param options: the filter's options (docs/estimators.md).
    :param start_ns: the instant the first sample fed starts from, ns: t0 (the default) for
        a stream from tick 1; the tick before the first one received for a filter that joins
        a stream late.
    """
    start_ns = description.t0_ns if start_ns is None else start_ns
    return {'initial_attitude': truth_from_model(description)(numpy.array([start_ns]))[0],
            'dt_ns': description.dt_ns, 'dt': ns_to_seconds(description.dt_ns),
            'gravity': description.gravity or None, 'options': options}


def _common(setup: Dict[str, Any], name: str) -> Tuple[float, Array, Dict[str, Any], str]:
    """
    Return the tick (s), the initial attitude, the library's options and the accel timing.

    :param setup: the run's setup (docs/montecarlo.md).
    :param name: the estimator's name, for the message.
    :raises ParameterError: without gravity (these filters correct tilt with it).
    """
    if not setup.get('gravity'):
        raise ParameterError('gravity', setup.get('gravity'),
                             f'a modelled gravity: the {name} estimator corrects its tilt '
                             'with the accelerometer')
    options = dict(setup.get('options') or {})
    accel_timing = options.pop('accel_timing', 'paired')
    return (float(setup['dt']), numpy.array(setup['initial_attitude'], dtype=float), options,
            accel_timing)


def make_vqf(setup: Dict[str, Any]) -> LibraryStep:
    """
    Return the step of VQF's 6D filter (Laidig and Seel, 2023; the ``vqf`` package).

    VQF integrates the gyro first and then rotates the sample into its earth frame with the
    attitude at tₙ: it is fed the force at tₙ. Its gyro quaternion starts at the initial
    attitude (its inclination correction at identity); its ``quat6D`` is returned.

    :param setup: the run's setup; ``options`` are VQF's keyword parameters (``tauAcc``,
        ``restBiasEstEnabled``, ...), and ``accel_timing`` (:data:`ACCEL_TIMINGS`).
    """
    vqf = import_extra('vqf', EXTRA, 'the vqf estimator')
    dt, initial, options, accel_timing = _common(setup, 'vqf')
    estimator = vqf.VQF(dt, **options)
    state = estimator.state
    state['gyrQuat'] = initial
    estimator.state = state

    def update(rates: Array, forces: Array) -> Array:
        return estimator.updateBatch(numpy.ascontiguousarray(rates),
                                     numpy.ascontiguousarray(forces))['quat6D']
    return LibraryStep(dt, ForcePairing('end', accel_timing), update)


def make_fusion(setup: Dict[str, Any]) -> LibraryStep:
    """
    Return the step of x-io Technologies' Fusion AHRS without magnetometer (``imufusion``).

    Fusion corrects the attitude it holds (tₙ₋₁) before integrating the tick: it is fed the
    force at tₙ₋₁. It takes deg/s and g (the motion's), in its NWU earth frame (z up); it
    starts at the initial attitude with its start-up ramp skipped.

    :param setup: the run's setup; ``options`` are ``imufusion.AhrsSettings``' fields
        (``gain``, ``acceleration_rejection``, ``rejection_timeout``, ...), and
        ``accel_timing``.
    """
    imufusion = import_extra('imufusion', EXTRA, 'the fusion estimator')
    dt, initial, options, accel_timing = _common(setup, 'fusion')
    gravity = float(setup['gravity'])
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(imufusion.AhrsSettings(sample_rate=1.0 / dt,
                                             convention=imufusion.CONVENTION_NWU, **options))
    ahrs.set_sample_period(dt)
    ahrs.set_quaternion(initial)
    ahrs.skip_startup()

    def update(rates: Array, forces: Array) -> Array:
        gyroscope, accelerometer = numpy.degrees(rates), forces / gravity
        estimates = numpy.empty((len(rates), 4))
        for index in range(len(rates)):
            ahrs.update_no_magnetometer(gyroscope[index], accelerometer[index])
            estimates[index] = ahrs.get_quaternion()
        return estimates
    return LibraryStep(dt, ForcePairing('start', accel_timing), update)


def _ahrs_step(sample: Callable[[Array, Array, Array], Array], initial: Array, dt: float,
               pairing: ForcePairing) -> LibraryStep:
    """Return the step of an ``ahrs`` filter's one-sample update ``sample(q, gyr, acc)``."""
    attitude = initial

    def update(rates: Array, forces: Array) -> Array:
        nonlocal attitude
        estimates = numpy.empty((len(rates), 4))
        for index in range(len(rates)):
            attitude = sample(attitude, rates[index], forces[index])
            estimates[index] = attitude
        return estimates
    return LibraryStep(dt, pairing, update)


def make_madgwick(setup: Dict[str, Any]) -> LibraryStep:
    """
    Return the step of the ``ahrs`` package's Madgwick filter (``updateIMU``).

    Its gradient step uses the attitude it holds (tₙ₋₁): it is fed the force at tₙ₋₁.

    :param setup: the run's setup; ``options`` are ``ahrs.filters.Madgwick``'s keyword
        parameters (``gain``, ...), and ``accel_timing``.
    """
    filters = import_extra('ahrs.filters', EXTRA, 'the madgwick estimator')
    dt, initial, options, accel_timing = _common(setup, 'madgwick')
    madgwick = filters.Madgwick(frequency=1.0 / dt, **options)
    return _ahrs_step(lambda q, gyr, acc: madgwick.updateIMU(q, gyr=gyr, acc=acc, dt=dt),
                      initial, dt, ForcePairing('start', accel_timing))


def make_mahony(setup: Dict[str, Any]) -> LibraryStep:
    """
    Return the step of the ``ahrs`` package's Mahony filter (``updateIMU``).

    Its correction uses the attitude it holds (tₙ₋₁): it is fed the force at tₙ₋₁.

    :param setup: the run's setup; ``options`` are ``ahrs.filters.Mahony``'s keyword
        parameters (``k_P``, ``k_I``, ...), and ``accel_timing``.
    """
    filters = import_extra('ahrs.filters', EXTRA, 'the mahony estimator')
    dt, initial, options, accel_timing = _common(setup, 'mahony')
    mahony = filters.Mahony(frequency=1.0 / dt, **options)
    return _ahrs_step(lambda q, gyr, acc: mahony.updateIMU(q, gyr=gyr, acc=acc, dt=dt),
                      initial, dt, ForcePairing('start', accel_timing))


def make_ekf(setup: Dict[str, Any]) -> LibraryStep:
    """
    Return the step of the ``ahrs`` package's quaternion EKF (``update``, gyro and gravity).

    It predicts with the gyro, then corrects with the sample: it is fed the force at tₙ. Its
    ``frame='NED'`` is asked for by name only: its reference vector there, (0, 0, 1), is the
    direction an accelerometer at rest reads in the package's z-up reference (its ``'ENU'``
    expects (0, 0, −1)), and without magnetometer no other axis of the frame is used.

    :param setup: the run's setup; ``options`` are ``ahrs.filters.EKF``'s keyword parameters
        (``noises``, ``P``, ...), and ``accel_timing``.
    """
    filters = import_extra('ahrs.filters', EXTRA, 'the ekf estimator')
    dt, initial, options, accel_timing = _common(setup, 'ekf')
    ekf = filters.EKF(frequency=1.0 / dt, frame='NED', **options)
    return _ahrs_step(lambda q, gyr, acc: ekf.update(q, gyr=gyr, acc=acc, dt=dt),
                      initial, dt, ForcePairing('end', accel_timing))


def make_gtsam(setup: Dict[str, Any]) -> LibraryStep:
    """
    Return the step of ``gtsam``'s IMU preintegration, chained window by window: strapdown.

    ``PreintegratedImuMeasurements`` (z-up gravity, ``MakeSharedU``, zero bias) integrates
    each tick's rate and force from a window's start, as between two keyframes of a factor
    graph; ``predict`` from the window's starting state gives each tick's attitude
    ``R_k ΔR_kn``, returned; at the window's end the prediction is the next start and the
    integration is reset. Its tangent-space integration is first order in the rotation
    vector it accumulates, so a window is short (``options['window_s']``, default 0.1 s,
    at least one tick). The force does not enter the attitude: it is fed as stamped (the
    preintegration applies it with the attitude at the tick's start, to the velocity and
    position only). Without gravity the force is zero.

    :param setup: the run's setup; ``options`` may set ``window_s`` (the covariances do not
        change the preintegrated mean, so they are not asked for).
    :raises ParameterError: for a window that is not a positive number of seconds.
    """
    gtsam = import_extra('gtsam', EXTRA, 'the gtsam estimator')
    dt = float(setup['dt'])
    options = dict(setup.get('options') or {})
    window_s = options.pop('window_s', 0.1)
    if options:
        raise ParameterError('options', sorted(options), 'window_s only')
    if not isinstance(window_s, (int, float)) or not 0.0 < window_s < float('inf'):
        raise ParameterError('options.window_s', window_s, 'a number of seconds > 0')
    window = max(1, round(window_s / dt))
    params = gtsam.PreintegrationParams.MakeSharedU(float(setup.get('gravity') or 0.0))
    bias = gtsam.imuBias.ConstantBias()
    preintegrated = gtsam.PreintegratedImuMeasurements(params, bias)
    initial = numpy.array(setup['initial_attitude'], dtype=float)
    start = gtsam.NavState(gtsam.Rot3.Quaternion(*initial), numpy.zeros(3), numpy.zeros(3))
    integrated = 0

    def update(rates: Array, forces: Array) -> Array:
        nonlocal start, integrated
        estimates = numpy.empty((len(rates), 4))
        for index in range(len(rates)):
            preintegrated.integrateMeasurement(forces[index], rates[index], dt)
            integrated += 1
            state = preintegrated.predict(start, bias)
            q = state.attitude().toQuaternion()
            estimates[index] = (q.w(), q.x(), q.y(), q.z())
            if integrated == window:
                start, integrated = state, 0
                preintegrated.resetIntegration()
        return estimates
    return LibraryStep(dt, ForcePairing('start', 'stamped'), update)


#: The adapters by their built-in names: name -> (factory, library module, the name of its
#: pip package too).
ADAPTERS: Dict[str, Tuple[Callable[[Dict[str, Any]], LibraryStep], str]] = {
    'vqf': (make_vqf, 'vqf'), 'fusion': (make_fusion, 'imufusion'),
    'madgwick': (make_madgwick, 'ahrs'), 'mahony': (make_mahony, 'ahrs'),
    'ekf': (make_ekf, 'ahrs'), 'gtsam': (make_gtsam, 'gtsam')}


def entry_point(name: str) -> str:
    """
    Return the ``module:function`` of an adapter, as a campaign names a user's factory.

    :param name: a key of :data:`ADAPTERS`.
    :raises ParameterError: for another name.
    """
    if name not in ADAPTERS:
        raise ParameterError('estimator', name, ', '.join(ADAPTERS))
    return f'{__name__}:{ADAPTERS[name][0].__name__}'
