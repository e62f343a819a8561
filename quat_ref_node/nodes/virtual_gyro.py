"""
``virtual_gyro``: the rclpy node that publishes exact IMU increments and truth at 1 / dt.

Per tick ``n >= 1``, stamped ``t0 + n dt`` exactly in integer ns, in this order: ``/clock``
(sim mode only), ``imu/data_raw``, ``imu/mag`` (with ``magnetometer``; with sensor errors the
measured field, followed by ``truth/mag`` and ``truth/mag_bias``), with sensor errors
``truth/imu`` and ``truth/imu_bias``, with a front end ``truth/imu_front_end`` (its exact
noiseless output), with a temperature ``imu/temperature``, then ``truth/orientation``,
``truth/pose`` (unless ``publish_pose`` is false), ``truth/odometry`` (with
``publish_odometry``), ``/tf`` (with ``publish_tf``). Tick 0 (stamp ``t0``) publishes only the
truth (and ``/clock``), after the model description on ``quat_ref/model``, with sensor errors
the error model's on ``quat_ref/imu_model`` (transient local, once) and, with a lever arm or a
mounting and ``publish_tf``, the body -> IMU transform on ``/tf_static``. Ticks are computed
block by block from the measured-IMU stream (:mod:`quat_ref_node.core.imu.stream`, with the
sensor-error model when it is on) and turned into messages by
:mod:`quat_ref_node.formats.ros_conversion`; a dedicated thread publishes each tick at its
absolute deadline on the steady clock (:mod:`.pacing`), while the executor serves the parameter
services; :mod:`.subscribers` matches the subscribers before tick 0 and waits for their
acknowledgements at the end. With a sensor timing (``timing.*``, docs/timing.md) the sensor's
messages (``imu/data_raw``, their truths, ``truth/imu_time``, the front end's output and the
temperature) leave the ticks: each goes out at its delivery time with the driver's stamp, a
FIFO read's burst back to back, paced as the ticks are, in the one time order of bags
(:mod:`quat_ref_node.formats.time_order`), while the per-tick truth stays on the tick grid.

Delivery: a tick is published whole or not at all, and the count says what went out. With
``wait_for_subscribers`` the run starts only once the subscribers are matched; in sim mode with
``backpressure`` the per-tick publishers keep every tick (KEEP_ALL) until each reliable
subscriber has acknowledged it, so nothing is lost however slow it is; at the end the node
waits up to ``linger`` s for every acknowledgement. The summary line says what was delivered.
"""

import contextlib
import gc
import threading
import time
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Set, Tuple

import numpy
from numpy.typing import NDArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.task import Future
from rclpy.time_source import CLOCK_TOPIC

from .node_support import create_diagnostics, declare_table, LATCHED
from .pacing import (late_tolerance_ns, MAX_LATE_TOLERANCE_NS, Pacer, raise_thread_priority,
                     restore_normal_priority, TickPacer)
from .qos_overrides import check_publisher_overrides, override_name, unknown_overrides_note
from .read_ahead import ReadAhead
from .ros_clock_pacing import RosClockPacer
from .subscribers import (DeliveryStats, publish_held, subscriber_counts,
                          wait_for_acknowledgements, wait_for_subscribers)
from ..core.algebra.timebase import MAX_STAMP_NS, NS_PER_S, ns_to_seconds
from ..core.diagnostics import gyro_statuses, GyroSettings, GyroSnapshot
from ..core.errors import ParameterError
from ..core.imu.stream import ImuStream
from ..core.motion.ticks import TickBlock
from ..core.motion.vibration import VibratedModel
from ..formats.ros_conversion import (diagnostic_array, message_class, NavigationOutput,
                                      published_topic_keys, sensor_topics, serialized_model,
                                      serialized_sensor, serialized_static_tf, serialized_ticks,
                                      timed_rows)
from ..formats.time_order import time_order_events, TimedRows
from ..formats.topics import DESCRIPTION_TOPICS, TICK_TOPICS, TOPICS
from ..parameters import (check_last_stamp, check_value, ignored_parameters, PARAMETERS,
                          read_params_file, resolve, SPECS)

#: One message of a tick: its publisher, the middleware call that sends it, its CDR bytes.
TickMessage = Tuple[Publisher, Callable[[bytes], None], bytes]
NODE_NAME = 'virtual_gyro'
#: Ticks computed per core call: amortizes the call's fixed cost (about 1 ms: 3 instead of
#: 8 µs a tick at 256), and takes a few ms, while the read-ahead holds READ_AHEAD_TICKS.
BLOCK_TICKS = 1024
#: The first block is short, so that tick 1 is ready within a millisecond of tick 0.
FIRST_BLOCK_TICKS = 64
#: Ticks prepared ahead of the pacing thread (taken from the blocks in batches of an eighth).
READ_AHEAD_TICKS = 512
#: How often (model time) the pacing thread looks which per-tick topics have subscribers, ns.
LISTENER_CHECK_NS = 10_000_000
#: How often sim mode looks for other publishers of /clock, and ros mode whether tick 0 still
#: waits for the clock, s.
CLOCK_CHECK_S = 1.0
#: How long tick 0 may wait for a first /clock message before the node says so, ns: a running
#: simulation's clock arrives within a second of the subscription.
CLOCK_WAIT_REPORT_NS = 3 * NS_PER_S
#: The QoS of /tf: what a tf2 TransformBroadcaster offers (Jazzy), which every tf2 listener
#: matches.
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
#: The QoS of /tf_static: what a tf2 StaticTransformBroadcaster offers (latched).
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The topics whose QoS is fixed (no QoS overrides): the latched descriptions, and /tf and
#: /tf_static as tf2's broadcasters offer them.
FIXED_QOS = {**{key: LATCHED for key in DESCRIPTION_TOPICS}, 'tf': TF_QOS,
             'tf_static': TF_STATIC_QOS}
#: The warning when publish_tf is true but tf2_msgs is missing (it is not on PyPI).
TF_MISSING = ('publish_tf is true, but tf2_msgs is not installed: going on without /tf. On a '
              'ROS 2 Jazzy install: sudo apt install ros-jazzy-tf2-msgs (rosdep installs it '
              'with this package), then source /opt/ros/jazzy/setup.bash')


class VirtualGyro(Node):
    """The virtual gyro node; :meth:`start` begins publishing, :attr:`finished` tells the end."""

    def __init__(self, **node_options: Any) -> None:
        """
        Declare and validate the parameters, then create the publishers (nothing is sent yet).

        :param node_options: passed to :class:`rclpy.node.Node` (context, parameter_overrides,
            namespace, ...).
        :raises ParameterError: for an invalid parameter (the node is destroyed first).
        """
        super().__init__(NODE_NAME, **node_options)
        try:
            self.config = resolve(declare_table(self, PARAMETERS))
        except ParameterError:
            self.destroy_node()
            raise
        config = self.config
        sim = config.clock_mode == 'sim'
        try:
            self._check_clock_settings()
        except ParameterError:
            self.destroy_node()
            raise
        self.pacer: TickPacer = (
            RosClockPacer(self.get_clock(), config.dt_ns, config.start_time_ns)
            if config.clock_mode == 'ros'
            else Pacer(config.dt_ns, config.pacing_multiplier))
        #: Other nodes seen publishing /clock while this one does (sim mode).
        self._other_clocks: Set[Tuple[str, str]] = set()
        #: The measured IMU, restamped at t0 when the run starts; its sensor-error pipeline
        #: (None: the exact values) and that pipeline's white-noise variances.
        self.stream = config.imu_stream()
        self.error_model = self.stream.error_model
        self.variances = (None if self.error_model is None
                          else self.error_model.covariance_diagonals())
        #: The navigation topics' settings (None: the plain model's topics).
        self.navigation = NavigationOutput.of(config)
        keys = published_topic_keys(sim, self.error_model is not None,
                                    tf=config.publish_tf and self._tf_installed(),
                                    navigation=self.navigation, **sensor_topics(config))
        try:
            self.topic_publishers = {key: self._create_publisher(key) for key in keys
                                     if config.publish_pose or key != 'pose'}
        except ParameterError:
            self.destroy_node()
            raise
        # /tf keeps the broadcaster's profile: it is for viewers, not part of the lossless run.
        tick_profiles = [publisher.qos_profile for publisher in self._overridable()]
        if config.clock_mode != 'wall':  # in the executor's thread, off the ticks' path;
            # steady, whatever /clock does
            self.create_timer(CLOCK_CHECK_S, self.check_other_clocks if sim
                              else self.check_clock_wait,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        #: What tick 0 has long waited for in ros mode ('' when it does not), and whether the
        #: log said it.
        self._clock_wait = ''
        self._clock_wait_logged = False
        #: Sim mode with every per-tick publisher reliable and KEEP_ALL: ticks wait for room.
        self.lossless = sim and all(
            profile.history == HistoryPolicy.KEEP_ALL
            and profile.reliability == ReliabilityPolicy.RELIABLE for profile in tick_profiles)
        #: Some per-tick publisher keeps every message (KEEP_ALL): the middleware may refuse one.
        self._refusable = any(profile.history == HistoryPolicy.KEEP_ALL
                              for profile in tick_profiles)
        #: The per-tick publishers that may skip a tick nobody hears (volatile ones), and those
        #: that have no subscription at the last look.
        self._skippable = {self.topic_publishers[key] for key in TICK_TOPICS
                           if key in self.topic_publishers and
                           self.topic_publishers[key].qos_profile.durability
                           == DurabilityPolicy.VOLATILE}
        self._unheard: Set[Publisher] = set()
        #: The last tick published (0 = only the truth at t0), the deliveries of the sensor's
        #: messages apart from the ticks (with a sensor timing), and the stamp of tick 0.
        self.ticks = 0
        self.sensor_deliveries = 0
        self.t0_ns: Optional[int] = None
        #: Set with the number of ticks when the run ends by itself (duration reached).
        self.finished = Future()
        self.delivery = DeliveryStats()
        #: Set by a second stop request: skip the waits for subscribers and acknowledgements.
        self._abandon = threading.Event()
        self._started_ns: Optional[int] = None
        self._stopped_ns: Optional[int] = None
        self._thread = threading.Thread(target=self._run, name='virtual_gyro ticks', daemon=True)
        self._diagnosed = GyroSnapshot(self.pacer.clock())
        self.diagnostics_publisher = create_diagnostics(self, self.publish_diagnostics)
        self.add_on_set_parameters_callback(self._check_change)
        self.add_post_set_parameters_callback(self._apply_change)

    def _check_clock_settings(self) -> None:
        # use_sim_time makes the node's ROS clock follow /clock, which wall mode never reads
        # for pacing: its stamps would come from a simulation's clock (1970 before /clock).
        # In sim mode the node follows its own /clock, as a whole launch with use_sim_time does.
        if self.get_parameter('use_sim_time').value and self.config.clock_mode == 'wall':
            raise ParameterError('use_sim_time', True, 'false with clock_mode wall, which paces '
                                 'on the steady clock and stamps with the system time; to '
                                 "follow a simulation's /clock use clock_mode ros")

    def check_other_clocks(self) -> None:
        """In sim mode, warn once of each other node that publishes /clock too."""
        if self.config.clock_mode != 'sim':
            return
        publisher = self.topic_publishers['clock']
        own = (self.get_namespace(), self.get_name())
        for info in self.get_publishers_info_by_topic(publisher.topic_name):
            other = (info.node_namespace, info.node_name)
            if other != own and other not in self._other_clocks:
                self._other_clocks.add(other)
                name = other[0].rstrip('/') + '/' + other[1]
                self.get_logger().warning(
                    f'{name} publishes {publisher.topic_name} too: its time and the time of this '
                    'node interleave and jump back for every node that follows /clock; run one '
                    'clock source (another virtual_gyro: clock_mode ros with use_sim_time)')

    def check_clock_wait(self) -> None:
        """In ros mode, say once (and on /diagnostics while it lasts) that tick 0 awaits /clock."""
        since = (self.pacer.waiting_since_ns if isinstance(self.pacer, RosClockPacer)
                 else None)
        if since is None or self.pacer.clock() - since < CLOCK_WAIT_REPORT_NS:
            self._clock_wait = ''
            return
        topic = self.resolve_topic_name(CLOCK_TOPIC)
        sources = sorted(info.node_namespace.rstrip('/') + '/' + info.node_name
                         for info in self.get_publishers_info_by_topic(topic))
        waited_s = ns_to_seconds(self.pacer.clock() - since)
        self._clock_wait = (
            f'tick 0 waits for a first message on {topic} (use_sim_time true), '
            f'{waited_s:.0f} s now: ' + (
                f'{", ".join(sources)} publish{"es" if len(sources) == 1 else ""} {topic}, but '
                'no message has arrived (a paused simulation or bag?)' if sources else
                f'no publisher on {topic} yet; start the simulation or ros2 bag play --clock, '
                'or set use_sim_time false to follow the system time'))
        if not self._clock_wait_logged:
            self._clock_wait_logged = True
            self.get_logger().warning(self._clock_wait)

    def _create_publisher(self, key: str) -> Publisher:
        # Per-tick topics take rclpy's standard QoS overrides (qos_overrides./TOPIC.publisher.
        # reliability, history, depth) over the profile of qos_reliability, qos_depth and
        # backpressure; the latched descriptions keep theirs.
        name, type_name = TOPICS[key]
        if key in FIXED_QOS:
            return self.create_publisher(message_class(type_name), name, FIXED_QOS[key])
        config = self.config
        profile = QoSProfile(
            depth=config.qos_depth, reliability=ReliabilityPolicy.RELIABLE
            if config.qos_reliability == 'reliable' else ReliabilityPolicy.BEST_EFFORT,
            history=HistoryPolicy.KEEP_ALL if config.lossless else HistoryPolicy.KEEP_LAST)
        topic = self.resolve_topic_name(name)
        check_publisher_overrides(topic, {
            parameter: value.value for parameter, value in self._parameter_overrides.items()
            if parameter.startswith(override_name(topic, ''))}, profile)
        return self.create_publisher(
            message_class(type_name), name, profile,
            qos_overriding_options=QoSOverridingOptions.with_default_policies())

    def _overridable(self) -> List[Publisher]:
        # The publishers that take the QoS overrides: the per-tick ones but /tf.
        return [publisher for key, publisher in self.topic_publishers.items()
                if key not in FIXED_QOS]

    def _tf_installed(self) -> bool:
        # tf2_msgs comes with a ROS 2 install, not with pip: without it, say what to install.
        try:
            message_class(TOPICS['tf'][1])
        except ImportError:
            self.get_logger().warning(TF_MISSING)
            return False
        return True

    def _check_change(self, parameters: List[Parameter]) -> SetParametersResult:
        # rclpy has already refused read-only parameters; check the writable ones here.
        for parameter in parameters:
            refusal = self.config.refused_change(parameter.name)
            if refusal is not None:
                return SetParametersResult(successful=False, reason=refusal)
            try:
                check_value(parameter.name, parameter.value)
            except ParameterError as error:
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_change(self, parameters: List[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == 'rate_multiplier':
                self.pacer.set_multiplier(check_value(parameter.name, parameter.value))
                self.get_logger().info(f'rate_multiplier is now {parameter.value!r}')

    def start(self) -> None:
        """Start publishing in the pacing thread."""
        self._thread.start()

    def request_stop(self) -> None:
        """End the run after the tick being published; the node still delivers and reports."""
        self.pacer.stop()

    def abandon_delivery(self) -> None:
        """Stop waiting for subscribers or acknowledgements (a second stop request)."""
        self.pacer.stop()
        self._abandon.set()

    def stop(self) -> None:
        """Stop publishing at once and wait for the pacing thread to end."""
        self.abandon_delivery()
        if self._thread.is_alive():
            self._thread.join()
        if isinstance(self.pacer, RosClockPacer):
            self.pacer.close()

    def ignored_parameter_notes(self, params_files: Sequence[str] = ()) -> List[str]:
        """
        Return what the user set that changes nothing: typos, other models' parameters, files.

        :param params_files: the ``--params-file`` paths of the command line.
        """
        notes = []
        for path in params_files:
            try:
                note = read_params_file(path, self.get_name()).note()
            except ParameterError as error:  # rcl has read it; ours is stricter
                note = str(error)
            if note:
                notes.append(note)
        # rclpy keeps every override it was given (params files, -p, parameter_overrides) in
        # this attribute, declared or not; there is no public accessor in Jazzy.
        given = list(self._parameter_overrides)
        ignored = ignored_parameters(given, self.config.model_name, SPECS)
        if ignored:
            notes.append('ignoring ' + '; '.join(ignored))
        overrides = unknown_overrides_note(
            given, [publisher.topic_name for publisher in self._overridable()])
        if overrides:
            notes.append(overrides)
        return notes

    def summary(self) -> str:
        """Return the one-line summary: ticks, late ticks, lateness."""
        stats = self.pacer.stats
        elapsed_s = 0.0
        if self._started_ns is not None:
            elapsed_s = ns_to_seconds((self._stopped_ns or self.pacer.clock()) - self._started_ns)
        rate = self.ticks / elapsed_s if elapsed_s > 0.0 else 0.0
        model_s = ns_to_seconds(self.ticks * self.config.dt_ns)
        text = (f'published {self.ticks} ticks ({model_s:g} s '
                f'of model time) in {elapsed_s:.3f} s ({rate:.0f} ticks/s)')
        if stats.count:
            tolerance_ms = MAX_LATE_TOLERANCE_NS / 1e6
            behind = ' behind the ROS clock' if self.config.clock_mode == 'ros' else ''
            text += f'; {stats.summary()} (late: > min(dt/2, {tolerance_ms:g} ms){behind})'
        if self.config.timing is not None:
            text += (f"; {self.sensor_deliveries} deliveries of the sensor's messages at their "
                     'times (sensor timing)')
        if self._started_ns is not None:
            text += '; ' + self.delivery.summary(self.config.linger_s)
        return text

    def describe_start(self) -> str:
        """Return what the node publishes and how it paces, for the start-up log line."""
        config = self.config
        names = ', '.join(publisher.topic_name for publisher in self.topic_publishers.values())
        model = ', '.join(f'{k}={v!r}' for k, v in config.model_parameters.items())
        motion = f'{config.model_name}({model})'
        if isinstance(config.model, VibratedModel):
            motion += f' with an angular vibration of {config.model.vibration.tone_count} tones'
        if config.clock_mode == 'wall':
            pacing = 'wall clock'
        elif config.clock_mode == 'ros':
            pacing = ('the ROS clock: sim time from /clock' if self.get_clock().ros_time_is_active
                      else 'the ROS clock: system time (use_sim_time false)')
        elif config.rate_multiplier == 0.0:
            pacing = 'sim time on /clock, as fast as possible'
        else:
            pacing = f'sim time on /clock at {config.rate_multiplier:g} x real time'
        if self.lossless:
            pacing += ', lossless for reliable subscribers (backpressure)'
        length = (f'{config.duration_ticks} ticks' if config.duration_ticks
                  else 'until Ctrl-C')
        errors = ('exact values (error_model none)' if self.error_model is None else
                  f'sensor errors {config.errors.error_model} (seed {config.errors.seed})')
        if config.timing is not None:
            errors += f', sensor timing {config.timing_preset} (seed {config.timing.seed})'
        if config.faults is not None:
            errors += f', {len(config.faults.faults)} faults'
        if config.front_end is not None:
            errors += f', front end ({config.front_end.summary()})'
        if sensor_topics(config)['temperature']:
            errors += ', a temperature (docs/temperature.md)'
        return (f'{motion} at {NS_PER_S / config.dt_ns:g} Hz '
                f'(dt = {config.dt_ns} ns), {pacing}, {length}, {errors}; publishing {names}')

    def _run(self) -> None:
        if self.config.clock_mode == 'wall':  # the read-ahead thread started here inherits it
            realtime, granted = raise_thread_priority()
            self.get_logger().info('pacing thread: ' + granted)
            if realtime:
                self.pacer.on_overload = lambda: self.get_logger().warning(
                    'pacing thread: ' + restore_normal_priority())
        try:
            self._publish_ticks()
        except Exception as error:
            if self.context.ok() and not self._abandon.is_set():
                self.finished.set_exception(error)
                return
            # Publishing raced with a shutdown of the context: that is the normal end.
        finally:
            if self._stopped_ns is None:
                self._stopped_ns = self.pacer.clock()
        if not self.finished.done():
            self.finished.set_result(self.ticks)

    def _publish_ticks(self) -> None:
        config = self.config
        if not self._wait_for_subscribers():
            return
        t0_ns = self._start_time_ns()
        if t0_ns is None:  # stopped while waiting for the ROS clock
            return
        check_last_stamp(t0_ns, config.duration_ticks, config.dt_ns)
        config.check_first_stamp(t0_ns)
        self._started_ns = self.pacer.start(0)  # tick n is due n dt after t0 was read
        if self.pacer.stopped:
            self._report_clock_jump()
            return
        self.t0_ns = t0_ns
        stream = self.stream.starting_at(t0_ns)
        self.topic_publishers['model'].publish(serialized_model(config.description(t0_ns)))
        if self.error_model is not None:
            self.topic_publishers['imu_model'].publish(
                serialized_model(self.error_model.description()))
        if 'tf_static' in self.topic_publishers:
            self.topic_publishers['tf_static'].publish(
                serialized_static_tf(t0_ns, self.navigation, config.frame_id))
        start = stream.initial_truth()
        first = self._rows(start.stamps_ns, start.quaternions,
                           None if config.motion is None else start)
        check_every = max(1, LISTENER_CHECK_NS // config.dt_ns)
        self._find_listeners()
        # What exists now (rclpy, the modules, the publishers) lives for the run: out of the
        # cyclic collector's sight, its full collections no longer stall the pacing thread for
        # milliseconds (4 kHz with a FIFO timing: max lateness 10 -> 7 ms, p99 175 -> 150 us).
        gc.freeze()
        with contextlib.ExitStack() as in_use:
            # Held for the run (a destruction waits for its end), so that each tick calls the
            # middleware directly: Publisher.publish enters the handle for every message.
            for publisher in self._tick_publishers():
                in_use.enter_context(publisher.handle)
            if self._publish_tick(0, [(publisher, publish, rows[0].tobytes())
                                      for publisher, publish, rows in first]):
                events = (self._ticks(stream) if stream.timing is None
                          else self._timed_events(stream))
                with ReadAhead(events, READ_AHEAD_TICKS, 'virtual_gyro blocks') as ticks:
                    for tick, due_ns, messages in ticks:
                        if tick is None:  # the sensor's messages at their delivery time
                            if (not self.pacer.wait_until(due_ns)
                                    or not self._publish_tick(self.ticks, messages)):
                                break
                            self.sensor_deliveries += 1
                            continue
                        if (not self.pacer.wait_for(tick)
                                or not self._publish_tick(tick, messages)):
                            break
                        self.ticks = tick
                        if tick % check_every == 0:
                            self._find_listeners()
        self._stopped_ns = self.pacer.clock()
        self._report_clock_jump()
        if (not self.pacer.stopped and self.ticks != config.duration_ticks
                and not self._clock_went_back()):
            self.get_logger().warning(f'stopped at tick {self.ticks}: the next stamp would be '
                                      f'past {MAX_STAMP_NS} ns, the latest a ROS message holds')
        self._deliver()

    def _publish_tick(self, tick: int, messages: List[TickMessage]) -> bool:
        # All of a tick's messages, or (only when delivery is abandoned) a record of the part.
        unheard = self._unheard
        if not self._refusable:  # the short path of every tick
            for publisher, publish, data in messages:
                if publisher not in unheard:
                    publish(data)
            return True
        for index, (publisher, _, data) in enumerate(messages):
            if publisher not in unheard and not self._publish(publisher, data):
                self.delivery.partial_tick = (tick, [p.topic_name for p, _, _ in messages[:index]])
                return False
        return True

    def _publish(self, publisher: Publisher, data: bytes) -> bool:
        # One message, held while a KEEP_ALL history is full; False once delivery is abandoned.
        if publisher.qos_profile.history != HistoryPolicy.KEEP_ALL:
            publisher.publish(data)
            return True
        return publish_held(publisher, data, self.delivery, self._abandon.is_set,
                            self.context.ok)

    def publish_diagnostics(self) -> None:
        """Publish the pacing and delivery status on /diagnostics (the executor's timer)."""
        # Counters only: the pacing thread writes them without locks; a value one tick old
        # changes nothing here.
        now = self.pacer.clock()
        stats, delivery = self.pacer.stats, self.delivery
        phase = ('waiting' if self._started_ns is None else
                 'running' if self._stopped_ns is None else 'ended')
        deadline = self.pacer.deadline_ns(self.ticks + 1) if phase == 'running' else None
        held_since = delivery.held_since
        multiplier = self.pacer.multiplier
        snapshot = GyroSnapshot(
            now, phase, self.ticks, stats.count, stats.late, stats.percentile_ns(99),
            stats.max_ns, 0 if deadline is None else max(0, now - deadline),
            0.0 if held_since is None else time.monotonic() - held_since, delivery.held_back,
            delivery.held_back_s, self.topic_publishers['imu'].get_subscription_count(),
            self._clock_wait)
        config = self.config
        settings = GyroSettings(
            self.get_name(), config.frame_id, config.clock_mode, config.dt_ns,
            late_tolerance_ns(config.dt_ns / multiplier) if multiplier else 0,
            self.lossless, config.wait_for_subscribers)
        statuses = gyro_statuses(settings, snapshot, self._diagnosed)
        self._diagnosed = snapshot
        self.diagnostics_publisher.publish(
            diagnostic_array(self.get_clock().now().nanoseconds, statuses))

    def _tick_publishers(self) -> List[Publisher]:
        # The per-tick publishers this run has, in publishing order.
        return [self.topic_publishers[key] for key in TICK_TOPICS
                if key in self.topic_publishers]

    def _deliver(self) -> None:
        # Wait until every reliable subscriber has acknowledged everything (then it keeps the
        # messages even after this node is gone), at most linger seconds.
        publishers = self._tick_publishers()
        self.delivery.reliable, self.delivery.best_effort = subscriber_counts(self, publishers)
        if not self.delivery.reliable or self.config.linger_s == 0.0:
            return
        acknowledged = wait_for_acknowledgements(
            publishers, self.config.linger_s,
            lambda: self._abandon.is_set() or not self.context.ok())
        if not self._abandon.is_set():
            self.delivery.acknowledged = acknowledged

    def _last_tick(self, stream: ImuStream) -> int:
        # A run forever ends at the last stamp a ROS message holds (in 2038).
        last = stream.last_stamped_tick
        if self.config.duration_ticks:
            last = min(last, self.config.duration_ticks)
        return last

    def _ticks(self, stream: ImuStream) -> Iterator[Tuple[int, int, List[TickMessage]]]:
        # Ticks 1, 2, ... with their messages in publishing order. Blocks are computed and
        # serialized at once; each tick's bytes are cut out only when it is next.
        config = self.config
        for block in stream.blocks(1, self._last_tick(stream), BLOCK_TICKS,
                                   first_block=FIRST_BLOCK_TICKS):
            truth = block.truth
            rows = serialized_sensor(block, config.frame_id, self.variances)
            columns = self._rows(truth.stamps_ns, truth.quaternions, truth, rows)
            for index in range(block.count):
                tick = block.first + index
                yield tick, tick * config.dt_ns, [(publisher, publish, rows[index].tobytes())
                                                  for publisher, publish, rows in columns]

    def _timed_events(self, stream: ImuStream
                      ) -> Iterator[Tuple[Optional[int], int, List[TickMessage]]]:
        # With a sensor timing: ticks 1, 2, ... with their truth (tick index, model time,
        # messages), and the sensor's messages of each delivery time (None, the delivery's
        # model time, the messages of the burst in order), in the one time order of bags
        # (time_order); a message delivered after a block's last tick waits for the next.
        config, t0_ns = self.config, stream.timebase.t0_ns
        for ticks, due in timed_rows(
                stream.blocks(1, self._last_tick(stream), BLOCK_TICKS,
                              first_block=FIRST_BLOCK_TICKS), t0_ns, config.frame_id,
                config.reference_frame_id, 'clock' in self.topic_publishers,
                'tf' in self.topic_publishers, self.variances, self.navigation):
            yield from self._events_of(ticks, due, t0_ns)

    def _events_of(self, ticks: TimedRows, messages: TimedRows, t0_ns: int
                   ) -> Iterator[Tuple[Optional[int], int, List[TickMessage]]]:
        # Each tick, and the messages of each delivery time, in time order.
        dt_ns = self.config.dt_ns
        tick_columns, message_columns = (
            [(self.topic_publishers[key], self._middleware_publish(self.topic_publishers[key]),
              rows) for key, rows in timed.rows if key in self.topic_publishers]
            for timed in (ticks, messages))
        first_tick = int(ticks.times[0] - t0_ns) // dt_ns if len(ticks) else 0
        delivery_ns = (messages.times - t0_ns).tolist()
        for is_messages, start, stop in zip(*(values.tolist() for values in time_order_events(
                ticks.times, messages.times))):
            if is_messages:
                yield None, delivery_ns[start], [
                    (publisher, publish, rows[index].tobytes()) for index in range(start, stop)
                    for publisher, publish, rows in message_columns]
            else:
                yield first_tick + start, (first_tick + start) * dt_ns, [
                    (publisher, publish, rows[start].tobytes())
                    for publisher, publish, rows in tick_columns]

    def _rows(self, stamps_ns: NDArray[numpy.int64], quaternions: NDArray[numpy.float64],
              block: Optional[TickBlock],
              errors: Optional[Dict[str, NDArray[numpy.uint8]]] = None
              ) -> List[Tuple[Publisher, Callable[[bytes], None], NDArray[numpy.uint8]]]:
        # Serialized messages of many ticks, one row per tick, per publisher in publishing
        # order; block is None for tick 0 (truth only; with navigation its initial truth);
        # errors: the rows with sensor errors or a front end.
        config = self.config
        rows = serialized_ticks(
            stamps_ns, quaternions, block, config.frame_id, config.reference_frame_id,
            'clock' in self.topic_publishers, errors, tf='tf' in self.topic_publishers,
            navigation=self.navigation)
        return [(self.topic_publishers[key], self._middleware_publish(self.topic_publishers[key]),
                 topic_rows) for key, topic_rows in rows if key in self.topic_publishers]

    def _find_listeners(self) -> None:
        # A volatile per-tick topic that nobody subscribes to is not published (a lazy
        # publisher): the middleware would only keep the message for no one. A subscription
        # that appears is served from the next look, LISTENER_CHECK_NS of model time later
        # at most; one present at tick 0 gets every tick.
        self._unheard = {publisher for publisher in self._skippable
                         if publisher.get_subscription_count() == 0}

    @staticmethod
    def _middleware_publish(publisher: Publisher) -> Callable[[bytes], None]:
        # What Publisher.publish calls for CDR bytes, once its handle is entered.
        return publisher.handle.publish_raw

    def _wait_for_subscribers(self) -> bool:
        # Before tick 0, with wait_for_subscribers: False when stopped while waiting.
        wanted = self.config.wait_for_subscribers
        if not wanted:
            return True
        return wait_for_subscribers(
            self, self._tick_publishers(), wanted,
            lambda: self._abandon.wait(0.01) or self.pacer.stopped or not self.context.ok())

    def _clock_went_back(self) -> bool:
        return isinstance(self.pacer, RosClockPacer) and self.pacer.jumped_back is not None

    def _report_clock_jump(self) -> None:
        if self._clock_went_back():
            before, after = self.pacer.jumped_back
            self.get_logger().error(
                f'the ROS clock went back from {before} ns to {after} ns after tick '
                f'{self.ticks}: ticks cannot go back, so the run ends here (restart the node '
                'with the clock, e.g. for each loop of ros2 bag play)')

    def _start_time_ns(self) -> Optional[int]:
        if self.config.clock_mode == 'ros':
            return self.pacer.first_stamp_ns()
        if self.config.start_time_ns >= 0:
            return self.config.start_time_ns
        if self.config.clock_mode == 'sim':
            return 0
        return self.get_clock().now().nanoseconds
