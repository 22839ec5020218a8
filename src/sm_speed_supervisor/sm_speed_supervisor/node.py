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

The operator's speed override ``s`` (``speed_override``, ``speed_override_stamped``, service ``~/pause``) scales
every answer, ``lambda_dot = f_SM * lambda_dot_d * s``, ``s`` ramped (``override.py``, docs/override.md).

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

import importlib
import sys

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

from sm_runtime import ros_io, stream_io
from .pairing import INPUTS
from .parameters import OVERRIDE_TYPES, SPEC, TOPICS
from sm_runtime.start_gate import parse_barrier
from .modes import runtime_class

#: The inputs taken raw and decoded by joint_state_cdr, path_speed and supervisor_state sent as CDR bytes
#: (stream_io); False: rclpy message objects (the reference path; the bytes on the wire are the same).
SERIALIZED_IO = True
#: Lock-step start: how long the first answer waits, at most, for a path_speed subscriber that publishes q_dot_d, s.
CONTROLLER_WAIT_S = 5.0
#: How often the publishers of each input are counted (steady clock), s.
SOURCE_CHECK_PERIOD = 0.05
#: ``path_speed_stamped``'s one joint: the path parameter lambda (its velocity is lambda_dot).
STAMPED_NAMES = ('lambda',)


class SupervisorWiring:
    """What both variants of the node (plain and managed) create: :meth:`wire` builds the publishers,
    subscriptions, service and timers; ``self.runtime`` (the mode's ``modes`` class) decides what each
    event does and answers through the methods below."""

    runtime = None

    def wire(self, p):
        """Create everything from the checked parameters ``p``."""
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.system = Clock(clock_type=ClockType.SYSTEM_TIME)
        self.mode = p['mode']
        self.runtime = runtime_class(p['mode'], p['realtime_trigger'])(
            p, self, self.get_logger(), lambda: self.steady.now().nanoseconds)
        self.timers_first = self.runtime.budgeted  # ros_io.spin: the wait-set executor

        qos = ros_io.writer_qos(p['mode'])
        self.speed_pub = self.create_publisher(Float64, 'path_speed', qos)
        self.stamped_pub = self.create_publisher(JointState, 'path_speed_stamped', qos)
        self.state_pub = self.create_publisher(JointState, 'supervisor_state', qos)
        self.state_out = stream_io.JointStateOutput([], SERIALIZED_IO)
        self.stamped_out = stream_io.JointStateOutput(STAMPED_NAMES, SERIALIZED_IO)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', ros_io.DIAGNOSTICS_QOS)
        # Real time, the inputs are taken raw and decoded within a budget per window (steady clock): a flood
        # costs freshness, never the timers' and /diagnostics' schedule (they share this executor).
        input_qos = ros_io.NEWEST_QOS if self.runtime.budgeted else ros_io.STREAM_QOS
        self.decoders = [stream_io.JointStateDecoder() for _ in INPUTS]  # one per stream: each caches its names
        self.input_subs = [self.input_subscription(topic, i, input_qos) for i, topic in enumerate(INPUTS)]
        self.override_inputs(p['override_type'])
        # Lock-step: the first answer waits until the controller (the node that publishes our first input)
        # subscribes to path_speed and every listed subscriber is matched (docs/startup.md). The pair came
        # from it, so its reader exists; none after CONTROLLER_WAIT_S: inputs and answers are split between
        # nodes (e.g. sm_replay feeding, another node listening).
        self.start_hold = ros_io.start_hold(
            self, [(self.speed_pub, [('controller', self.input_subs[0].topic_name)], CONTROLLER_WAIT_S),
                   (self.stamped_pub, []), (self.state_pub, [])],
            barrier=parse_barrier(p['start_barrier'])) if self.runtime.start_hold else None

        self.create_timer(p['diagnostics_period'], self.runtime.on_diagnostics_timer, clock=self.steady)
        self.create_timer(SOURCE_CHECK_PERIOD, self.count_sources, clock=self.steady)
        self.runtime.attach(ros_io.SteadyTimers(self, self.steady))
        law = p['switching'] + (f' (sigma_boundary={p["sigma_boundary"]} rad/s)' if p['switching'] == 'smooth' else '')
        # Logged by ros_io.run_node once the parameters passed its checks (an error comes alone).
        self.startup_line = (
            f'start: {self.runtime.describe()}, Ts={p["sample_time"]} s, a_f={p["a_f"]} rad/s, '
            f'lambda_dot_d={p["lambda_dot_d"]} 1/s, sigma_tolerance={p["sigma_tolerance"]} rad/s, switching {law}, '
            f'input_limit={p["input_limit"]} rad/s, joint_names={self.runtime.joint_names or "from the first pair"}, '
            f'namespace {self.get_namespace()}, in {", ".join(s.topic_name for s in self.input_subs)}, '
            f'out {self.speed_pub.topic_name}, {self.stamped_pub.topic_name}, {self.state_pub.topic_name}')

    # the runtime's views of the node (used by tests and the fuzz harness) -----------------------
    @property
    def core(self):
        return self.runtime.core

    @property
    def pairs(self):
        return self.runtime.pairs

    @property
    def rejected(self):
        return self.runtime.monitor.total

    # inputs ------------------------------------------------------------------------------------
    def input_subscription(self, topic, index, qos):
        """Input ``index`` of INPUTS, taken raw (real time: decoded within the budget) or as message objects."""
        if not (SERIALIZED_IO or self.runtime.budgeted):
            return self.create_subscription(JointState, topic, lambda m: self.on_input(stream_io.from_message(m), index),
                                            qos)
        return self.create_subscription(JointState, topic, lambda data: self.on_raw_input(data, index), qos, raw=True)

    def on_raw_input(self, data, index):
        """CDR bytes of input ``index``: decoded (real time: within the budget), refused bytes counted."""
        if not self.runtime.take_input():
            return
        try:
            msg = self.decoders[index].decode(data)
        except stream_io.CdrError as exc:
            self.runtime.reject_malformed(index, exc)
            return
        self.runtime.on_input(msg, index)

    def on_input(self, msg, index):
        """:param msg: joint_state_cdr.JointStateData (``stream_io.from_message`` of a JointState message)"""
        self.runtime.on_input(msg, index)

    def override_inputs(self, type_name):
        """The operator's ``speed_override`` (of ``type_name``), ``speed_override_stamped`` and ``~/pause``."""
        package, _, name = type_name.split('/')
        field = OVERRIDE_TYPES[type_name]
        msg_type = getattr(importlib.import_module(f'{package}.msg'), name)  # control_msgs: optional
        self.create_subscription(msg_type, 'speed_override', lambda m: self.runtime.on_override(getattr(m, field)),
                                 ros_io.STREAM_QOS)
        self.create_subscription(JointState, 'speed_override_stamped',
                                 lambda m: self.runtime.on_override_stamped(stream_io.from_message(m)),
                                 ros_io.STREAM_QOS)
        self.create_service(SetBool, '~/pause', self.on_pause)

    def on_pause(self, request, response):
        response.message = self.runtime.set_paused(request.data)
        response.success = True
        return response

    def count_sources(self):
        """The publishers of each input, from the graph cache (the runtime reacts to more than one)."""
        subs = dict(zip(INPUTS, self.input_subs))
        self.runtime.set_publishers({t: self.count_publishers(s.topic_name) for t, s in subs.items()},
                                    {t: s.topic_name for t, s in subs.items()})

    def set_live(self, values):
        if self.runtime is not None:  # (managed: not before configure)
            self.runtime.set_live(values)

    # supervision.Outputs -----------------------------------------------------------------------
    def publish(self, pub, msg):
        """Publish, or (lock-step, before the start handshake holds) keep it for then."""
        if self.start_hold is None:
            pub.publish(msg)
        else:
            self.start_hold.offer(lambda: pub.publish(msg), pub)

    def path_speed(self, lambda_dot, stamp_ns, stamped_first):
        """``path_speed`` (Float64) and ``path_speed_stamped`` (the stamp of the pair it answers).

        Without a subscriber the stamped one is not built (DDS would drop it), to keep the loop's cost; lock-step,
        not before the start handshake has released the first messages (a reader may match until then).
        """
        plain = (self.speed_pub, stream_io.float64_message(lambda_dot, SERIALIZED_IO))
        started = self.start_hold is None or self.start_hold.open
        if started and not self.stamped_pub.get_subscription_count():
            self.publish(*plain)
            return
        stamped = (self.stamped_pub, self.stamped_out.message(stamp_ns, velocity=(lambda_dot,)))
        for pub, msg in (stamped, plain) if stamped_first else (plain, stamped):
            self.publish(pub, msg)

    def state(self, stamp_ns, names, values):
        self.publish(self.state_pub, self.state_out.message(stamp_ns, position=values, names=names))

    def diagnostics(self, level, message, key_values):
        self.diag_pub.publish(ros_io.diagnostics(self, 'speed supervisor', level, message, key_values))

    def holding(self):
        return self.start_hold is not None and not self.start_hold.open

    def clocks(self, steady_ns):
        """The clocks stamp_window compares with, ``(name, ns)``."""
        ros = 'sim time' if self.get_parameter('use_sim_time').value else 'ROS time'
        return (('the steady clock', steady_ns), ('ROS time (the system clock)', self.system.now().nanoseconds),
                (ros, self.get_clock().now().nanoseconds))

    def subscribers(self):
        return self.speed_pub.get_subscription_count() + self.stamped_pub.get_subscription_count()

    def consumer_endpoints(self):
        readers = {(i.node_namespace, i.node_name) for pub in (self.speed_pub, self.stamped_pub)
                   for i in self.get_subscriptions_info_by_topic(pub.topic_name)}
        writers = {(i.node_namespace, i.node_name)
                   for i in self.get_publishers_info_by_topic(self.input_subs[0].topic_name)}
        return readers, writers

    def flush(self, lockstep):
        if lockstep:
            ros_io.close_lockstep(self, self.start_hold, (self.speed_pub, self.stamped_pub, self.state_pub))
            return
        for pub in (self.stamped_pub, self.speed_pub):
            pub.wait_for_all_acked(Duration(seconds=0.2))

    def close(self):
        """Shutdown (run_node): real time, the path speed ramps to 0 before the node goes; lock-step, what was
        sent reaches every reader first (managed: only once configured)."""
        if self.runtime is not None:
            self.runtime.close()


class SupervisorNode(SupervisorWiring, Node, ros_io.NodeLifecycle):
    """The supervisor, wired and running from construction."""

    def __init__(self, **kwargs):  # kwargs go to rclpy's Node (context, parameter_overrides, ...)
        super().__init__('sm_speed_supervisor', **kwargs)
        self.wire(ros_io.declare_parameters(self, SPEC))
        ros_io.watch_parameters(self, SPEC, self.set_live)


HELP = ros_io.help_text('sm_speed_supervisor', __doc__.strip().splitlines()[0], TOPICS, SPEC)


def main(args=None):
    sys.exit(ros_io.run_node(SupervisorNode, args, HELP))


if __name__ == '__main__':
    main()
