"""``puma_sim`` node: the kinematic PUMA-560 plant on ROS 2 (thin wrapper around ``plant``).

Lock-step protocol (mode ``lockstep``): once the start barrier holds, publish ``/clock`` = 0 and
``joint_states`` for sample 0; from then on, each ``joint_speed_command`` stamped with the current
sample's time advances the plant one sample and publishes ``/clock`` and ``joint_states`` for the
next one. Nothing advances without a command, so the run is identical whatever the CPU load.
Real time (mode ``realtime``): a wall-clock timer at ``sample_time`` integrates the latest command
(zero once it is older than ``command_timeout``) and publishes ``joint_states``.
"""

import math
import sys

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from sm_speed_supervisor import ros_io

from . import kinematics
from .plant import KinematicPlant

PARAMETERS = [
    ros_io.Param('mode', 'lockstep', "'lockstep' (advance on each command, owns /clock) or 'realtime' "
                 '(wall-clock timer)', read_only=True),
    ros_io.Param('sample_time', 0.001, 'Ts: integration step and timer period, s',
                 float_range=(1e-6, 1.0), read_only=True),
    ros_io.Param('joint_names', list(kinematics.JOINT_NAMES), 'names in joint_states, one per joint',
                 read_only=True),
    ros_io.Param('initial_joint_positions', [0.0], 'q(0), rad; [0.0] (one value) means: solve initial_pose '
                 'by inverse kinematics instead', read_only=True),
    ros_io.Param('initial_pose', [0.68, -0.25, 0.19, 0.2, math.pi - 0.2, 0.1],
                 'p(0) = [x y z alpha beta gamma] (m, rad, roll-pitch-yaw) in the shoulder-height base frame',
                 read_only=True),
    ros_io.Param('ik_config', 'run', 'IK configuration letters: l/r arm, u/d elbow, n/f wrist', read_only=True),
    ros_io.Param('start_barrier', [''], "lockstep: 'topic:N' entries; sample 0 is published once every topic "
                 'has at least N subscribers (so nothing published is missed)', read_only=True),
    ros_io.Param('start_settle_time', 0.3, 'lockstep: wait this long (wall clock, s) after the barrier holds, '
                 'for discovery to finish on the other side', float_range=(0.0, 10.0), read_only=True),
    ros_io.Param('command_timeout', 0.01, 'realtime: a command older than this (s) is stale and the joints '
                 'stop', float_range=(1e-4, 10.0)),
]
TOPICS = [('sub', 'joint_speed_command', 'sensor_msgs/msg/JointState (velocity)'),
          ('pub', 'joint_states', 'sensor_msgs/msg/JointState (position, velocity)'),
          ('pub', 'ee_pose', 'geometry_msgs/msg/PoseStamped'),
          ('pub', '/clock', 'rosgraph_msgs/msg/Clock (lockstep only)')]


def parse_barrier(entries):
    """``['topic:N', ...]`` -> ``[(topic, N)]``; raises ValueError on a malformed entry."""
    out = []
    for entry in entries:
        if not entry:
            continue
        topic, sep, count = entry.rpartition(':')
        if not sep or not topic or not count.isdigit():
            raise ValueError(f"start_barrier entry {entry!r} is not 'topic:N'")
        out.append((topic, int(count)))
    return out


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


class PumaSimNode(Node):
    def __init__(self):
        super().__init__('puma_sim')
        p = ros_io.declare_all(self, PARAMETERS)
        if p['mode'] not in ros_io.MODES:
            raise ValueError(f"mode must be one of {ros_io.MODES}, got {p['mode']!r}")
        self.mode = p['mode']
        self.joint_names = list(p['joint_names'])
        if len(self.joint_names) != kinematics.N_JOINTS:
            raise ValueError(f'joint_names needs {kinematics.N_JOINTS} names, got {self.joint_names}')
        q0 = np.array(p['initial_joint_positions'], dtype=float)
        if q0.size == 1:
            q0 = kinematics.ikine(np.array(p['initial_pose'], dtype=float), p['ik_config'])
        elif q0.size != kinematics.N_JOINTS:
            raise ValueError(f'initial_joint_positions needs {kinematics.N_JOINTS} values, got {q0.tolist()}')
        self.plant = KinematicPlant(q0, p['sample_time'])
        self.sample_ns = ros_io.seconds_to_ns(p['sample_time'])
        self.barrier = parse_barrier(p['start_barrier'])
        self.settle_time = p['start_settle_time']
        self.command_timeout_ns = ros_io.seconds_to_ns(p['command_timeout'])

        self.state_pub = self.create_publisher(JointState, 'joint_states', ros_io.STREAM_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, 'ee_pose', ros_io.STREAM_QOS)
        self.create_subscription(JointState, 'joint_speed_command', self.on_command, ros_io.STREAM_QOS)
        self.started = False
        self.rejected = 0
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.mode == 'lockstep':
            self.clock_pub = self.create_publisher(ClockMsg, '/clock', ros_io.CLOCK_QOS)
            self.barrier_since = None
            self.barrier_timer = self.create_timer(0.02, self.check_barrier, clock=self.steady)
        else:
            self.last_command = np.zeros(kinematics.N_JOINTS)
            self.last_command_ns = None
            self.create_timer(p['sample_time'], self.on_tick, clock=self.steady)
            self.started = True
            self.publish_state(self.now_ns())
        self.get_logger().info(f'{self.mode} at Ts={p["sample_time"]} s, q(0)={np.round(q0, 4).tolist()}')

    def now_ns(self):
        return self.steady.now().nanoseconds

    # lock-step -------------------------------------------------------------------------------
    def check_barrier(self):
        missing = [f'{t} ({self.count_subscribers(t)}/{n})' for t, n in self.barrier if self.count_subscribers(t) < n]
        if missing:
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
        self.clock_pub.publish(clock)
        self.publish_state(stamp_ns)

    def publish_state(self, stamp_ns):
        self.state_pub.publish(ros_io.joint_state(stamp_ns, self.joint_names, self.plant.q, self.plant.q_dot))
        transform = kinematics.fkine(self.plant.q)
        pose = PoseStamped()
        ros_io.set_stamp(pose.header.stamp, stamp_ns)
        pose.header.frame_id = 'base_shoulder'
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in transform[:3, 3])
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = rotation_to_quaternion(transform[:3, :3])
        self.pose_pub.publish(pose)

    def on_command(self, msg):
        velocity = np.asarray(msg.velocity, dtype=float)
        if velocity.shape != (kinematics.N_JOINTS,) or not np.all(np.isfinite(velocity)):
            self.rejected += 1
            self.get_logger().warning(f'joint_speed_command rejected: need {kinematics.N_JOINTS} finite velocities, '
                                      f'got {list(msg.velocity)}', throttle_duration_sec=1.0)
            return
        if self.mode == 'realtime':
            self.last_command = velocity
            self.last_command_ns = self.now_ns()
            return
        if not self.started:
            return
        expected_ns = self.plant.step_count * self.sample_ns
        stamp_ns = ros_io.stamp_to_ns(msg.header.stamp)
        if stamp_ns != expected_ns:
            self.rejected += 1
            self.get_logger().warning(f'joint_speed_command for t={stamp_ns} ns ignored: waiting for t={expected_ns} ns',
                                      throttle_duration_sec=1.0)
            return
        self.plant.step(velocity)
        self.publish_step()

    # real time -------------------------------------------------------------------------------
    def on_tick(self):
        now = self.now_ns()
        fresh = self.last_command_ns is not None and now - self.last_command_ns <= self.command_timeout_ns
        self.plant.step(self.last_command if fresh else np.zeros(kinematics.N_JOINTS))
        self.publish_state(now)


HELP = ros_io.help_text('puma_sim', __doc__.strip().splitlines()[0], TOPICS, PARAMETERS)


def main(args=None):
    sys.exit(ros_io.run_node(PumaSimNode, args, HELP))


if __name__ == '__main__':
    main()
