"""``puma_sim`` node: the kinematic PUMA-560 plant on ROS 2 (thin wrapper around ``plant``).

Lock-step protocol (mode ``lockstep``): once the start barrier holds, publish ``/clock`` = 0 and
``joint_states`` for sample 0; from then on, each ``joint_speed_command`` stamped with the current
sample's time advances the plant one sample and publishes ``/clock`` and ``joint_states`` for the
next one. Nothing advances without a command, so the run is identical whatever the CPU load.
Real time (mode ``realtime``): the simulator is the graph's only time master. A tick loop on
absolute steady-clock deadlines k*Ts (sleeping, and spinning the executor for commands in between)
integrates the latest command (zero once it is older than ``command_timeout``: its stamp is that of the joint state it
answers, on this node's steady clock) and publishes
``joint_states``; the controller and supervisor answer each joint_states at once. A tick whose
command does not answer the previous joint_states is a deadline miss; periods the loop overran
are integrated with the held command and counted as skipped. The figures are in /diagnostics and
printed as one ``REALTIME_STATS {json}`` line at exit.

Commands go through ``sm_runtime.validation`` (joint names, 6 finite speeds within
``command_limit``, stamps: lock-step exactly the current sample's, real time not going back);
rejections are counted per reason in /diagnostics. Lock-step: no command for
``lockstep_stale_timeout`` (steady clock) is reported stale; the plant does not move meanwhile.
"""

import math
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from sm_ros_common import markers, node_tools
from sm_runtime import ros_io, stream_io
from sm_runtime.start_gate import parse_barrier

from .parameters import SPEC, TOPICS
from .realtime import RealtimeStats  # noqa: F401 (also puma_sim.node.RealtimeStats)
from .runtime import runtime_class


def rotation_to_quaternion(rot):
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    trace = rot[0, 0] + rot[1, 1] + rot[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        return ((rot[2, 1] - rot[1, 2]) / s, (rot[0, 2] - rot[2, 0]) / s, (rot[1, 0] - rot[0, 1]) / s, 0.25 * s)
    i = int(np.argmax(np.diag(rot)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + rot[i, i] - rot[j, j] - rot[k, k])
    q = [0.0, 0.0, 0.0, (rot[k, j] - rot[j, k]) / s]
    q[i] = 0.25 * s
    q[j] = (rot[j, i] + rot[i, j]) / s
    q[k] = (rot[k, i] + rot[i, k]) / s
    return tuple(q)


def robot_markers(stamp_ns, link_points, ee_path):
    """MarkerArray of the arm: links (LINE_STRIP), joints (SPHERE_LIST), the end-effector path (LINE_STRIP)."""
    return MarkerArray(markers=[
        markers.marker(stamp_ns, 0, 'arm', Marker.LINE_STRIP, link_points, 0.04, (0.2, 0.4, 0.8, 1.0)),
        markers.marker(stamp_ns, 1, 'joints', Marker.SPHERE_LIST, link_points, 0.07, (0.9, 0.5, 0.1, 1.0)),
        markers.marker(stamp_ns, 2, 'ee_path', Marker.LINE_STRIP, ee_path, 0.005, (0.1, 0.7, 0.2, 1.0)),
    ])


class PumaSimNode(Node, ros_io.NodeLifecycle):
    """Declares the parameters, creates the publishers, subscription and timers; ``self.runtime`` (the mode's
    ``runtime`` class) decides what each event does and answers through the methods below."""

    def __init__(self, **kwargs):  # kwargs go to rclpy's Node (context, parameter_overrides, ...)
        super().__init__('puma_sim', **kwargs)
        p = ros_io.declare_parameters(self, SPEC)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        barrier = parse_barrier(p['start_barrier'])
        self.runtime = runtime_class(p['mode'])(p, self, self.get_logger(), lambda: self.steady.now().nanoseconds,
                                                barrier=barrier)
        runtime = self.runtime
        ros_io.watch_parameters(self, SPEC, runtime.set_live)

        qos = ros_io.writer_qos(p['mode'])
        self.state_pub = self.create_publisher(JointState, 'joint_states', qos)
        self.state_out = stream_io.JointStateOutput(runtime.joint_names, p['serialized_io'])
        self.pose_pub = self.create_publisher(PoseStamped, 'ee_pose', qos)
        self.marker_pub = self.create_publisher(MarkerArray, 'robot_markers', qos)
        self.command_sub = stream_io.joint_state_subscription(
            self, 'joint_speed_command', runtime.on_command, ros_io.STREAM_QOS, p['serialized_io'],
            on_error=runtime.reject_malformed)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', ros_io.DIAGNOSTICS_QOS)
        self.create_timer(p['diagnostics_period'], runtime.publish_diagnostics, clock=self.steady)
        outputs = [self.state_pub, self.pose_pub, self.marker_pub]
        self.clock_pub = self.start_hold = None
        if runtime.owns_clock:
            self.clock_pub = self.create_publisher(ClockMsg, '/clock', ros_io.LOCKSTEP_WRITER_QOS)
            outputs.append(self.clock_pub)
        if runtime.start_hold:
            # Sample 0 waits until the controller (the node that publishes our command topic) subscribes to
            # joint_states and every listed subscriber is matched, then start_settle_time (the barrier, if
            # any, has settled already) (docs/startup.md).
            self.start_hold = ros_io.start_hold(self, [
                (self.state_pub, [('controller', self.command_sub.topic_name)]), (self.clock_pub, []),
                (self.pose_pub, []), (self.marker_pub, [])],
                settle_time=0.0 if barrier else p['start_settle_time'], barrier=barrier)
        # The barrier's entries for our own outputs are the writers' (start_hold); the others are graph counts.
        own = {pub.topic_name for pub in outputs}
        self.graph_barrier = [(t, n) for t, n in barrier if self.resolve_topic_name(t) not in own]
        runtime.attach(ros_io.SteadyTimers(self, self.steady))
        # Logged by ros_io.run_node once the parameters passed its checks (an error comes alone).
        self.startup_line = (
            f'start: {p["mode"]}, Ts={p["sample_time"]} s, q(0)={runtime.plant.q.tolist()} rad, command_limit='
            f'{p["command_limit"]} rad/s, marker_decimation={p["marker_decimation"]}, {runtime.describe()}, '
            f'namespace {self.get_namespace()}, in {self.command_sub.topic_name}, '
            f'out {", ".join(pub.topic_name for pub in outputs)}')

    @property
    def rejected(self):
        return self.runtime.monitor.total

    def spin_loop(self, executor):
        """node_tools.spin_own_schedule: the mode's own loop (real time), then the usual spinning."""
        self.runtime.run(lambda timeout: executor.spin_once(timeout_sec=timeout), lambda: ros_io.ok(self))

    # the runtime's outputs ---------------------------------------------------------------------
    def publish(self, pub, msg):
        """Publish, or (lock-step, before the start handshake holds) keep it for then."""
        if self.start_hold is None:
            pub.publish(msg)
        else:
            self.start_hold.offer(lambda: pub.publish(msg), pub)

    def clock(self, stamp_ns):
        msg = ClockMsg()
        ros_io.set_stamp(msg.clock, stamp_ns)
        self.publish(self.clock_pub, msg)

    def state(self, stamp_ns, q, q_dot):
        self.publish(self.state_pub, self.state_out.message(stamp_ns, q, q_dot))

    def pose(self, stamp_ns, transform):
        pose = PoseStamped()
        ros_io.set_stamp(pose.header.stamp, stamp_ns)
        pose.header.frame_id = 'base_shoulder'
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in transform[:3, 3])
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = rotation_to_quaternion(transform[:3, :3])
        self.publish(self.pose_pub, pose)

    def markers(self, stamp_ns, link_points, ee_path):
        """The arm (link origins as a line, joints as spheres) and the end-effector path so far, in base_shoulder."""
        self.publish(self.marker_pub, robot_markers(stamp_ns, link_points, ee_path))

    def diagnostics(self, level, message, key_values):
        self.diag_pub.publish(ros_io.diagnostics(self, 'puma_sim', level, message, key_values))

    def holding(self):
        return self.start_hold is not None and not self.start_hold.open

    def hold_reason(self):
        return self.start_hold.reason

    def missing_subscribers(self):
        """The start_barrier topics (beyond our own outputs) still short of subscribers: ``'topic (n/N)'``."""
        counts = [(t, self.count_subscribers(t), n) for t, n in self.graph_barrier]
        return [f'{t} ({c}/{n})' for t, c, n in counts if c < n]

    def flush(self):
        ros_io.close_lockstep(self, self.start_hold, (self.state_pub, self.clock_pub, self.pose_pub, self.marker_pub))

    def close(self):
        self.runtime.close()


HELP = ros_io.help_text('puma_sim', __doc__.strip().splitlines()[0], TOPICS, SPEC)


def main(args=None):
    sys.exit(ros_io.run_node(PumaSimNode, args, HELP, spin=node_tools.spin_own_schedule))


if __name__ == '__main__':
    main()
