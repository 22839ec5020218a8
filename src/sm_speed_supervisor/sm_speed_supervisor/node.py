"""``sm_speed_supervisor`` node: the sliding-mode speed supervisor beside any joint-speed controller.

It pairs ``joint_speed_desired`` (q_dot_d) and ``joint_speed_saturated`` (q_dot_ds) by header
stamp, any number of joints and any joint names (the two must agree), and publishes the
conditioned path speed ``path_speed`` = f_SM * lambda_dot_d for the controller's next sample.
Each value also goes out as ``path_speed_stamped`` (a JointState: the stamp of the pair it answers,
name ``['lambda']``, velocity ``[lambda_dot]``), so a real-time consumer knows which sample it is for.
Lock-step, and real time with ``realtime_trigger: event``: one ``path_speed`` per pair, as soon
as the pair is complete (the real-time default). Real time with ``timer``: a wall-clock timer at
``sample_time`` updates f_SM with the newest pair (once per tick) and publishes it. Real time, both:
when no pair arrived for ``stale_timeout``, and when the node is stopped (SIGINT/SIGTERM), the path
speed ramps down to 0 at ``max_deceleration`` (one step per sample, never a jump); when pairs return
f_SM continues from where the ramp left it through eq. (22). A monitor of ``path_speed`` changes
nothing; a new consumer (a subscriber that also publishes ``joint_speed_desired``: the controller,
e.g. after this node restarted) holds the path speed at 0 for ``consumer_settle_time``, then f_SM
ramps from 0 (its side of the match may lag).

Real time, the median period of the pair stamps is compared with ``sample_time``: beyond 25 % the
node logs both values once and reports WARN ``sample_time mismatch`` in /diagnostics.

Every input goes through ``validation.check_vector`` (names, lengths, finite, ``input_limit``,
strictly increasing stamps); a rejected message is counted per topic and reason in /diagnostics
and logged at most once a second per (topic, reason). In lock-step a pause of the loop longer than
``lockstep_stale_timeout`` (steady clock) is reported as stale; nothing is published for it (one
answer per pair is the protocol) and f_SM is kept, because sim time did not move either.

Hostile input (docs/safety.md): stamps are judged by the stream's own rhythm, never this node's
clocks: a stamp that jumps more than ``stamp_jump`` median periods ahead is held, and discarded
(counted) when the next pair continues the earlier rhythm; the stamp order and learnt names restart
after a gap of the stale timeout (``pairing.StampPairer``); real time, opt-in, ``stamp_window``
rejects stamps far from every clock of this node; more than one publisher on an input ramps the path speed to 0 (the graceful stop) and is
an ERROR in /diagnostics; real time decodes at most ``pairing.INPUT_BUDGET`` inputs per window and
spins the wait-set executor (due timers first), so a flood costs freshness, never the schedule.
"""

import dataclasses
import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from . import ros_io, stream_io, validation
from .start_gate import parse_barrier
from .liveness import (DEFAULT_STALE_SAMPLES, DEFAULT_STOP_SAMPLES, MIN_STALE_SAMPLES, ConsumerHold, InputWatch,
                       PeriodCheck, resolve_max_deceleration, resolve_stale_timeout, stop_ramp, stop_step)
from .pairing import (INPUT_BUDGET, INPUTS, JUMP_SAMPLES, MAX_PENDING, PAIR_TOPIC,  # noqa: F401 (MAX_PENDING)
                      Half, InputBudget, StampPairer, time_base)
from .supervisor import (DEFAULT_SIGMA_BOUNDARY, DEFAULT_SIGMA_TOLERANCE, SlidingModeSupervisor, check_parameters,
                         check_switching)

PARAMETERS = [
    ros_io.Param('mode', 'lockstep', "'lockstep' (answer each pair) or 'realtime' (see realtime_trigger)",
                 read_only=True),
    ros_io.Param('sample_time', 0.001, 'Ts of eq. (22), s; a_f * Ts must be < 1', float_range=(1e-6, 1.0),
                 read_only=True),
    ros_io.Param('a_f', 5.0, 'filter bandwidth of eq. (19)/(22), rad/s (> 0)', float_range=(1e-9, 1e6)),
    ros_io.Param('lambda_dot_d', 5.0, 'desired path speed lambda_dot_d, 1/s (> 0)', float_range=(1e-9, 1e6)),
    ros_io.Param('sigma_tolerance', DEFAULT_SIGMA_TOLERANCE, "what counts as sigma = 0 in eq. (17), rad/s",
                 float_range=(0.0, 1e3)),
    ros_io.Param('switching', 'paper', "switching law: 'paper' (eq. 17) or 'smooth' (u = sat(1 - |sigma|_inf / "
                 "sigma_boundary), docs/smooth_switching.md)", read_only=True),
    ros_io.Param('sigma_boundary', DEFAULT_SIGMA_BOUNDARY, "switching 'smooth': the boundary layer's width, rad/s",
                 float_range=(1e-12, 1e3), read_only=True),
    ros_io.Param('stale_timeout', 0.0, 'realtime: no pair for this long (s) is stale: the path speed ramps to 0 '
                 f'(max_deceleration); 0 means {DEFAULT_STALE_SAMPLES} x sample_time; else must be > '
                 f'{MIN_STALE_SAMPLES} x sample_time', float_range=(0.0, 60.0)),
    ros_io.Param('max_deceleration', 0.0, 'realtime: the path speed falls at most this fast when the node stops it '
                 '(stale input, shutdown), path units/s^2; 0 means lambda_dot_d / '
                 f'({DEFAULT_STOP_SAMPLES} x sample_time) (a stop in {DEFAULT_STOP_SAMPLES} samples)',
                 float_range=(0.0, 1e12)),
    ros_io.Param('lockstep_stale_timeout', 1.0, 'lockstep: no pair for this long (wall clock, s) is reported '
                 'stale in /diagnostics (the loop is paused, nothing moves)', float_range=(1e-3, 3600.0)),
    ros_io.Param('stamp_window', 0.0, 'realtime, opt-in: inputs stamped farther than this (s) from the steady, the '
                 'system and the ROS clock are rejected (stamp_window), the WARN says which time base the stamps seem '
                 'to use; 0: no check (stamps are judged by their own rhythm only)', float_range=(0.0, 1e9)),
    ros_io.Param('stamp_jump', JUMP_SAMPLES, 'a stamp more than this many median periods of the recent pair stamps '
                 'after the last pair is held as suspect: discarded (counted) if the next pair continues the '
                 'earlier rhythm, followed if the next pair continues from it', int_range=(2, 10**9), read_only=True),
    ros_io.Param('stamp_jump_time', 0.0, 'the jump window as stamp time, s, instead of stamp_jump (0: stamp_jump '
                 'median periods)', float_range=(0.0, 1e9), read_only=True),
    ros_io.Param('joint_names', [''], "joint names both inputs must carry, in order; [''] means: those of the "
                 'first accepted pair', read_only=True),
    ros_io.Param('input_limit', 1e6, 'inputs with a |joint speed| above this (rad/s) are rejected as absurd',
                 float_range=(1e-6, 1e300)),
    ros_io.Param('diagnostics_period', 1.0, 'period of /diagnostics (wall clock), s', float_range=(0.01, 60.0),
                 read_only=True),
    ros_io.Param('realtime_trigger', 'event', "realtime: 'event' (answer each pair at once, beside a controller's "
                 "own timer) or 'timer' (own wall-clock timer at sample_time)", read_only=True),
    ros_io.Param('consumer_settle_time', 0.3, 'realtime: after a new consumer (a path_speed subscriber that also '
                 'publishes joint_speed_desired: the controller) matches, hold the path speed at 0 this long (s; its '
                 'side of the match may lag), then ramp f_SM from 0; monitors are not consumers',
                 float_range=(0.0, 10.0), read_only=True),
    ros_io.Param('state_decimation', 1, 'realtime: publish supervisor_state every N-th pair only (lock-step: '
                 'every one)', int_range=(1, 1000000), read_only=True),
    ros_io.start_barrier_param(),
]
TOPICS = [('sub', 'joint_speed_desired', 'sensor_msgs/msg/JointState (velocity = q_dot_d)'),
          ('sub', 'joint_speed_saturated', 'sensor_msgs/msg/JointState (velocity = q_dot_ds)'),
          ('pub', 'path_speed', 'std_msgs/msg/Float64 (lambda_dot, 1/s)'),
          ('pub', 'path_speed_stamped', "sensor_msgs/msg/JointState (stamp of the answered pair, name ['lambda'], "
           'velocity = [lambda_dot])'),
          ('pub', 'supervisor_state', 'sensor_msgs/msg/JointState (position = f_sm, u, lambda_dot, sigma/<joint>...)'),
          ('pub', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')]
#: The inputs taken raw and decoded by joint_state_cdr, path_speed and supervisor_state sent as CDR bytes
#: (stream_io); False: rclpy message objects (the reference path; the bytes on the wire are the same).
SERIALIZED_IO = True
#: Lock-step start: how long the first answer waits, at most, for a path_speed subscriber that publishes q_dot_d, s.
CONTROLLER_WAIT_S = 5.0
#: Live-changeable parameters and the node attribute holding each.
LIVE = ('a_f', 'lambda_dot_d', 'sigma_tolerance', 'stale_timeout', 'max_deceleration', 'lockstep_stale_timeout',
        'input_limit', 'stamp_window')
#: How often the publishers of each input are counted (steady clock), s.
SOURCE_CHECK_PERIOD = 0.05
#: Shutdown: the ramp to 0 takes at most this long, s (a smaller max_deceleration is raised to fit).
SHUTDOWN_RAMP_S = 1.0
#: ``path_speed_stamped``'s one joint: the path parameter lambda (its velocity is lambda_dot).
STAMPED_NAMES = ('lambda',)


def check_node_parameters(values, sample_time):
    """Every supervisor parameter (the core's via ``check_parameters``); ValueError says what is allowed.

    Returns ``values`` with ``stale_timeout`` resolved (0 -> DEFAULT_STALE_SAMPLES x sample_time).
    """
    check_parameters(values['a_f'], sample_time, values['lambda_dot_d'], values['sigma_tolerance'])
    for name in ('lockstep_stale_timeout', 'input_limit'):
        validation.check_positive(name, values[name])
    validation.check_positive('stamp_window', values['stamp_window'], strict=False)
    max_deceleration = values['max_deceleration']
    if not (isinstance(max_deceleration, (int, float)) and math.isfinite(max_deceleration) and max_deceleration >= 0.0):
        raise ValueError(f'max_deceleration must be a finite number >= 0 (0: stop in {DEFAULT_STOP_SAMPLES} samples), '
                         f'got {max_deceleration!r}')
    return dict(values, stale_timeout=resolve_stale_timeout(values['stale_timeout'], sample_time))


class SupervisorNode(Node):
    def __init__(self, **kwargs):  # kwargs go to rclpy's Node (context, parameter_overrides, ...)
        super().__init__('sm_speed_supervisor', **kwargs)
        p = ros_io.declare_all(self, PARAMETERS)
        if p['mode'] not in ros_io.MODES:
            raise ValueError(f"mode must be one of {ros_io.MODES}, got {p['mode']!r}")
        self.mode = p['mode']
        if p['realtime_trigger'] not in ros_io.TRIGGERS:
            raise ValueError(f"realtime_trigger must be one of {ros_io.TRIGGERS}, got {p['realtime_trigger']!r}")
        self.event_driven = self.mode == 'lockstep' or p['realtime_trigger'] == 'event'
        self.state_decimation = p['state_decimation'] if self.mode == 'realtime' else 1
        p = check_node_parameters(p, p['sample_time'])
        check_switching(p['switching'], p['sigma_boundary'])
        self.core = SlidingModeSupervisor(p['a_f'], p['sample_time'], p['lambda_dot_d'], p['sigma_tolerance'],
                                          switching=p['switching'], sigma_boundary=p['sigma_boundary'])
        names = list(p['joint_names'])
        if names in ([], ['']):
            names = []
        else:  # an empty or repeated name could never match a pair
            validation.check_names('joint_names', names)
        self.live = {k: p[k] for k in ('stale_timeout', 'max_deceleration', 'lockstep_stale_timeout', 'input_limit',
                                       'stamp_window')}
        # No names: learnt from the first accepted pair, and again after a gap of the stale timeout.
        self.pairer = StampPairer(names or None, gap_ns=self.stale_timeout_ns(), stamp_window_ns=self.stamp_window_ns(),
                                  jump_samples=p['stamp_jump'], jump_ns=ros_io.seconds_to_ns(p['stamp_jump_time']))
        self.add_on_set_parameters_callback(self.on_set_parameters)

        self.speed_pub = self.create_publisher(Float64, 'path_speed', ros_io.writer_qos(self.mode))
        self.stamped_pub = self.create_publisher(JointState, 'path_speed_stamped', ros_io.writer_qos(self.mode))
        self.answer_stamp_ns = 0    # the stamp of the pair the path speed answers (0 before the first)
        self.state_pub = self.create_publisher(JointState, 'supervisor_state', ros_io.writer_qos(self.mode))
        self.state_out = stream_io.JointStateOutput([], SERIALIZED_IO)
        self.stamped_out = stream_io.JointStateOutput(STAMPED_NAMES, SERIALIZED_IO)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', ros_io.DIAGNOSTICS_QOS)
        # Real time, the inputs are taken raw and decoded within a budget per window (steady clock): a flood
        # costs freshness, never the timers' and /diagnostics' schedule (they share this executor).
        self.budget = InputBudget(*INPUT_BUDGET) if self.mode == 'realtime' else None
        self.timers_first = self.mode == 'realtime'  # ros_io.spin: the wait-set executor
        self.decoders = [stream_io.JointStateDecoder() for _ in INPUTS]  # one per stream: each caches its names
        self.input_subs = [self.input_subscription(topic, i) for i, topic in enumerate(INPUTS)]
        # Lock-step: the first answer waits until the controller (the node that publishes our first input)
        # subscribes to path_speed and every listed subscriber is matched (docs/startup.md). The pair came
        # from it, so its reader exists; none after CONTROLLER_WAIT_S: inputs and answers are split between
        # nodes (e.g. sm_replay feeding, another node listening).
        self.start_hold = None if self.mode == 'realtime' else ros_io.start_hold(
            self, [(self.speed_pub, [('controller', self.input_subs[0].topic_name)], CONTROLLER_WAIT_S),
                   (self.stamped_pub, []), (self.state_pub, [])], barrier=parse_barrier(p['start_barrier']))
        self.state_names = None
        self.pairs = 0
        self.monitor = validation.InputMonitor(self.get_logger().warning)
        self.sliding_pairs = 0      # pairs with u = 0 since the last diagnostics
        self.window_pairs = 0
        self.consumer = ConsumerHold(ros_io.seconds_to_ns(p['consumer_settle_time']))  # realtime
        self.subscribers = 0   # path_speed subscriptions when the consumers were last counted
        self.recount_ns = 0
        self.period_check = PeriodCheck(ros_io.seconds_to_ns(p['sample_time']))
        self.latest_pair = None     # realtime: the newest complete pair, used by the next tick
        self.input_publishers = {topic: 0 for topic in INPUTS}  # counted every SOURCE_CHECK_PERIOD
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.system = Clock(clock_type=ClockType.SYSTEM_TIME)
        self.watch = InputWatch(self.stale_timeout_ns())
        self.diagnostics_period_ns = ros_io.seconds_to_ns(p['diagnostics_period'])
        self.diagnostics_due_ns = self.steady.now().nanoseconds + self.diagnostics_period_ns
        self.create_timer(p['diagnostics_period'], self.on_diagnostics_timer, clock=self.steady)
        self.create_timer(SOURCE_CHECK_PERIOD, self.count_sources, clock=self.steady)
        self.watchdog = None
        self.stop_timer = None      # realtime, event trigger: paces the stop ramp at sample_time
        if self.mode == 'realtime' and self.event_driven:  # a watchdog only: stale pairs -> path speed ramps to 0
            self.watchdog = self.create_timer(p['stale_timeout'] / 2.0, self.on_watchdog, clock=self.steady)
            self.stop_timer = self.create_timer(p['sample_time'], self.on_stop_tick, clock=self.steady)
            self.stop_timer.cancel()
        elif self.mode == 'realtime':
            self.create_timer(p['sample_time'], self.on_tick, clock=self.steady)
        else:  # lock-step: only watch (and report); the loop is paused, nothing to drive
            self.create_timer(min(0.1, p['lockstep_stale_timeout'] / 4.0), self.check_stale, clock=self.steady)
        trigger = 'answers each pair' if self.mode == 'lockstep' else f'trigger {p["realtime_trigger"]}'
        law = p['switching'] + (f' (sigma_boundary={p["sigma_boundary"]} rad/s)' if p['switching'] == 'smooth' else '')
        # Logged by ros_io.run_node once the parameters passed its checks (an error comes alone).
        stop = f'max_deceleration={self.max_deceleration():.6g} 1/s^2, ' if self.mode == 'realtime' else ''
        self.startup_line = (
            f'start: {self.mode} ({trigger}), Ts={p["sample_time"]} s, a_f={p["a_f"]} rad/s, '
            f'lambda_dot_d={p["lambda_dot_d"]} 1/s, sigma_tolerance={p["sigma_tolerance"]} rad/s, '
            f'switching {law}, '
            f'input_limit={p["input_limit"]} rad/s, stale_timeout='
            f'{p["stale_timeout"] if self.mode == "realtime" else p["lockstep_stale_timeout"]} s, '
            f'{stop}joint_names={names or "from the first pair"}, namespace {self.get_namespace()}, '
            f'in {", ".join(s.topic_name for s in self.input_subs)}, '
            f'out {self.speed_pub.topic_name}, {self.stamped_pub.topic_name}, {self.state_pub.topic_name}')

    @property
    def rejected(self):
        return self.monitor.total

    def stale_timeout_ns(self):
        key = 'stale_timeout' if self.mode == 'realtime' else 'lockstep_stale_timeout'
        return ros_io.seconds_to_ns(self.live[key])

    def stamp_window_ns(self):
        window = self.live['stamp_window']
        return ros_io.seconds_to_ns(window) if self.mode == 'realtime' and window > 0.0 else None

    def on_set_parameters(self, params):
        current = dict(self.live, a_f=self.core.a_f, lambda_dot_d=self.core.lambda_dot_d,
                       sigma_tolerance=self.core.sigma_tolerance)
        values = ros_io.changed_values(current, params)
        try:
            values = check_node_parameters(values, self.core.sample_time)
        except ValueError as exc:
            return ros_io.reject(str(exc))
        self.core.a_f = float(values['a_f'])
        self.core.lambda_dot_d = float(values['lambda_dot_d'])
        self.core.sigma_tolerance = float(values['sigma_tolerance'])
        self.live = {k: float(values[k]) for k in self.live}
        self.watch.freshness.timeout_ns = self.pairer.gap_ns = self.stale_timeout_ns()
        self.pairer.stamp_window_ns = self.stamp_window_ns()
        if self.watchdog is not None and self.watchdog.timer_period_ns != self.stale_timeout_ns() // 2:
            # A new timer: a changed period would only apply after the pending (old, maybe long) one.
            self.destroy_timer(self.watchdog)
            self.watchdog = self.create_timer(self.live['stale_timeout'] / 2.0, self.on_watchdog, clock=self.steady)
        return ros_io.ACCEPT

    def input_subscription(self, topic, index):
        """Input ``index`` of INPUTS, taken raw (real time: decoded within the budget) or as message objects."""
        qos = ros_io.STREAM_QOS if self.budget is None else ros_io.NEWEST_QOS
        if not (SERIALIZED_IO or self.budget is not None):
            return self.create_subscription(JointState, topic, lambda m: self.on_input(stream_io.from_message(m), index),
                                            qos)
        return self.create_subscription(JointState, topic, lambda data: self.on_raw_input(data, index), qos, raw=True)

    def on_raw_input(self, data, index):
        """CDR bytes of input ``index``: decoded (real time: within the budget), refused bytes counted."""
        if self.budget is not None and not self.budget.take(self.steady.now().nanoseconds):
            return
        try:
            msg = self.decoders[index].decode(data)
        except stream_io.CdrError as exc:
            self.monitor.reject(INPUTS[index], validation.Rejection('malformed', str(exc)))
            return
        self.on_input(msg, index)

    def on_input(self, msg, index):
        """:param msg: joint_state_cdr.JointStateData (``stream_io.from_message`` of a JointState message)"""
        now = self.steady.now().nanoseconds
        if now >= self.diagnostics_due_ns:  # an input flood must not hold /diagnostics back (FIFO executor)
            self.publish_diagnostics()
        clocks = self.clocks(now) if self.pairer.stamp_window_ns is not None else ()
        outcome = self.pairer.add(index, msg.stamp_ns, Half(msg.name, msg.velocity, msg),
                                  self.live['input_limit'], now, tuple(c for _, c in clocks))
        if outcome.rejection is not None and outcome.rejection.reason == 'stamp_window':
            base = time_base(msg.stamp_ns, clocks, self.pairer.stamp_window_ns)
            outcome = dataclasses.replace(outcome, rejection=outcome.rejection._replace(
                detail=f'{outcome.rejection.detail}; the stream seems to use {base} (stamp_window: 0 turns the '
                       'check off)'))
        self.on_outcome(outcome)

    def clocks(self, steady_ns):
        """The clocks stamp_window compares with, ``(name, ns)``."""
        ros = 'sim time' if self.get_parameter('use_sim_time').value else 'ROS time'
        return (('the steady clock', steady_ns), ('ROS time (the system clock)', self.system.now().nanoseconds),
                (ros, self.get_clock().now().nanoseconds))

    def on_outcome(self, outcome):
        for rejection in outcome.discarded:
            self.monitor.reject(PAIR_TOPIC, rejection)
        if outcome.rejection is not None:
            self.monitor.reject(outcome.topic, outcome.rejection)
        if outcome.pair is None:
            return
        pair = outcome.pair
        stamp_ns, desired, saturated = pair.stamp_ns, pair.desired.payload, pair.saturated.payload
        if self.mode == 'realtime':  # lock-step stamps are the simulator's k * Ts, set by the same sample_time
            self.check_period(stamp_ns)
        if not self.event_driven:
            # The tick applies eq. (22) once per sample to the latest pair: a burst of queued pairs
            # (e.g. right after a restart) must not advance f_SM by many samples at once.
            self.latest_pair = (stamp_ns, desired, saturated)
            self.watch.freshness.touch(self.steady.now().nanoseconds)
            return
        self.process_pair(stamp_ns, desired, saturated)

    def process_pair(self, stamp_ns, desired, saturated):
        now = self.steady.now().nanoseconds
        if self.watch.arrived(now):
            if self.mode == 'realtime':  # inputs are back: eq. (22) continues from where the stop ramp is
                if self.stop_timer is not None:
                    self.stop_timer.cancel()
                self.get_logger().info(f'inputs are back: f_SM continues from {self.core.f_sm:.4g}',
                                       throttle_duration_sec=1.0)
            else:  # sim time did not move while the loop was paused: continue where it stopped
                self.get_logger().info('inputs are back: the lock-step loop continues', throttle_duration_sec=1.0)
        f_sm_before = self.core.f_sm
        lambda_dot = self.checked(self.core.update(desired.velocity, saturated.velocity))
        u, sigma = self.core.u, self.core.sigma  # what this pair gave, also while held below
        self.answer_stamp_ns = stamp_ns
        held = self.mode == 'realtime' and self.consumer_hold()
        if held:
            lambda_dot = 0.0
        competing = self.competing_sources()
        if competing:
            lambda_dot = self.stop_for_competing_sources(competing, 0.0 if held else f_sm_before)
        self.pairs += 1
        self.window_pairs += 1
        self.sliding_pairs += u == 0.0
        if self.event_driven:
            self.publish_path_speed(lambda_dot)
        if (self.pairs - 1) % self.state_decimation:
            return
        if self.state_names is None or len(self.state_names) != 3 + len(desired.velocity):
            joints = list(desired.name) or [str(i) for i in range(len(desired.velocity))]
            self.state_names = ['f_sm', 'u', 'lambda_dot'] + [f'sigma/{j}' for j in joints]
        values = np.concatenate([[self.core.f_sm, u, lambda_dot], sigma])
        self.publish(self.state_pub, self.state_out.message(stamp_ns, position=values, names=self.state_names))

    def publish(self, pub, msg):
        """Publish, or (lock-step, before the start handshake holds) keep it for then."""
        if self.start_hold is None:
            pub.publish(msg)
        else:
            self.start_hold.offer(lambda: pub.publish(msg), pub)

    def publish_path_speed(self, lambda_dot):
        """``path_speed`` (Float64) and ``path_speed_stamped`` (the stamp of the pair it answers).

        Real time the stamped one goes first (the controller's choice there), lock-step the plain one. Without a
        subscriber the stamped one is not built (DDS would drop it), to keep the loop's cost; lock-step, not
        before the start handshake has released the first messages (a reader may match until then).
        """
        plain = (self.speed_pub, stream_io.float64_message(lambda_dot, SERIALIZED_IO))
        started = self.start_hold is None or self.start_hold.open
        if started and not self.stamped_pub.get_subscription_count():
            self.publish(*plain)
            return
        stamped = (self.stamped_pub, self.stamped_out.message(self.answer_stamp_ns, velocity=(lambda_dot,)))
        for pub, msg in (stamped, plain) if self.mode == 'realtime' else (plain, stamped):
            self.publish(pub, msg)

    def checked(self, lambda_dot):
        """Last guard before publishing: lambda_dot in [0, lambda_dot_d] and finite, else stop."""
        if math.isfinite(lambda_dot) and 0.0 <= lambda_dot <= self.core.lambda_dot_d:
            return lambda_dot
        self.get_logger().error(f'lambda_dot {lambda_dot} out of [0, {self.core.lambda_dot_d}]: f_SM reset to 0',
                                throttle_duration_sec=1.0)
        self.core.reset(0.0)
        return 0.0

    def stop_for_competing_sources(self, competing, f_sm_before):
        """Two sources on an input: which one sent this pair is unknown, so its content drives nothing;
        the path speed follows the graceful stop from where it was (``stop_step``). Returns lambda_dot."""
        self.core.reset(f_sm_before)
        self.stop_step()
        self.monitor.reject(competing, validation.Rejection(
            'multiple_publishers', f'{self.input_publishers[competing]} publishers: path speed ramps to 0'))
        return self.checked(self.core.lambda_dot)

    def count_sources(self):
        """Count the publishers of each input; more than one: reported, the path speed ramps to 0 (safety.md)."""
        before = self.competing_sources()
        self.input_publishers = {topic: self.count_publishers(sub.topic_name) for topic, sub in zip(INPUTS, self.input_subs)}
        competing = self.competing_sources()
        if competing and competing != before:
            self.get_logger().error(f'multiple publishers on {competing} ({self.input_publishers[competing]}, '
                                    f'{self.input_subs[INPUTS.index(competing)].topic_name}): path speed ramps to '
                                    f'0 at {self.max_deceleration():.4g} 1/s^2 until one is left',
                                    throttle_duration_sec=1.0)

    def competing_sources(self):
        """The first input with more than one publisher, or None."""
        return next((topic for topic in INPUTS if self.input_publishers[topic] > 1), None)

    def check_stale(self):
        """Mark the inputs stale after the timeout (steady clock); True if they are."""
        if self.start_hold is not None and not self.start_hold.open:
            return False  # the start handshake holds the first answer and has said what it waits for
        for outcome in self.pairer.expire(self.steady.now().nanoseconds, replay=self.mode == 'lockstep'):
            self.on_outcome(outcome)  # the refused halves, offered again after a gap (their rejections are counted)
        if self.watch.check(self.steady.now().nanoseconds):
            if self.mode == 'realtime':
                if self.stop_timer is not None:
                    self.stop_timer.reset()  # the stop ramp, one step per sample_time
                # Start the stamp order afresh: a restarted controller, or one bogus future stamp, must not
                # lock the inputs out for longer than the timeout.
                for rejection in self.pairer.restart():
                    self.monitor.reject(PAIR_TOPIC, rejection)
                self.latest_pair = None
                self.get_logger().warning(f'inputs stale for {self.live["stale_timeout"]} s: path speed ramps to 0 '
                                          f'at {self.max_deceleration():.4g} 1/s^2', throttle_duration_sec=1.0)
            else:
                self.get_logger().warning(f'no pair for {self.live["lockstep_stale_timeout"]} s: lock-step loop '
                                          'paused (nothing moves until the next pair)', throttle_duration_sec=1.0)
        return self.watch.stale

    @property
    def stale(self):
        return self.watch.stale

    def max_deceleration(self):
        return resolve_max_deceleration(self.live['max_deceleration'], self.core.lambda_dot_d, self.core.sample_time)

    def stop_step(self):
        """One sample of the graceful stop: lambda_dot falls by at most max_deceleration * Ts."""
        lambda_dot = stop_step(self.core.lambda_dot, self.max_deceleration(), self.core.sample_time)
        self.core.reset(min(lambda_dot / self.core.lambda_dot_d, 1.0))

    def on_tick(self):
        self.check_stale()
        pair, self.latest_pair = self.latest_pair, None
        if pair is not None:
            self.process_pair(*pair)
        if self.stale or (pair is None and self.competing_sources()):  # (a pair while competing: one stop step)
            self.stop_step()
        elif self.pairs == 0:
            self.core.reset(0.0)  # nothing has come yet: the path waits
        self.consumer_hold()
        self.publish_path_speed(self.checked(self.core.lambda_dot))

    def consumers(self):
        """path_speed(_stamped) subscriber nodes that also publish joint_speed_desired (graph cache; recounted on a
        change)."""
        count = self.speed_pub.get_subscription_count() + self.stamped_pub.get_subscription_count()
        now = self.steady.now().nanoseconds
        # Recounted on a change, and every 50 ms while some subscriber is not a known consumer: a node's
        # publishers may reach the graph cache after its subscription matched.
        if count == self.subscribers and (count == self.consumer.consumers or now < self.recount_ns):
            return self.consumer.consumers if count else 0
        self.subscribers, self.recount_ns = count, now + 50_000_000
        readers = {(i.node_namespace, i.node_name) for pub in (self.speed_pub, self.stamped_pub)
                   for i in self.get_subscriptions_info_by_topic(pub.topic_name)}
        writers = {(i.node_namespace, i.node_name)
                   for i in self.get_publishers_info_by_topic(self.input_subs[0].topic_name)}
        return len(readers & writers)

    def consumer_hold(self):
        """Real time: True (and f_SM = 0) while a consumer that just matched may not receive yet."""
        new, held = self.consumer.update(self.steady.now().nanoseconds, self.consumers())
        if new:
            self.get_logger().info(f'new path_speed consumer: path speed 0 for {self.consumer.settle_ns / 1e9} s, '
                                   'then f_SM ramps from 0', throttle_duration_sec=1.0)
        if held:
            self.core.reset(0.0)
        return held

    def on_stop_tick(self):
        """Event trigger, stale inputs: the stop ramp at sample_time; ends (cancelled) once at 0."""
        if not self.stale:
            self.stop_timer.cancel()
            return
        self.stop_step()
        self.publish_path_speed(self.checked(self.core.lambda_dot))
        if self.core.lambda_dot == 0.0:
            self.stop_timer.cancel()

    def on_watchdog(self):
        if self.check_stale():
            if self.stop_timer.is_canceled() and self.core.lambda_dot == 0.0:
                self.publish_path_speed(0.0)  # stopped: path speed 0 while there is nothing fresh
        elif self.pairs == 0:
            self.on_tick()

    def check_period(self, stamp_ns):
        """The median input period against sample_time: one log line and a WARN in /diagnostics when off."""
        if not self.period_check.add(stamp_ns):
            return
        self.get_logger().warning(f'inputs arrive every {self.period_check.median_ns / 1e9:.6g} s (median of the '
                                  f'pair stamps) but sample_time is {self.core.sample_time} s: check sample_time')
        self.publish_diagnostics()

    def close(self):
        """Shutdown (run_node): real time, the path speed ramps to 0 before the node goes (at most SHUTDOWN_RAMP_S);
        lock-step, what was sent reaches every reader first."""
        if self.mode == 'lockstep':
            ros_io.close_lockstep(self, self.start_hold, (self.speed_pub, self.stamped_pub, self.state_pub))
            return
        if self.core.lambda_dot == 0.0:
            return
        ts = self.core.sample_time
        deceleration = max(self.max_deceleration(), self.core.lambda_dot / SHUTDOWN_RAMP_S)
        next_ns = time.monotonic_ns()
        for value in stop_ramp(self.core.lambda_dot, deceleration, ts):
            next_ns += ros_io.seconds_to_ns(ts)
            time.sleep(max(0.0, (next_ns - time.monotonic_ns()) / 1e9))  # paced at sample_time
            self.core.reset(min(value / self.core.lambda_dot_d, 1.0))
            self.publish_path_speed(value)
        for pub in (self.stamped_pub, self.speed_pub):
            pub.wait_for_all_acked(Duration(seconds=0.2))
        self.get_logger().info('shutdown: path speed ramped to 0')

    def status(self):
        """(level, message) for /diagnostics."""
        competing = self.competing_sources()
        if competing:
            return DiagnosticStatus.ERROR, f'multiple publishers on {competing}'
        if self.stale:
            return DiagnosticStatus.ERROR, 'stale input'
        if self.pairs == 0:
            return DiagnosticStatus.WARN, 'waiting for joint speeds'
        if self.period_check.mismatch:
            return DiagnosticStatus.WARN, 'sample_time mismatch'
        if self.core.lambda_dot <= 1e-6 * self.core.lambda_dot_d:
            return DiagnosticStatus.WARN, 'stopped'
        if self.sliding_pairs:
            return DiagnosticStatus.OK, 'limit-constrained'
        return DiagnosticStatus.OK, 'free-running'

    def on_diagnostics_timer(self):
        if self.steady.now().nanoseconds >= self.diagnostics_due_ns - self.diagnostics_period_ns // 2:
            self.publish_diagnostics()

    def publish_diagnostics(self):
        self.diagnostics_due_ns = self.steady.now().nanoseconds + self.diagnostics_period_ns
        level, message = self.status()
        sliding = self.sliding_pairs / self.window_pairs if self.window_pairs else 0.0
        age = self.watch.freshness.age_ns(self.steady.now().nanoseconds)
        values = [('f_sm', self.core.f_sm), ('u', self.core.u), ('lambda_dot', self.core.lambda_dot),
                  ('lambda_dot_d', self.core.lambda_dot_d), ('pairs', self.pairs),
                  ('sliding_fraction', round(sliding, 4)), ('stale', self.stale),
                  ('stale_events', self.watch.stale_events), ('order_restarts', self.pairer.order_restarts),
                  ('stamp_jumps_discarded', self.pairer.jumps_discarded),
                  ('stamp_jumps_followed', self.pairer.jumps_followed),
                  ('over_budget', 0 if self.budget is None else self.budget.dropped),
                  ('publishers', ' '.join(f'{t}={n}' for t, n in self.input_publishers.items())),
                  ('input_age_s', 'none' if age is None else f'{age / 1e9:.4f}'),
                  ('input_period_s', 'none' if self.period_check.median_ns is None
                   else f'{self.period_check.median_ns / 1e9:.6g}'),
                  ('sample_time_s', self.core.sample_time)]
        self.diag_pub.publish(ros_io.diagnostics(self, 'speed supervisor', level, message,
                                                 values + self.monitor.key_values()))
        self.sliding_pairs = self.window_pairs = 0


HELP = ros_io.help_text('sm_speed_supervisor', __doc__.strip().splitlines()[0], TOPICS, PARAMETERS)


def main(args=None):
    sys.exit(ros_io.run_node(SupervisorNode, args, HELP))


if __name__ == '__main__':
    main()
