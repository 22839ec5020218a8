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

Commands go through ``sm_speed_supervisor.validation`` (joint names, 6 finite speeds within
``command_limit``, stamps: lock-step exactly the current sample's, real time not going back);
rejections are counted per reason in /diagnostics. Lock-step: no command for
``lockstep_stale_timeout`` (steady clock) is reported stale; the plant does not move meanwhile.
"""

import json
import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from sm_ros_common import markers, node_tools
from sm_speed_supervisor import ros_io, stream_io, validation
from sm_speed_supervisor.start_gate import parse_barrier

from puma_description import kinematics
from .parameters import SPEC, TOPICS
from .plant import KinematicPlant
from .realtime import RealtimeStats, TickSchedule, set_timer_slack_ns  # noqa: F401 (also puma_sim.node.RealtimeStats)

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


#: Real-time loop: stop spinning this long before a deadline and sleep to it (spin_once(timeout) returns
#: ~70-90 us late), then one spin_once(0) takes a command that arrived meanwhile.
SPIN_MARGIN_NS = 150_000


#: End-effector positions kept for the path marker (at 20-sample decimation and 1 ms: the last 10 s, longer than
#: a paper run). The marker is built and sent on the simulator's loop: 2,000 points cost ~4 ms every 20th sample.
MARKER_PATH_POINTS = 500
MARKER_FRAME = markers.MARKER_FRAME


def robot_markers(stamp_ns, link_points, ee_path):
    """MarkerArray of the arm: links (LINE_STRIP), joints (SPHERE_LIST), the end-effector path (LINE_STRIP)."""
    return MarkerArray(markers=[
        markers.marker(stamp_ns, 0, 'arm', Marker.LINE_STRIP, link_points, 0.04, (0.2, 0.4, 0.8, 1.0)),
        markers.marker(stamp_ns, 1, 'joints', Marker.SPHERE_LIST, link_points, 0.07, (0.9, 0.5, 0.1, 1.0)),
        markers.marker(stamp_ns, 2, 'ee_path', Marker.LINE_STRIP, ee_path, 0.005, (0.1, 0.7, 0.2, 1.0)),
    ])


class PumaSimNode(Node):
    def __init__(self, **kwargs):  # kwargs go to rclpy's Node (context, parameter_overrides, ...)
        super().__init__('puma_sim', **kwargs)
        p = ros_io.declare_parameters(self, SPEC)
        self.mode = p['mode']
        self.joint_names = list(p['joint_names'])
        q0 = np.array(p['initial_joint_positions'], dtype=float)
        if q0.size == 1:
            q0 = kinematics.ikine(np.array(p['initial_pose'], dtype=float), p['ik_config'])
        self.plant = KinematicPlant(q0, p['sample_time'])
        self.sample_ns = ros_io.seconds_to_ns(p['sample_time'])
        self.barrier = parse_barrier(p['start_barrier'])
        self.settle_time = p['start_settle_time']
        self.live = {k: p[k] for k in SPEC.live}
        self.command_fresh = validation.Freshness(0)
        self.set_timeouts()
        ros_io.watch_parameters(self, SPEC, self.set_live)
        self.monitor = validation.InputMonitor(self.get_logger().warning)
        self.last_command_stamp = None
        self.stale = False
        self.stale_events = 0

        self.state_pub = self.create_publisher(JointState, 'joint_states', ros_io.writer_qos(self.mode))
        self.state_out = stream_io.JointStateOutput(self.joint_names, p['serialized_io'])
        self.pose_pub = self.create_publisher(PoseStamped, 'ee_pose', ros_io.writer_qos(self.mode))
        self.marker_decimation = p['marker_decimation']
        self.marker_pub = self.create_publisher(MarkerArray, 'robot_markers', ros_io.writer_qos(self.mode))
        self.ee_path = []  # end-effector positions at the marker samples, m
        self.command_sub = stream_io.joint_state_subscription(
            self, 'joint_speed_command', self.on_command, ros_io.STREAM_QOS, p['serialized_io'],
            on_error=lambda exc: self.monitor.reject('joint_speed_command', validation.Rejection('malformed', str(exc))))
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', ros_io.DIAGNOSTICS_QOS)
        self.started = False
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p['diagnostics_period'], self.publish_diagnostics, clock=self.steady)
        self.start_hold = None
        if self.mode == 'lockstep':
            self.clock_pub = self.create_publisher(ClockMsg, '/clock', ros_io.LOCKSTEP_WRITER_QOS)
            # Sample 0 waits until the controller (the node that publishes our command topic) subscribes to
            # joint_states and every listed subscriber is matched, then start_settle_time (the barrier, if
            # any, has settled already) (docs/startup.md).
            self.start_hold = ros_io.start_hold(self, [
                (self.state_pub, [('controller', self.command_sub.topic_name)]), (self.clock_pub, []),
                (self.pose_pub, []), (self.marker_pub, [])],
                settle_time=0.0 if self.barrier else self.settle_time, barrier=self.barrier)
            # The barrier's entries for our own outputs are the writers' (start_hold); the others are graph counts.
            own = {pub.topic_name for pub in (self.state_pub, self.clock_pub, self.pose_pub, self.marker_pub)}
            self.graph_barrier = [(t, n) for t, n in self.barrier if self.resolve_topic_name(t) not in own]
            self.barrier_since = None
            self.barrier_logged = False
            self.barrier_timer = self.create_timer(0.02, self.check_barrier, clock=self.steady)
            self.create_timer(min(0.1, p['lockstep_stale_timeout'] / 4.0), self.check_lockstep_stale,
                              clock=self.steady)
        else:
            self.last_command = np.zeros(kinematics.N_JOINTS)
            self.pose_decimation = p['pose_decimation']
            self.rt = RealtimeStats()
            self.last_state_stamp = None
            self.spin_loop = self.realtime_loop  # node_tools.spin_own_schedule runs it instead of its own loop
            self.started = True
        if self.mode == 'lockstep':
            start = (f'start_barrier={[f"{t}:{n}" for t, n in self.barrier] or "none"}, '
                     f'start_settle_time={self.settle_time} s, lockstep_stale_timeout={p["lockstep_stale_timeout"]} s')
        else:
            start = f'command_timeout={p["command_timeout"]} s, pose_decimation={p["pose_decimation"]}'
        topics_out = [self.state_pub.topic_name, self.pose_pub.topic_name, self.marker_pub.topic_name] + (
            [self.clock_pub.topic_name] if self.mode == 'lockstep' else [])
        # Logged by ros_io.run_node once the parameters passed its checks (an error comes alone).
        self.startup_line = (
            f'start: {self.mode}, Ts={p["sample_time"]} s, q(0)={q0.tolist()} rad, command_limit='
            f'{p["command_limit"]} rad/s, marker_decimation={self.marker_decimation}, {start}, namespace {self.get_namespace()}, '
            f'in {self.command_sub.topic_name}, out {", ".join(topics_out)}')

    @property
    def rejected(self):
        return self.monitor.total

    def now_ns(self):
        return self.steady.now().nanoseconds

    def set_timeouts(self):
        key = 'command_timeout' if self.mode == 'realtime' else 'lockstep_stale_timeout'
        self.command_fresh.timeout_ns = ros_io.seconds_to_ns(self.live[key])

    def set_live(self, values):
        self.live = values
        self.set_timeouts()

    def set_stale(self, stale):
        if stale == self.stale:
            return
        self.stale = stale
        if stale:
            self.stale_events += 1
            self.get_logger().warning('joint_speed_command stale: ' + (
                'joints stopped (zero speed)' if self.mode == 'realtime' else 'plant holds (lock-step paused)'),
                throttle_duration_sec=1.0)
        else:
            self.get_logger().info('joint_speed_command is back', throttle_duration_sec=1.0)

    # lock-step -------------------------------------------------------------------------------
    def check_barrier(self):
        missing = [f'{t} ({self.count_subscribers(t)}/{n})' for t, n in self.graph_barrier if self.count_subscribers(t) < n]
        if missing:
            if not self.barrier_logged:
                self.barrier_logged = True
                self.get_logger().info('start: holding sample 0 for start_barrier: ' + ', '.join(missing))
            self.barrier_since = None
            return
        if self.barrier_since is None:
            self.barrier_since = self.now_ns()
        if self.now_ns() - self.barrier_since < self.settle_time * 1e9:
            return
        self.barrier_timer.cancel()
        self.started = True
        self.publish_step()

    def publish_step(self):
        stamp_ns = self.plant.step_count * self.sample_ns  # integer, exact for any k
        clock = ClockMsg()
        ros_io.set_stamp(clock.clock, stamp_ns)
        self.publish(self.clock_pub, clock)
        self.publish_state(stamp_ns)

    def publish(self, pub, msg):
        """Publish, or (lock-step, before the start handshake holds) keep it for then."""
        if self.start_hold is None:
            pub.publish(msg)
        else:
            self.start_hold.offer(lambda: pub.publish(msg), pub)

    def publish_state(self, stamp_ns, pose=True):
        self.publish(self.state_pub, self.state_out.message(stamp_ns, self.plant.q, self.plant.q_dot))
        if self.marker_decimation and self.plant.step_count % self.marker_decimation == 0:
            self.publish_markers(stamp_ns)
        if not pose:
            return
        transform = kinematics.fkine(self.plant.q)
        pose = PoseStamped()
        ros_io.set_stamp(pose.header.stamp, stamp_ns)
        pose.header.frame_id = 'base_shoulder'
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in transform[:3, 3])
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = rotation_to_quaternion(transform[:3, :3])
        self.publish(self.pose_pub, pose)

    def publish_markers(self, stamp_ns):
        """The arm (link origins as a line, joints as spheres) and the end-effector path so far, in base_shoulder."""
        points = kinematics.link_origins(self.plant.q)
        self.ee_path.append(kinematics.fkine(self.plant.q)[:3, 3])
        del self.ee_path[:-MARKER_PATH_POINTS]
        self.publish(self.marker_pub, robot_markers(stamp_ns, points, self.ee_path))

    def on_command(self, msg):
        """:param msg: joint_state_cdr.JointStateData (stream_io)"""
        if self.mode == 'lockstep' and not self.started:
            return
        stamp_ns = msg.stamp_ns
        expected_ns = self.plant.step_count * self.sample_ns if self.mode == 'lockstep' else None
        rejection = validation.check_vector(msg.velocity, msg.name, stamp_ns, expected_names=self.joint_names,
                                            bound=self.live['command_limit'], last_stamp_ns=self.last_command_stamp,
                                            allow_repeat=self.mode == 'realtime', expected_stamp_ns=expected_ns)
        now = self.now_ns()
        if rejection is None and self.mode == 'realtime' and stamp_ns > now:
            rejection = validation.Rejection('stamp_unexpected', f'stamp {stamp_ns} ns is ahead of this '
                                                                 f'simulator\'s clock ({now} ns)')
        if rejection is not None:
            self.monitor.reject('joint_speed_command', rejection)
            return
        self.last_command_stamp = stamp_ns
        # Real time: a command is as old as the joint state it answers (its stamp, our steady clock), so one
        # that waited in a queue (a stalled process) is not taken as fresh.
        self.command_fresh.touch(stamp_ns if self.mode == 'realtime' else now)
        velocity = np.asarray(msg.velocity, dtype=float)
        if self.mode == 'realtime':
            self.last_command = velocity
            if stamp_ns == self.last_state_stamp:
                self.rt.answered(now - stamp_ns)  # arrival minus the tick it answers
            return
        self.set_stale(False)
        self.plant.step(velocity)
        self.publish_step()

    def check_lockstep_stale(self):
        if self.started and self.command_fresh.stale(self.now_ns()):
            self.set_stale(True)

    # real time -------------------------------------------------------------------------------
    def realtime_loop(self, executor):
        """Tick on absolute deadlines; between ticks, spin for commands until the deadline is near."""
        set_timer_slack_ns(1)  # nanosleep wakes up ~50 us late with the default slack
        schedule = TickSchedule(self.sample_ns, time.monotonic_ns())  # the steady clock of rclpy's STEADY_TIME
        while ros_io.ok(self):
            remaining = schedule.remaining(time.monotonic_ns())
            if remaining > SPIN_MARGIN_NS:
                executor.spin_once(timeout_sec=(remaining - SPIN_MARGIN_NS) / 1e9)
                continue
            if remaining > 0:
                time.sleep(remaining / 1e9)
            # A command that arrived in the margin (public API: one spin_once(0), ~70-80 us p50 on the
            # 2-core machine, which the tick then comes late by; the deadlines stay on the k*Ts grid).
            executor.spin_once(timeout_sec=0)
            now = time.monotonic_ns()
            self.on_tick(now, schedule.tick(now))

    def on_tick(self, now, steps=1):
        # Before the first command, and once the last one is older than command_timeout: stand still.
        fresh = self.command_fresh.last_ns is not None and not self.command_fresh.stale(now)
        self.set_stale(self.command_fresh.last_ns is not None and not fresh)
        on_time = self.last_state_stamp is not None and self.last_command_stamp == self.last_state_stamp
        self.rt.tick(now, on_time, steps - 1, self.command_fresh.last_ns is not None)
        command = self.last_command if fresh else np.zeros(kinematics.N_JOINTS)
        for _ in range(steps):  # a skipped sample: the held command acts for it too
            self.plant.step(command)
        self.last_state_stamp = now
        self.publish_state(now, pose=self.rt.ticks % self.pose_decimation == 0)

    def close(self):
        if self.mode == 'realtime':
            print('REALTIME_STATS ' + json.dumps(self.rt.summary()), flush=True)
        else:  # what was sent reaches every reader (the recorder's included) first
            ros_io.close_lockstep(self, self.start_hold, (self.state_pub, self.clock_pub, self.pose_pub, self.marker_pub))

    def publish_diagnostics(self):
        if not self.started:
            level, message = DiagnosticStatus.WARN, 'waiting for the start barrier'
        elif self.start_hold is not None and not self.start_hold.open:
            level, message = DiagnosticStatus.WARN, 'holding sample 0: ' + (self.start_hold.reason or 'peers')
        elif self.stale:
            level, message = DiagnosticStatus.ERROR, 'stale command: ' + (
                'joints stopped' if self.mode == 'realtime' else 'plant holds')
        elif self.command_fresh.last_ns is None:
            level, message = DiagnosticStatus.WARN, 'waiting for joint_speed_command'
        else:
            level, message = DiagnosticStatus.OK, 'running'
        age = self.command_fresh.age_ns(self.now_ns())
        values = [('steps', self.plant.step_count), ('sim_time_s', self.plant.time), ('stale', self.stale),
                  ('stale_events', self.stale_events),
                  ('command_age_s', 'none' if age is None else f'{age / 1e9:.4f}')]
        if self.mode == 'realtime':
            values += [(f'realtime_{k}', v) for k, v in self.rt.summary().items()]
        self.diag_pub.publish(ros_io.diagnostics(self, 'puma_sim', level, message, values + self.monitor.key_values()))


HELP = ros_io.help_text('puma_sim', __doc__.strip().splitlines()[0], TOPICS, SPEC)


def main(args=None):
    sys.exit(ros_io.run_node(PumaSimNode, args, HELP, spin=node_tools.spin_own_schedule))


if __name__ == '__main__':
    main()
