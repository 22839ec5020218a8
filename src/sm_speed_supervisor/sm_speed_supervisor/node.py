"""``sm_speed_supervisor`` node: the sliding-mode speed supervisor beside any joint-speed controller.

It pairs ``joint_speed_desired`` (q_dot_d) and ``joint_speed_saturated`` (q_dot_ds) by header
stamp, any number of joints and any joint names (the two must agree), and publishes the
conditioned path speed ``path_speed`` = f_SM * lambda_dot_d for the controller's next sample.
Lock-step: one ``path_speed`` per pair, as soon as the pair is complete. Real time: a wall-clock
timer at ``sample_time`` publishes the latest value and, when no pair arrived for
``stale_timeout``, drives the path speed to 0 and restarts f_SM from 0 when pairs return.
"""

import math
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from . import ros_io
from .supervisor import DEFAULT_SIGMA_TOLERANCE, SlidingModeSupervisor, check_parameters

PARAMETERS = [
    ros_io.Param('mode', 'lockstep', "'lockstep' (answer each pair) or 'realtime' (wall-clock timer)",
                 read_only=True),
    ros_io.Param('sample_time', 0.001, 'Ts of eq. (22), s; a_f * Ts must be < 1', float_range=(1e-6, 1.0),
                 read_only=True),
    ros_io.Param('a_f', 5.0, 'filter bandwidth of eq. (19)/(22), rad/s (> 0)', float_range=(1e-9, 1e6)),
    ros_io.Param('lambda_dot_d', 5.0, 'desired path speed lambda_dot_d, 1/s (> 0)', float_range=(1e-9, 1e6)),
    ros_io.Param('sigma_tolerance', DEFAULT_SIGMA_TOLERANCE, "what counts as sigma = 0 in eq. (17), rad/s",
                 float_range=(0.0, 1e3)),
    ros_io.Param('stale_timeout', 0.01, 'realtime: no pair for this long (s) is stale: path speed 0',
                 float_range=(1e-4, 60.0)),
    ros_io.Param('diagnostics_period', 1.0, 'period of /diagnostics (wall clock), s', float_range=(0.01, 60.0),
                 read_only=True),
]
TOPICS = [('sub', 'joint_speed_desired', 'sensor_msgs/msg/JointState (velocity = q_dot_d)'),
          ('sub', 'joint_speed_saturated', 'sensor_msgs/msg/JointState (velocity = q_dot_ds)'),
          ('pub', 'path_speed', 'std_msgs/msg/Float64 (lambda_dot, 1/s)'),
          ('pub', 'supervisor_state', 'sensor_msgs/msg/JointState (position = f_sm, u, lambda_dot, sigma/<joint>...)'),
          ('pub', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')]
# Pairs waiting for their other half are dropped beyond this many distinct stamps.
MAX_PENDING = 64


class SupervisorNode(Node):
    def __init__(self):
        super().__init__('sm_speed_supervisor')
        p = ros_io.declare_all(self, PARAMETERS)
        if p['mode'] not in ros_io.MODES:
            raise ValueError(f"mode must be one of {ros_io.MODES}, got {p['mode']!r}")
        self.mode = p['mode']
        self.core = SlidingModeSupervisor(p['a_f'], p['sample_time'], p['lambda_dot_d'], p['sigma_tolerance'])
        self.stale_timeout_ns = ros_io.seconds_to_ns(p['stale_timeout'])
        self.add_on_set_parameters_callback(self.on_set_parameters)

        self.speed_pub = self.create_publisher(Float64, 'path_speed', ros_io.STREAM_QOS)
        self.state_pub = self.create_publisher(JointState, 'supervisor_state', ros_io.STREAM_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', ros_io.DIAGNOSTICS_QOS)
        self.create_subscription(JointState, 'joint_speed_desired', lambda m: self.on_input(m, 0), ros_io.STREAM_QOS)
        self.create_subscription(JointState, 'joint_speed_saturated', lambda m: self.on_input(m, 1), ros_io.STREAM_QOS)
        self.pending = {}           # stamp_ns -> [msg_desired, msg_saturated]
        self.last_stamp_ns = None
        self.state_names = None
        self.pairs = 0
        self.rejected = 0
        self.sliding_pairs = 0      # pairs with u = 0 since the last diagnostics
        self.window_pairs = 0
        self.stale = False
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.last_pair_ns = self.steady.now().nanoseconds
        self.create_timer(p['diagnostics_period'], self.publish_diagnostics, clock=self.steady)
        if self.mode == 'realtime':
            self.create_timer(p['sample_time'], self.on_tick, clock=self.steady)

    def on_set_parameters(self, params):
        values = {'a_f': self.core.a_f, 'lambda_dot_d': self.core.lambda_dot_d,
                  'sigma_tolerance': self.core.sigma_tolerance, 'stale_timeout': self.stale_timeout_ns / 1e9}
        for param in params:
            if param.name in values:
                values[param.name] = param.value
        try:
            check_parameters(values['a_f'], self.core.sample_time, values['lambda_dot_d'], values['sigma_tolerance'])
        except ValueError as exc:
            return ros_io.reject(str(exc))
        self.core.a_f = float(values['a_f'])
        self.core.lambda_dot_d = float(values['lambda_dot_d'])
        self.core.sigma_tolerance = float(values['sigma_tolerance'])
        self.stale_timeout_ns = ros_io.seconds_to_ns(values['stale_timeout'])
        return ros_io.ACCEPT

    def reject_input(self, topic, problem):
        self.rejected += 1
        self.get_logger().warning(f'{topic} rejected: {problem}', throttle_duration_sec=1.0)

    def on_input(self, msg, index):
        topic = ('joint_speed_desired', 'joint_speed_saturated')[index]
        n = len(msg.velocity)
        if n == 0 or (msg.name and len(msg.name) != n):
            self.reject_input(topic, f'{n} velocities for {len(msg.name)} names')
            return
        if not all(math.isfinite(v) for v in msg.velocity):
            self.reject_input(topic, 'non-finite velocity')
            return
        stamp_ns = ros_io.stamp_to_ns(msg.header.stamp)
        if self.last_stamp_ns is not None and stamp_ns <= self.last_stamp_ns:
            self.reject_input(topic, f'stamp {stamp_ns} ns is not after the last paired one ({self.last_stamp_ns} ns)')
            return
        slot = self.pending.setdefault(stamp_ns, [None, None])
        slot[index] = msg
        if slot[0] is None or slot[1] is None:
            if len(self.pending) > MAX_PENDING:
                del self.pending[min(self.pending)]
            return
        desired, saturated = self.pending.pop(stamp_ns)
        for old in [s for s in self.pending if s < stamp_ns]:
            del self.pending[old]  # their partner will never come
        if list(desired.name) != list(saturated.name) or len(desired.velocity) != len(saturated.velocity):
            self.reject_input('joint_speed_desired/joint_speed_saturated',
                              f'joint names or counts differ: {list(desired.name)} vs {list(saturated.name)}')
            return
        self.last_stamp_ns = stamp_ns
        self.process_pair(stamp_ns, desired, saturated)

    def process_pair(self, stamp_ns, desired, saturated):
        now = self.steady.now().nanoseconds
        if self.stale:  # inputs are back: restart from a safe state, f_SM ramps up from 0
            self.core.reset(0.0)
            self.stale = False
            self.get_logger().info('inputs are back: f_SM restarts from 0')
        self.last_pair_ns = now
        lambda_dot = self.core.update(desired.velocity, saturated.velocity)
        self.pairs += 1
        self.window_pairs += 1
        self.sliding_pairs += self.core.u == 0.0
        if self.mode == 'lockstep':
            self.speed_pub.publish(Float64(data=lambda_dot))
        if self.state_names is None or len(self.state_names) != 3 + len(desired.velocity):
            joints = list(desired.name) or [str(i) for i in range(len(desired.velocity))]
            self.state_names = ['f_sm', 'u', 'lambda_dot'] + [f'sigma/{j}' for j in joints]
        values = np.concatenate([[self.core.f_sm, self.core.u, lambda_dot], self.core.sigma])
        self.state_pub.publish(ros_io.joint_state(stamp_ns, self.state_names, position=values))

    def on_tick(self):
        now = self.steady.now().nanoseconds
        if not self.stale and now - self.last_pair_ns > self.stale_timeout_ns:
            self.stale = True
            self.core.reset(0.0)
            self.get_logger().warning('inputs are stale: path speed 0', throttle_duration_sec=1.0)
        self.speed_pub.publish(Float64(data=self.core.lambda_dot))

    def status(self):
        """(level, message) for /diagnostics."""
        if self.stale:
            return DiagnosticStatus.ERROR, 'stale input'
        if self.pairs == 0:
            return DiagnosticStatus.WARN, 'waiting for joint speeds'
        if self.core.lambda_dot <= 1e-6 * self.core.lambda_dot_d:
            return DiagnosticStatus.WARN, 'stopped'
        if self.sliding_pairs:
            return DiagnosticStatus.OK, 'limit-constrained'
        return DiagnosticStatus.OK, 'free-running'

    def publish_diagnostics(self):
        level, message = self.status()
        status = DiagnosticStatus(level=level, name=f'{self.get_fully_qualified_name()}: speed supervisor',
                                  message=message, hardware_id='')
        sliding = self.sliding_pairs / self.window_pairs if self.window_pairs else 0.0
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ('f_sm', self.core.f_sm), ('u', self.core.u), ('lambda_dot', self.core.lambda_dot),
            ('lambda_dot_d', self.core.lambda_dot_d), ('pairs', self.pairs), ('rejected', self.rejected),
            ('sliding_fraction', round(sliding, 4)))]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)
        self.sliding_pairs = self.window_pairs = 0


HELP = ros_io.help_text('sm_speed_supervisor', __doc__.strip().splitlines()[0], TOPICS, PARAMETERS)


def main(args=None):
    sys.exit(ros_io.run_node(SupervisorNode, args, HELP))


if __name__ == '__main__':
    main()
