"""``kinematic_controller`` node: Fig. 1's 2-DOF path-tracking controller plus saturation on ROS 2.

Lock-step: sample k is computed when ``joint_states`` stamped k*Ts has arrived and, with
``path_speed_source: topic``, the k-th ``path_speed`` message (the supervisor answers each
sample's joint-speed pair with the path speed of the next sample; sample 0 uses 0, i.e. f_SM(0) = 0).
Real time: each joint_states is answered at once with the latest path speed
(``realtime_trigger: event``, the simulator is the time master), or a wall-clock timer at
``sample_time`` uses the latest joint state and path speed (``timer``). The path speed comes from
``path_speed_stamped`` (``path_speed_stamped: true``): each answer carries the stamp of the pair it
answers, so late and missing answers are counted in /diagnostics; and the lambda_dot in use never
falls faster than ``max_deceleration`` (``path_speed_input.PathSpeedRamp``).
When lambda reaches its end the node logs it, flushes its publishers and exits with code 0.

Inputs go through ``sm_runtime.validation`` (joint names, 6 finite positions within
``position_limit``, increasing stamps; path speed finite in [0, ``path_speed_limit``]); rejections
are counted per topic and reason in /diagnostics. Real time: joint_states older than
``stale_timeout`` -> zero joint speed command (``joint_speed_saturated`` = 0, lambda held);
path_speed older than ``stale_timeout`` (arrival, or stamp behind the last pair sent) -> lambda_dot
ramps to 0 at ``max_deceleration`` (then lambda held, the position loop keeps the robot on the
path). Lock-step: a wait longer than ``lockstep_stale_timeout`` (steady clock) is reported stale;
nothing moves meanwhile (the simulator advances only on a command).
"""

import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from sm_ros_common import markers
from sm_runtime import ros_io, stream_io
from sm_runtime.start_gate import parse_barrier

from .parameters import SPEC, TOPICS
from .runtime import STATE_NAMES, runtime_class  # noqa: F401 (also kinematic_controller.node.STATE_NAMES)

#: Real time, event: joint_states keeps only the newest message (reliable, like the publisher's end).
NEWEST_ONLY_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                             history=HistoryPolicy.KEEP_LAST, depth=1)


#: Points of the reference path's line marker.
REFERENCE_LINE_POINTS = 400


def reference_line(path, points=REFERENCE_LINE_POINTS):
    """Positions ``f(lambda)[:3]`` (m) over ``[0, lambda_end]``: the whole reference path."""
    return np.array([path.f(lam)[:3] for lam in np.linspace(0.0, path.lambda_end, points)])


def reference_path_marker(line):
    """The reference path's LINE_STRIP (stamp 0): built once, its stamp set at each publish."""
    return markers.marker(0, 0, 'reference_path', Marker.LINE_STRIP, line, 0.004, (0.6, 0.6, 0.6, 0.8))


def reference_markers(stamp_ns, path_marker, point):
    """MarkerArray: the reference path (``path_marker``, now stamped ``stamp_ns``) and the reference point
    ``f(lambda)`` now (SPHERE_LIST)."""
    ros_io.set_stamp(path_marker.header.stamp, stamp_ns)
    return MarkerArray(markers=[
        path_marker,
        markers.marker(stamp_ns, 1, 'reference_point', Marker.SPHERE_LIST, [point], 0.02, (0.9, 0.1, 0.1, 1.0)),
    ])


class KinematicControllerNode(Node, ros_io.NodeLifecycle):
    """Declares the parameters, creates the publishers, subscriptions and timers; ``self.runtime`` (the mode's
    ``runtime`` class) decides what each event does and answers through the methods below."""

    def __init__(self, **kwargs):  # kwargs go to rclpy's Node (context, parameter_overrides, ...)
        super().__init__('kinematic_controller', **kwargs)
        p = ros_io.declare_parameters(self, SPEC)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.runtime = runtime_class(p['mode'], p['realtime_trigger'])(
            p, self, self.get_logger(), lambda: self.steady.now().nanoseconds)
        ros_io.watch_parameters(self, SPEC, self.runtime.set_live)
        runtime = self.runtime

        qos = ros_io.writer_qos(p['mode'])
        self.desired_pub = self.create_publisher(JointState, 'joint_speed_desired', qos)
        self.saturated_pub = self.create_publisher(JointState, 'joint_speed_saturated', qos)
        self.state_pub = self.create_publisher(JointState, 'controller_state', qos)
        self.marker_pub = self.create_publisher(MarkerArray, 'reference_markers', qos)
        # 400 points: built once (~0.6 ms); rclpy converts the message when publish() is called, so the
        # marker can be re-stamped for the next one (the start hold keeps sample 0's only until sample 1).
        self.reference_path_marker = reference_path_marker(reference_line(runtime.path))
        serialized = p['serialized_io']
        self.speeds_out = stream_io.JointStateOutput(runtime.joint_names, serialized)  # q_dot_d and q_dot_ds
        self.state_out = stream_io.JointStateOutput(STATE_NAMES, serialized)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', ros_io.DIAGNOSTICS_QOS)
        # Real time, event: only the newest joint state matters (older ones are past their deadline), so the
        # queue holds one; a newer message replaces an unread one.
        state_qos = NEWEST_ONLY_QOS if runtime.newest_state_only else ros_io.STREAM_QOS
        self.state_sub = stream_io.joint_state_subscription(
            self, 'joint_states', runtime.on_joint_states, state_qos, serialized,
            on_error=lambda exc: runtime.reject_malformed('joint_states', exc))
        self.speed_sub = None
        if runtime.path_speed_stamped:
            self.speed_sub = stream_io.joint_state_subscription(
                self, 'path_speed_stamped', runtime.on_path_speed_stamped, ros_io.STREAM_QOS, serialized,
                on_error=lambda exc: runtime.reject_malformed('path_speed_stamped', exc))
        elif runtime.use_topic:
            self.speed_sub = stream_io.float64_subscription(
                self, 'path_speed', runtime.on_path_speed, ros_io.STREAM_QOS, serialized,
                on_error=lambda exc: runtime.reject_malformed('path_speed', exc))
        # Lock-step: the first sample's outputs wait until their consumers subscribe (docs/startup.md): the
        # simulator (publishes joint_states) for q_dot_ds, the supervisor (publishes path_speed) for both.
        simulator = ('simulator', self.state_sub.topic_name)
        supervisor = [('supervisor', self.speed_sub.topic_name)] if self.speed_sub is not None else []
        self.start_hold = ros_io.start_hold(
            self, [(self.desired_pub, supervisor), (self.saturated_pub, [simulator] + supervisor),
                   (self.state_pub, []), (self.marker_pub, [])],
            barrier=parse_barrier(p['start_barrier'])) if runtime.start_hold else None
        self.create_timer(p['diagnostics_period'], runtime.publish_diagnostics, clock=self.steady)
        for period, callback in runtime.timers():
            self.create_timer(period, callback, clock=self.steady)

        mode, stale, stop = runtime.describe()
        minimum = '-joint_speed_max' if list(p['joint_speed_min']) == [0.0] else list(p['joint_speed_min'])
        topics_in = [self.state_sub.topic_name] + ([self.speed_sub.topic_name] if self.speed_sub else [])
        source = self.speed_sub.topic_name if self.speed_sub else f'constant {p["constant_path_speed"]} 1/s'
        # Logged by ros_io.run_node once the parameters passed its checks (an error comes alone).
        self.startup_line = (
            f'start: {mode}, Ts={p["sample_time"]} s, saturation {p["saturation"]}, '
            f'joint_acceleration_max={list(p["joint_acceleration_max"])} rad/s^2, '
            f'joint_speed_max={list(p["joint_speed_max"])} rad/s, joint_speed_min={minimum}, gain={p["gain"]} 1/s, '
            f'eps={p["eps"]}, lambda_end={p["lambda_end"]}, path {p["path_orientation"]} from {list(p["path_start"])}, '
            f'path speed from {source}, position_limit={p["position_limit"]} rad, '
            f'path_speed_limit={p["path_speed_limit"]} 1/s, stale_timeout={stale} s, {stop}'
            f'namespace {self.get_namespace()}, in {", ".join(topics_in)}, out {self.desired_pub.topic_name}, '
            f'{self.saturated_pub.topic_name}, {self.state_pub.topic_name}, {self.marker_pub.topic_name}')

    @property
    def done(self):  # run_node: the node exits 0 once the path's end is reached
        return self.runtime.done

    @property
    def rejected(self):
        return self.runtime.monitor.total

    # the runtime's outputs ---------------------------------------------------------------------
    def publish(self, pub, msg):
        """Publish, or (lock-step, before the start handshake holds) keep it for then."""
        if self.start_hold is None:
            pub.publish(msg)
        else:  # the lock-step stale watch counts from when the sample went out
            self.start_hold.offer(lambda: (pub.publish(msg), self.runtime.released()), pub)

    def speeds(self, stamp_ns, q_dot_d, q_dot_ds):
        """q_dot_ds first: the simulator's next step (the loop's critical path) waits for it only."""
        self.publish(self.saturated_pub, self.speeds_out.message(stamp_ns, velocity=q_dot_ds))
        self.publish(self.desired_pub, self.speeds_out.message(stamp_ns, velocity=q_dot_d))

    def zero_command(self, stamp_ns, zero):
        self.saturated_pub.publish(self.speeds_out.message(stamp_ns, velocity=zero))

    def markers(self, stamp_ns, point):
        self.publish(self.marker_pub, reference_markers(stamp_ns, self.reference_path_marker, point))

    def state(self, stamp_ns, values):
        self.publish(self.state_pub, self.state_out.message(stamp_ns, position=values))

    def diagnostics(self, level, message, key_values):
        self.diag_pub.publish(ros_io.diagnostics(self, 'kinematic controller', level, message, key_values))

    def holding(self):
        return self.start_hold is not None and not self.start_hold.open

    def finish(self):
        ros_io.close_lockstep(self, self.start_hold,
                              (self.desired_pub, self.saturated_pub, self.state_pub, self.marker_pub))


HELP = ros_io.help_text('kinematic_controller', __doc__.strip().splitlines()[0], TOPICS, SPEC)


def main(args=None):
    sys.exit(ros_io.run_node(KinematicControllerNode, args, HELP))


if __name__ == '__main__':
    main()
